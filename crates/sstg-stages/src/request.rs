//! Natural-language requests to categories: "find the couch", "where's the TV", "go to a potted plant",
//! "toilets", in any case. The phrase table is data (`schemas/synonyms.csv`, embedded, or a file of the same
//! shape); a label that the map's detections use matches directly, so the map stays open-vocabulary.

use std::collections::BTreeMap;

use crate::error::{Error, Result};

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
