//! Natural-language requests to categories: "find the couch", "where's the TV", "go to a potted plant",
//! "toilets", in any case. The phrase table is data (`schemas/synonyms.csv`, embedded, or a file of the same
//! shape); a label that the map's detections use matches directly, so the map stays open-vocabulary.

use std::collections::BTreeMap;
use std::sync::Arc;

use nalgebra::Point3;
use sstg_nav::NavMesh;
use sstg_tables::candidates::Status as CandidateStatus;
use sstg_tables::detections::Status as DetectionStatus;
use sstg_tables::episodes::EpisodeRow;
use sstg_tables::variants::{Distance, Representation};
use sstg_tables::visits::VisitRow;

use crate::error::{Error, Result};
use crate::execute::{self, Episode};
use crate::navspace::NavSpace;
use crate::plan::{self, Map, Policy};

/// The embedded phrase table.
pub const SYNONYMS_CSV: &str = include_str!("../../../schemas/synonyms.csv");

/// Words dropped before matching.
const FILLER: &[&str] = &[
    "find", "the", "a", "an", "my", "me", "to", "go", "goto", "where", "wheres", "s", "is", "are", "please", "show",
    "take", "navigate", "get", "bring", "look", "for", "at", "some", "any", "nearest", "closest", "can", "you", "i",
    "want", "need", "head", "drive", "move", "towards", "toward", "of", "there", "one", "let", "lets", "us", "visit",
    "search", "locate",
];

/// A phrase table.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Synonyms {
    phrases: BTreeMap<String, String>,
}

impl Synonyms {
    /// Reads `phrase,category` rows (a header row `phrase,category` and `#` comments are skipped).
    pub fn parse(csv: &str, what: &str) -> Result<Self> {
        let mut phrases = BTreeMap::new();
        for (i, line) in csv.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') || line == "phrase,category" {
                continue;
            }
            let (phrase, category) = line
                .split_once(',')
                .ok_or_else(|| Error::BadInput(format!("{what} line {}: {line:?}: expected phrase,category", i + 1)))?;
            phrases.insert(normalise(phrase), category.trim().to_owned());
        }
        Ok(Self { phrases })
    }

    /// This table with `more`'s phrases added (a phrase in both takes `more`'s category).
    #[must_use]
    pub fn extended(mut self, more: &Self) -> Self {
        self.phrases.extend(more.phrases.iter().map(|(p, c)| (p.clone(), c.clone())));
        self
    }

    /// The embedded table.
    pub fn builtin() -> Self {
        Self::parse(SYNONYMS_CSV, "schemas/synonyms.csv").unwrap_or(Self { phrases: BTreeMap::new() })
    }
}

/// Lower case, letters and digits only, words joined by one space.
fn normalise(s: &str) -> String {
    let cleaned: String =
        s.to_lowercase().replace('\'', "").chars().map(|c| if c.is_alphanumeric() { c } else { ' ' }).collect();
    cleaned.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1];
        for (j, cb) in b.iter().enumerate() {
            cur.push((prev[j] + usize::from(ca != *cb)).min(prev[j + 1] + 1).min(cur[j] + 1));
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The category a request asks for, given the categories the map knows (its detections' labels).
pub fn resolve(request: &str, known: &[String], synonyms: &Synonyms) -> Result<String> {
    let words: Vec<String> =
        normalise(request).split(' ').filter(|w| !w.is_empty() && !FILLER.contains(w)).map(str::to_owned).collect();
    let phrase = words.join(" ");
    let mut tries = vec![phrase.clone(), phrase.replace(' ', "_")];
    for suffix in ["es", "s"] {
        if let Some(stem) = phrase.strip_suffix(suffix) {
            tries.push(stem.to_owned());
        }
    }
    for t in &tries {
        if let Some(k) = known.iter().find(|k| k.to_lowercase() == *t) {
            return Ok(k.clone());
        }
        if let Some(c) = synonyms.phrases.get(t) {
            if known.contains(c) {
                return Ok(c.clone());
            }
            return Err(Error::BadInput(format!(
                "\"{request}\" asks for {c}, but this map has no {c} (it knows {})",
                if known.is_empty() { "no categories at all".to_owned() } else { known.join(", ") }
            )));
        }
    }
    let mut nearest: Vec<(usize, String)> = synonyms
        .phrases
        .iter()
        .filter(|(p, c)| known.contains(c) && *p != *c)
        .map(|(p, c)| (levenshtein(&phrase, p), format!("{p} ({c})")))
        .chain(known.iter().map(|k| (levenshtein(&phrase, k), k.clone())))
        .collect();
    nearest.sort();
    nearest.dedup();
    let near: Vec<String> = nearest.into_iter().take(3).map(|(_, s)| s).collect();
    Err(Error::BadInput(format!(
        "no category matches \"{request}\" (read as {phrase:?}); this map knows {}; nearest: {}",
        if known.is_empty() { "no categories".to_owned() } else { known.join(", ") },
        near.join(", ")
    )))
}

/// A request to answer from a map: what `sstg nav` is asked, and what the demo's example asks.
#[derive(Debug, Clone)]
pub struct Request<'a> {
    /// The scene.
    pub scene: &'a str,
    /// Where the robot stands (snapped onto the navmesh within 0.5 m) and its yaw, map frame.
    pub start: (Point3<f64>, f64),
    /// The words, e.g. "find the sofa".
    pub text: &'a str,
    /// Which map answers it.
    pub representation: Representation,
    /// Visits to plan (K ≥ 1).
    pub k: u32,
    /// Smallest distance between two visits' STOP poses, metres (used by the layers that keep several).
    pub separation_m: f64,
    /// The phrase table.
    pub synonyms: &'a Synonyms,
}

/// The answer: the category the words name, the ranked visits and the legs between them.
#[derive(Debug, Clone)]
pub struct Answer {
    /// The category resolved from the words.
    pub category: String,
    /// The start, snapped onto the navmesh.
    pub start: Point3<f64>,
    /// The ranked visits.
    pub visits: Vec<VisitRow>,
    /// The request with its legs (what a Nav2 bag or a picture shows).
    pub episode: Episode,
    /// The scene's navmesh.
    pub mesh: Arc<NavMesh>,
}

/// Answers `request` from `map` over `space`: the words to a category the map knows, the start onto the navmesh,
/// Algorithm 1's visits under the chosen map, and the legs between them.
///
/// # Errors
/// [`Error::BadInput`] for words no category matches, a start off the navmesh, K = 0, or no reachable object of
/// the category; the navigable space's errors.
pub fn answer(map: &Map, space: &NavSpace, request: &Request<'_>) -> Result<Answer> {
    let mut known: Vec<String> =
        map.detections.iter().filter(|d| d.status == DetectionStatus::Ok).filter_map(|d| d.category.clone()).collect();
    known.sort();
    known.dedup();
    let category = resolve(request.text, &known, request.synonyms)?;
    let (start, yaw) = request.start;
    let mesh = space.mesh(request.scene)?;
    let Some(on) = mesh.snap(&start, 0.5) else {
        return Err(Error::BadInput(format!(
            "start ({:.2}, {:.2}, {:.2}) is off the navmesh of {} (nothing navigable within 0.5 m); pick a free spot \
             (sstg map render shows them)",
            start.x, start.y, start.z, request.scene
        )));
    };
    if request.k == 0 {
        return Err(Error::BadInput("K (--k) must be at least 1".into()));
    }
    let representation = request.representation;
    let episode = EpisodeRow {
        scene_id: request.scene.to_owned(),
        episode_key: "request".into(),
        episode_id: "0".into(),
        category: category.clone(),
        start_x_m: on.point.x,
        start_y_m: on.point.y,
        start_z_m: on.point.z,
        start_yaw_rad: yaw,
        optimal_m: 0.0,
    };
    let keeps_several = matches!(representation, Representation::FusionAware | Representation::Raw);
    let policy = Policy {
        name: "request".into(),
        representation,
        k_max: request.k,
        separation_m: if keeps_several { request.separation_m } else { 0.0 },
        distance: Distance::Geodesic,
        verify: false,
    };
    let inputs = map.inputs(std::slice::from_ref(&episode), None);
    let planned = plan::run(&inputs, space, &plan::Params { policies: vec![policy], ..plan::Params::default() })?;
    if planned.visits.is_empty() {
        let grounded =
            map.candidates.iter().filter(|c| c.category == category && c.status == CandidateStatus::Ok).count();
        return Err(Error::BadInput(format!(
            "no {category} in {} is reachable from ({:.2}, {:.2}) with the {representation} map (the map has \
             {grounded} grounded {category} candidates)",
            request.scene, on.point.x, on.point.y
        )));
    }
    let refs: Vec<&VisitRow> = planned.visits.iter().collect();
    let legs = execute::legs(&refs, &map.candidates, &map.clusters, &[], &mesh, &on.point);
    let episode = Episode {
        key: "request".into(),
        request: request.text.to_owned(),
        category: category.clone(),
        start: on.point,
        legs,
    };
    Ok(Answer { category, start: on.point, visits: planned.visits, episode, mesh })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn known() -> Vec<String> {
        ["bed", "chair", "plant", "sofa", "toilet", "tv_monitor"].iter().map(|s| (*s).to_owned()).collect()
    }

    #[test]
    fn everyday_requests_find_their_category() {
        let s = Synonyms::builtin();
        for (req, cat) in [
            ("find the couch", "sofa"),
            ("where's the TV", "tv_monitor"),
            ("Where is the television?", "tv_monitor"),
            ("go to a potted plant", "plant"),
            ("toilets", "toilet"),
            ("FIND THE SOFA", "sofa"),
            ("take me to the nearest chair", "chair"),
            ("tv_monitor", "tv_monitor"),
            ("beds", "bed"),
        ] {
            assert_eq!(resolve(req, &known(), &s).unwrap(), cat, "{req}");
        }
    }

    #[test]
    fn open_vocabulary_and_unknown_requests() {
        let s = Synonyms::builtin();
        let mut k = known();
        k.push("fridge".into());
        assert_eq!(resolve("find the fridge", &k, &s).unwrap(), "fridge", "a label the map uses matches directly");
        let err = resolve("find the sofaa", &known(), &s).unwrap_err().to_string();
        assert!(err.contains("this map knows bed, chair") && err.contains("nearest: sofa"), "{err}");
        let err = resolve("find the couch", &["bed".to_owned()], &s).unwrap_err().to_string();
        assert!(err.contains("asks for sofa, but this map has no sofa"), "{err}");
        assert!(Synonyms::parse("couch sofa", "x.csv").unwrap_err().to_string().contains("x.csv line 1"));
    }
}
