//! The simulated detector: per node, raw text in the paper's response format
//! (`{"detections":[{"view_index", "category", "bbox_norm", "confidence"}]}`), from the semantic images.
//!
//! Its errors arise from mechanisms a real vision-language model has (PERCEPTION.md §4–5), not from switches:
//!
//! * **Propensities, not switches.** Each model draws, once per object instance, latent [`Traits`]: how often a
//!   view misses the instance, a consistent other label and how often a view shows it (an armchair called a
//!   sofa, a cabinet called a TV, one sofa always called "couch", which the strict parser drops), and a box bias
//!   (shifted, oversized, or drawn around the object together with its nearest neighbour). An instance with an
//!   error trait errs in a fraction of views drawn from Beta(2, 1): some errors are consistent, some are
//!   view-specific, and fusion sees the mixture.
//! * **What the model sees is pixels.** The chance of a detection rises with the object's visible pixels in the
//!   image the model is sent (640 wide, as the paper's requests), not with its share of the image: a wider view
//!   shows each object smaller but shows more objects.
//! * **Localisation from the view.** Box jitter grows off axis, more for a weaker model; a detection may carry
//!   the wrong view index or a box on its neighbour.
//! * **Things on walls.** Windows, mirrors and picture frames ([`crate::house::StructureKind::is_feature`]) carry
//!   ids of their own in the semantic image, so the model can take one for a TV (consistently, with a propensity,
//!   or once) like any distractor; a window returns no depth and a mirror the mirror image's
//!   ([`crate::depth`]), so a TV seen on either grounds nowhere or behind the wall.
//! * **Layout.** Four images, or one 2×2 panorama ([`Layout`]), where boxes are drawn in panorama pixels: in
//!   the wrong tile, or across a tile's edge.
//! * **Phantoms.** A model sees objects that are not there, anchored in a room (a toilet in a bathroom corner,
//!   a plant in a hallway), so several views and nodes may report one, each with its propensity.
//! * Per view, on top: box jitter, scattered confidences (some under the 0.6 cut, and wrong labels as confident
//!   as right ones), one-off confusions from a confusion table and words outside the vocabulary, one-off
//!   hallucinations on distractors by what they look like, boxes on a 0–1000 scale, ```json fences and truncated
//!   JSON. The simulated verifier ([`crate::verifier`]) shares the label most views give
//!   ([`Traits::usual_label`]), so a consistently mislabelled object is confirmed on arrival.
//!
//! Traits are a property of the model and the instance: they are keyed by profile, scene and object id, not by
//! the run's seed (the seed moves the per-view draws only).
//!
//! **Calibration, honestly.** One number per profile is fitted to a detection-level figure: the visible pixels
//! at half detection, to Table S4's items per request. The category ordering of the miss rates follows Table S6
//! (TV/monitor hardest). Everything else below is free: set by judgement within what PERCEPTION.md describes,
//! with no figure of the paper to pin it, and `sstg bench perception --sensitivity` shows what each decides.
//! Success rates are never a target.
//!
//! | parameter | `gpt54` | `mimo` | `qwen3b` | source |
//! |---|---|---|---|---|
//! | request width (pixels the model sees) | 640 | 640 | 640 | paper, Table S4 sensor column |
//! | visible pixels at half detection | 3,000 | 3,686 | 1,000 | fitted: Table S4 items per request (`gpt54` full at 120°, `mimo` minival at 90°); `qwen3b` with its phantom rate to the qwen/gpt items ratio at 90° (one figure for two knobs) |
//! | max detection probability | 0.93 | 0.90 | 0.85 | free |
//! | box jitter (of the box) | 4 % | 6 % | 15 % | free |
//! | confidence | 0.88 ± 0.06 | 0.82 ± 0.08 | 0.74 ± 0.10 | PERCEPTION.md §4 (wrong labels at 0.8–0.95); spreads free |
//! | trait scale (multiplies every trait rate, capped at 0.9) | 1.0 | 1.5 | 3.5 | free |
//! | one-off confusion per detection | 2 % | 5 % | 10 % | free |
//! | … of which outside the vocabulary | 2 % | 4 % | 8 % | free |
//! | one-off hallucination on a distractor (at ≥ 8,192 visible pixels) | 2 % | 5 % | 80 % | free |
//! | 0–1000 box scale per answer | 10 % | 30 % | 50 % | PERCEPTION.md §4 (the format); rate free |
//! | truncated answer | 0.2 % | 1 % | 3 % | PERCEPTION.md §4 (the format); rate free |
//! | propensity of an error trait | Beta(2, 1) | Beta(2, 1) | Beta(2, 1) | free |
//! | box jitter gain off axis (× trait scale × (angle / 45°)²) | 0.5 | 0.5 | 0.5 | free |
//! | detection on the wrong view (× trait scale) | 1 % | 1.5 % | 3.5 % | free |
//! | box on the nearest other object (× trait scale) | 2 % | 3 % | 7 % | free |
//! | box in another tile of the 2×2 panorama (× trait scale; `detect.layout = "panorama2x2"`) | 2 % | 3 % | 7 % | free; the layout from PERCEPTION.md §5 (the paper's Qwen lane) |
//! | phantoms per room (seen from inside the room, Beta(2, 1) propensity) | 0.05 | 0.1 | 2.0 | free; `qwen3b`'s fitted with its half-detection pixels |
//!
//! Trait rates at scale 1.0 (all free, their ordering from Table S6 and PERCEPTION.md §1): hard to see (misses
//! in a Beta(2, 1) share of views) — tv_monitor 15 %, plant 12 %, toilet 6 %, sofa 6 %, chair 4 %, bed 3 %;
//! consistent mislabels — armchair → sofa 12 %, bed → sofa 4 %, sofa → bed 8 %, dining chair → sofa 1 %, toilet
//! → chair 2 %; consistent hallucinations — cabinet → tv_monitor 12 %, shelf → tv_monitor 10 %, stand →
//! tv_monitor 6 %, table → chair 6 %, counter → bed 1 %; on wall features (PERCEPTION.md §5: a TV on a window, a
//! mirror or a picture frame) — window → tv_monitor 8 %, mirror → tv_monitor 10 %, picture → tv_monitor 12 %; its
//! own word outside the vocabulary 3 %; box bias —
//! centre shift σ 10 % of the box, size factor e^{N(0, 0.12)}, merged with the nearest neighbour 15 % (shift and
//! size spread scale with the square root of the trait scale).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::house::{House, Object};
use crate::rng::Rng;

/// The version of the simulated model: part of every key its answers are kept under. Bumped whenever the same
/// capture could give another answer.
/// 2: errors as propensities (a share of views), detection from visible pixels at the request's resolution,
/// confusion and hallucination tables, words of its own outside the vocabulary.
/// 3: box error off axis, detections on the wrong view and boxes on a neighbour.
/// 4: phantoms, anchored in rooms.
/// 5: windows, mirrors and picture frames are instances the model can take for a TV, a plant or a sofa.
pub const MODEL_VERSION: u32 = 5;

/// A detector profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// Stands in for GPT-5.4.
    Gpt54,
    /// Stands in for MiMo-v2.5.
    Mimo,
    /// Stands in for Qwen2.5-VL-3B.
    Qwen3b,
}

struct Knobs {
    half_px: f64,
    max_p: f64,
    jitter: f64,
    conf_mean: f64,
    conf_sd: f64,
    false_positive: f64,
    confusion: f64,
    out_of_vocabulary: f64,
    scale_1000: f64,
    malformed: f64,
    trait_scale: f64,
    phantoms_per_room: f64,
}

/// Multipliers on the simulated model's free knobs (every one 1 by default: the profiles as the table above
/// documents them). `sstg bench perception --sensitivity` varies each to show what it decides; a pipeline sets
/// them as `detect.tuning.*` and `verify.tuning.*` (the same values in both, since the verifier shares the
/// detector's traits).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Tuning {
    /// Every trait rate (misses, consistent mislabels and hallucinations, own words, merged boxes).
    pub trait_rates: f64,
    /// The exponent a of the Beta(a, 1) propensity of an error trait (mean a / (a + 1)).
    pub propensity: f64,
    /// The share of views that miss even a large object (1 − max detection probability).
    pub ceiling_miss: f64,
    /// Box jitter.
    pub jitter: f64,
    /// The growth of box jitter off axis.
    pub off_axis: f64,
    /// Detections on the wrong view.
    pub wrong_view: f64,
    /// Boxes on the nearest other object.
    pub neighbour_box: f64,
    /// Phantoms per room.
    pub phantoms: f64,
    /// One-off hallucinations on distractors and wall features.
    pub one_off_hallucination: f64,
    /// One-off confusions (in and outside the vocabulary).
    pub one_off_confusion: f64,
    /// The spread of confidences.
    pub confidence_spread: f64,
    /// Truncated answers.
    pub malformed: f64,
    /// The verifier's chance of flipping a judgement.
    pub verifier_noise: f64,
}

impl Default for Tuning {
    fn default() -> Self {
        Self {
            trait_rates: 1.0,
            propensity: 1.0,
            ceiling_miss: 1.0,
            jitter: 1.0,
            off_axis: 1.0,
            wrong_view: 1.0,
            neighbour_box: 1.0,
            phantoms: 1.0,
            one_off_hallucination: 1.0,
            one_off_confusion: 1.0,
            confidence_spread: 1.0,
            malformed: 1.0,
            verifier_noise: 1.0,
        }
    }
}

impl Tuning {
    /// Every multiplier with its name, as `detect.tuning.<name>` takes it, in the order of the fields.
    pub fn values(&self) -> [(&'static str, f64); 13] {
        [
            ("trait_rates", self.trait_rates),
            ("propensity", self.propensity),
            ("ceiling_miss", self.ceiling_miss),
            ("jitter", self.jitter),
            ("off_axis", self.off_axis),
            ("wrong_view", self.wrong_view),
            ("neighbour_box", self.neighbour_box),
            ("phantoms", self.phantoms),
            ("one_off_hallucination", self.one_off_hallucination),
            ("one_off_confusion", self.one_off_confusion),
            ("confidence_spread", self.confidence_spread),
            ("malformed", self.malformed),
            ("verifier_noise", self.verifier_noise),
        ]
    }

    /// Whether every multiplier is 1 (the documented profiles).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Checks every multiplier is finite and positive; the error names the knob.
    pub fn check(&self, what: &str) -> Result<(), String> {
        for (name, x) in self.values() {
            if !(x.is_finite() && x > 0.0) {
                return Err(format!(
                    "{what}.{name} = {x}: a multiplier must be a positive number (1 = the profile's value)"
                ));
            }
        }
        Ok(())
    }
}

/// How a node's four views reach the model.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Layout {
    /// Four images, `VIEW 0` to `VIEW 3`; the answer gives each box's view index and normalised box (GPT-5.4,
    /// MiMo; parser `bbox-norm-or-1000-v2`).
    #[default]
    Views,
    /// One 1280×720 image tiling the views 2×2 (view 0 top left, 1 top right, 2 bottom left, 3 bottom right,
    /// 640×360 tiles); the answer gives boxes in panorama pixels and the parser assigns each to the tile it lies
    /// in (the paper's local Qwen lane; parser `qwen-panorama-v1`).
    #[serde(rename = "panorama2x2")]
    Panorama2x2,
}

impl Layout {
    /// Whether this is the four-image layout (the default).
    pub fn is_views(&self) -> bool {
        *self == Self::Views
    }
}

/// The panorama's tile, pixels (REFERENCE.md §3: 640×360 tiles of a 1280×720 image).
pub const PANORAMA_TILE: [f64; 2] = [640.0, 360.0];

/// A simulated model: a profile and the tuning of its free knobs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    /// The profile.
    pub profile: Profile,
    /// Multipliers on its free knobs.
    pub tuning: Tuning,
}

impl From<Profile> for Model {
    fn from(profile: Profile) -> Self {
        Self { profile, tuning: Tuning::default() }
    }
}

impl Model {
    /// The profile's knobs under the tuning.
    fn knobs(&self) -> Knobs {
        let t = &self.tuning;
        let k = self.profile.knobs();
        Knobs {
            // (Left exact at 1: 1 − (1 − p) is not always p in floating point.)
            max_p: if t.ceiling_miss == 1.0 { k.max_p } else { 1.0 - ((1.0 - k.max_p) * t.ceiling_miss).min(1.0) },
            jitter: k.jitter * t.jitter,
            conf_sd: k.conf_sd * t.confidence_spread,
            false_positive: (k.false_positive * t.one_off_hallucination).min(1.0),
            confusion: (k.confusion * t.one_off_confusion).min(1.0),
            out_of_vocabulary: (k.out_of_vocabulary * t.one_off_confusion).min(1.0),
            malformed: (k.malformed * t.malformed).min(1.0),
            trait_scale: k.trait_scale * t.trait_rates,
            phantoms_per_room: k.phantoms_per_room * t.phantoms,
            ..k
        }
    }

    /// The verifier's chance of flipping a visibility judgement.
    pub fn verifier_noise(&self) -> f64 {
        (self.profile.verifier_noise() * self.tuning.verifier_noise).min(0.5)
    }
}

/// The profile names, for error messages.
pub const PROFILES: &str = "gpt54 (like GPT-5.4), mimo (MiMo-v2.5) and qwen3b (Qwen2.5-VL-3B)";

impl Profile {
    /// Parses `gpt54`, `mimo` or `qwen3b`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "gpt54" => Some(Self::Gpt54),
            "mimo" => Some(Self::Mimo),
            "qwen3b" => Some(Self::Qwen3b),
            _ => None,
        }
    }

    /// Parses a profile name, or explains which names exist (and what the retired ones became).
    pub fn parse_or_explain(s: &str, what: &str) -> Result<Self, String> {
        Self::parse(s).ok_or_else(|| {
            let renamed = match s {
                "strong" => " (`strong` is now `gpt54`)",
                "mid" => " (`mid` is now `mimo`)",
                "weak" => " (`weak` is now `qwen3b`)",
                _ => "",
            };
            format!("{what} {s:?}: the profiles are {PROFILES}{renamed}")
        })
    }

    /// The profile's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Gpt54 => "gpt54",
            Self::Mimo => "mimo",
            Self::Qwen3b => "qwen3b",
        }
    }

    /// The model name recorded in `responses`.
    pub fn model(self) -> &'static str {
        match self {
            Self::Gpt54 => "sim-gpt54",
            Self::Mimo => "sim-mimo",
            Self::Qwen3b => "sim-qwen3b",
        }
    }

    /// The verifier's chance of flipping a visibility judgement.
    pub fn verifier_noise(self) -> f64 {
        match self {
            Self::Gpt54 => 0.03,
            Self::Mimo => 0.08,
            Self::Qwen3b => 0.15,
        }
    }

    fn knobs(self) -> Knobs {
        match self {
            Self::Gpt54 => Knobs {
                half_px: 3000.0,
                max_p: 0.93,
                jitter: 0.04,
                conf_mean: 0.88,
                conf_sd: 0.06,
                false_positive: 0.02,
                confusion: 0.02,
                out_of_vocabulary: 0.02,
                scale_1000: 0.1,
                malformed: 0.002,
                trait_scale: 1.0,
                phantoms_per_room: 0.05,
            },
            Self::Mimo => Knobs {
                half_px: 3686.0,
                max_p: 0.90,
                jitter: 0.06,
                conf_mean: 0.82,
                conf_sd: 0.08,
                false_positive: 0.05,
                confusion: 0.05,
                out_of_vocabulary: 0.04,
                scale_1000: 0.3,
                malformed: 0.01,
                trait_scale: 1.5,
                phantoms_per_room: 0.1,
            },
            Self::Qwen3b => Knobs {
                half_px: 1000.0,
                max_p: 0.85,
                jitter: 0.15,
                conf_mean: 0.74,
                conf_sd: 0.10,
                false_positive: 0.80,
                confusion: 0.10,
                out_of_vocabulary: 0.08,
                scale_1000: 0.5,
                malformed: 0.03,
                trait_scale: 3.5,
                phantoms_per_room: PHANTOMS_QWEN3B,
            },
        }
    }
}

/// What one model believes about one object instance, drawn once: its propensities to err, the same for every
/// view and node, while each view draws whether an error shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Traits {
    /// The chance that a view misses this instance (0 for most; an instance hard for the model misses in most
    /// views, some in every one).
    pub miss: f64,
    /// The label it gives the instance when no other label shows: the true category, or `None` for a distractor
    /// it leaves alone.
    pub label: Option<String>,
    /// A consistent other label (a mislabel, a hallucination on a distractor, or a word outside the vocabulary
    /// for this instance) and the chance that a view shows it.
    pub other: Option<(String, f64)>,
    /// Box centre shift, fractions of the box's width and height.
    pub shift: [f64; 2],
    /// Box size factor.
    pub size: f64,
    /// Draws the box around this object and its nearest visible neighbour.
    pub merge: bool,
}

impl Traits {
    /// The label most views give: what the arrival verifier, which looks once, shares with the detector (`None`
    /// when most views miss the instance or leave it alone).
    pub fn usual_label(&self) -> Option<String> {
        if self.miss > 0.5 {
            return None;
        }
        match &self.other {
            Some((other, q)) if *q > 0.5 => Some(other.clone()),
            _ => self.label.clone(),
        }
    }
}

/// The propensity of an instance that has an error trait: the chance that a view shows the error, drawn once
/// from Beta(`PROPENSITY_A`, 1) (mean 2/3: most such instances err in most views, a third of them in fewer than
/// half). Free: no detection-level figure of the paper pins it (see the sensitivity study).
const PROPENSITY_A: f64 = 2.0;

fn propensity(rng: &mut Rng, tuning: &Tuning) -> f64 {
    rng.f64().powf(1.0 / (PROPENSITY_A * tuning.propensity))
}

/// Words outside the benchmark vocabulary a model uses for a category ("couch" for a sofa): the strict parser
/// rejects them (PERCEPTION.md §4).
fn synonyms(category: &str) -> &'static [&'static str] {
    match category {
        "sofa" => &["couch", "loveseat"],
        "tv_monitor" => &["tv", "monitor", "television"],
        "plant" => &["potted plant", "houseplant"],
        "bed" => &["daybed", "mattress"],
        "toilet" => &["toilet seat"],
        "chair" => &["armchair", "stool"],
        _ => &[],
    }
}

/// The benchmark labels a one-off confusion of a benchmark object gives, with weights. Chairs and screens are
/// confused with words outside the vocabulary only ("armchair", "tv"): chairs are the most numerous objects, and
/// a one-off chair → sofa rate would flood the sofa category (the consistent armchair → sofa trait models the
/// real confusion).
fn confusions(category: &str) -> &'static [(&'static str, f64)] {
    match category {
        "sofa" => &[("bed", 0.6), ("chair", 0.4)],
        "bed" => &[("sofa", 1.0)],
        "toilet" => &[("chair", 1.0)],
        "plant" => &[("chair", 0.5), ("tv_monitor", 0.5)],
        _ => &[],
    }
}

/// The benchmark labels a one-off hallucination on a distractor gives, with weights: what the distractor looks
/// like (a cabinet or shelf is a dark rectangle, a table is seen with chairs), not a uniform draw.
fn hallucinations(category: &str) -> &'static [(&'static str, f64)] {
    match category {
        "cabinet" => &[("tv_monitor", 0.6), ("bed", 0.2), ("chair", 0.2)],
        // A picture shows a screen or a plant.
        "shelf" | "picture" => &[("tv_monitor", 0.6), ("plant", 0.4)],
        // A bright rectangle on a wall is a screen.
        "stand" | "window" => &[("tv_monitor", 0.7), ("plant", 0.3)],
        "table" => &[("chair", 0.6), ("bed", 0.2), ("sofa", 0.2)],
        "counter" => &[("toilet", 0.4), ("bed", 0.3), ("chair", 0.3)],
        // A mirror shows furniture.
        "mirror" => &[("tv_monitor", 0.5), ("sofa", 0.25), ("chair", 0.25)],
        _ => &[("chair", 0.4), ("plant", 0.3), ("tv_monitor", 0.3)],
    }
}

fn weighted<'a>(rng: &mut Rng, table: &[(&'a str, f64)]) -> Option<&'a str> {
    let total: f64 = table.iter().map(|(_, w)| w).sum();
    let mut x = rng.f64() * total;
    for (label, w) in table {
        if x < *w {
            return Some(label);
        }
        x -= w;
    }
    table.last().map(|(l, _)| *l)
}

fn is_armchair(o: &Object) -> bool {
    o.category == "chair" && (o.aabb.max[0] - o.aabb.min[0]).max(o.aabb.max[1] - o.aabb.min[1]) >= 0.6
}

/// The traits of `model` for `object` of `house`.
pub fn traits(model: Model, house: &House, object: &Object) -> Traits {
    let (profile, tuning) = (model.profile, &model.tuning);
    let s = model.knobs().trait_scale;
    let p = |base: f64| (base * s).min(0.9);
    let mut rng = Rng::new(0, &format!("traits/{}/{}/{}", profile.name(), house.scene_id, object.id));
    let miss = match object.category.as_str() {
        "tv_monitor" => 0.15,
        "plant" => 0.12,
        "toilet" | "sofa" => 0.06,
        "chair" => 0.04,
        "bed" => 0.03,
        _ => 0.0,
    };
    let (other, rate) = match object.category.as_str() {
        "chair" if is_armchair(object) => ("sofa", 0.12),
        "chair" => ("sofa", 0.01),
        "bed" => ("sofa", 0.04),
        "sofa" => ("bed", 0.08),
        "toilet" => ("chair", 0.02),
        "cabinet" | "picture" => ("tv_monitor", 0.12),
        "shelf" | "mirror" => ("tv_monitor", 0.10),
        "stand" => ("tv_monitor", 0.06),
        "table" => ("chair", 0.06),
        "counter" => ("bed", 0.01),
        "window" => ("tv_monitor", 0.08),
        _ => ("", 0.0),
    };
    let miss = if rng.chance(p(miss)) { propensity(&mut rng, tuning) } else { 0.0 };
    let swapped = rng.chance(p(rate));
    let benchmark = sstg_core::categories::is_benchmark_category(&object.category);
    let label = benchmark.then(|| object.category.clone());
    let synonym = synonyms(&object.category);
    let other = if swapped {
        Some((other.to_owned(), propensity(&mut rng, tuning)))
    } else if !synonym.is_empty() && rng.chance(p(SYNONYM_RATE)) {
        Some((synonym[rng.index(synonym.len())].to_owned(), propensity(&mut rng, tuning)))
    } else {
        None
    };
    let shift = [0.10 * s.sqrt() * rng.normal(), 0.10 * s.sqrt() * rng.normal()];
    let size = (0.12 * s.sqrt() * rng.normal()).exp();
    let merge = rng.chance(p(0.15));
    Traits { miss, label, other, shift, size, merge }
}

/// The rate, at trait scale 1, at which a model has its own word outside the vocabulary for an instance (one
/// sofa it always calls a couch). Free.
const SYNONYM_RATE: f64 = 0.03;

/// Every instance a model can report, by its id in the semantic image: the objects (positive ids) and the wall
/// features (windows, mirrors, pictures; negative ids, [`crate::house::feature_id`]) as objects of their kind's
/// name, with no parts, so [`traits`] and the detector treat them alike. A feature's `id` is its semantic id's
/// bits as `u32`, which keys its traits apart from every object's.
pub fn instances(house: &House) -> BTreeMap<i32, std::borrow::Cow<'_, Object>> {
    let mut out: BTreeMap<i32, std::borrow::Cow<'_, Object>> =
        house.objects.iter().map(|o| (o.id as i32, std::borrow::Cow::Borrowed(o))).collect();
    for (i, s) in house.structure.iter().enumerate().filter(|(_, s)| s.kind.is_feature()) {
        let id = crate::house::feature_id(i);
        let object = Object {
            id: id as u32,
            category: s.kind.name().to_owned(),
            room: usize::MAX,
            aabb: s.aabb,
            colour: [0; 3],
            parts: Vec::new(),
        };
        out.insert(id, std::borrow::Cow::Owned(object));
    }
    out
}

/// The label `model` reports for `object`, or `None` when it never reports it (a miss, or a distractor it
/// leaves alone): what the verifier shares with the detector.
pub fn perceived_label(model: Model, house: &House, object: &Object) -> Option<String> {
    traits(model, house, object).usual_label()
}

/// One view's semantic image.
#[derive(Debug, Clone, Copy)]
pub struct SemanticView<'a> {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Object id per pixel (0 = structure).
    pub ids: &'a [i32],
    /// Horizontal field of view, degrees (square pixels): how far off the optical axis a box lies.
    pub hfov_deg: f64,
    /// Where the camera was (map from its optical frame: z forward, x right, y down), when known: what places a
    /// phantom in the image.
    pub map_from_camera: Option<nalgebra::Isometry3<f64>>,
}

impl SemanticView<'_> {
    /// The angle between the optical axis and the ray through the normalised image point (`u`, `v`), degrees.
    pub fn off_axis_deg(&self, u: f64, v: f64) -> f64 {
        let t = (self.hfov_deg.to_radians() / 2.0).tan();
        let aspect = f64::from(self.height) / f64::from(self.width.max(1));
        let (tx, ty) = ((2.0 * u - 1.0) * t, (2.0 * v - 1.0) * aspect * t);
        tx.hypot(ty).atan().to_degrees()
    }
}

/// How much a box's error grows off axis: the jitter is multiplied by 1 + `OFF_AXIS_GAIN` · (trait scale) ·
/// (angle off axis / 45°)², so a weak model's boxes near the edge of a wide image are worst (PERCEPTION.md §5:
/// "localisation errors grow with distortion at wide fields of view and with model weakness"). Free.
const OFF_AXIS_GAIN: f64 = 0.5;

/// The chance, at trait scale 1, that a detection is reported on another view index than the one it is in (the
/// right object, the wrong direction). Free.
const WRONG_VIEW: f64 = 0.01;

/// The chance, at trait scale 1, that a box on the 2×2 panorama is drawn in another tile than its object's (the
/// tiles look alike to a small model; the parser then reads it as another view's). Free.
const WRONG_TILE: f64 = 0.02;

/// The chance, at trait scale 1, that a detection's box is drawn on the nearest other object in the view. Free.
const NEIGHBOUR_BOX: f64 = 0.02;

struct Seen {
    pixels: usize,
    min: [u32; 2],
    max: [u32; 2],
}

fn objects_in(view: &SemanticView<'_>) -> BTreeMap<i32, Seen> {
    let mut out: BTreeMap<i32, Seen> = BTreeMap::new();
    for (i, &id) in view.ids.iter().enumerate() {
        if id == 0 {
            continue;
        }
        let (x, y) = ((i as u32) % view.width, (i as u32) / view.width);
        let e = out.entry(id).or_insert(Seen { pixels: 0, min: [x, y], max: [x, y] });
        e.pixels += 1;
        e.min = [e.min[0].min(x), e.min[1].min(y)];
        e.max = [e.max[0].max(x), e.max[1].max(y)];
    }
    out
}

/// A one-off confusion of a benchmark object: a word outside the vocabulary (the strict parser rejects it), or
/// a benchmark label from its confusion table.
fn confuse(rng: &mut Rng, category: &str, out_of_vocabulary: bool) -> Option<String> {
    let words = synonyms(category);
    let table = confusions(category);
    if out_of_vocabulary || table.is_empty() {
        return (!words.is_empty()).then(|| words[rng.index(words.len())].to_owned());
    }
    weighted(rng, table).map(str::to_owned)
}

/// The width of the image a model is sent, pixels: the paper's requests are 640 wide (640×360 at 90°, 640×640 at
/// 120°; Table S4's sensor column), whatever resolution the simulation renders at.
pub const REQUEST_WIDTH_PX: f64 = 640.0;

/// The visible pixels at which a one-off hallucination on a distractor reaches its full rate (2 % of a 640×640
/// request). Free.
const FALSE_POSITIVE_FULL_PX: f64 = 8192.0;

fn fmt_box(b: [f64; 4], scale_1000: bool) -> String {
    if scale_1000 {
        format!(
            "[{}, {}, {}, {}]",
            (b[0] * 1000.0).round(),
            (b[1] * 1000.0).round(),
            (b[2] * 1000.0).round(),
            (b[3] * 1000.0).round()
        )
    } else {
        format!("[{:.3}, {:.3}, {:.3}, {:.3}]", b[0], b[1], b[2], b[3])
    }
}

/// The tight normalised box of what is seen of an object.
fn tight(seen: &Seen, w: f64, h: f64) -> [f64; 4] {
    [
        f64::from(seen.min[0]) / w,
        f64::from(seen.min[1]) / h,
        f64::from(seen.max[0] + 1) / w,
        f64::from(seen.max[1] + 1) / h,
    ]
}

/// The share of the pixels inside the normalised box `b` that show an object (what hides a phantom there).
fn covered_share(view: &SemanticView<'_>, b: &[f64; 4]) -> f64 {
    let (w, h) = (view.width as usize, view.height as usize);
    let x0 = ((b[0] * w as f64) as usize).min(w);
    let x1 = ((b[2] * w as f64).ceil() as usize).min(w);
    let y0 = ((b[1] * h as f64) as usize).min(h);
    let y1 = ((b[3] * h as f64).ceil() as usize).min(h);
    let (mut objects, mut all) = (0usize, 0usize);
    for y in y0..y1 {
        for x in x0..x1 {
            all += 1;
            objects += usize::from(view.ids.get(y * w + x).is_some_and(|id| *id > 0));
        }
    }
    if all == 0 { 1.0 } else { objects as f64 / all as f64 }
}

/// The object nearest to `id` in the view, by the distance between their tight boxes' centres (normalised
/// image units): that distance and its tight box, if another object is there.
fn nearest_other(id: i32, seen: &BTreeMap<i32, Seen>, w: f64, h: f64) -> Option<(f64, [f64; 4])> {
    let own = tight(&seen[&id], w, h);
    let c = [f64::midpoint(own[0], own[2]), f64::midpoint(own[1], own[3])];
    seen.iter()
        .filter(|(other, _)| **other != id)
        .map(|(_, s)| tight(s, w, h))
        .map(|o| ((f64::midpoint(o[0], o[2]) - c[0]).hypot(f64::midpoint(o[1], o[3]) - c[1]), o))
        .min_by(|a, b| a.0.total_cmp(&b.0))
}

/// `b` with each edge moved by N(0, `jitter` × the box's width or height), drawn from `rng` in edge order.
fn jittered(b: [f64; 4], jitter: f64, rng: &mut Rng) -> [f64; 4] {
    let (bw, bh) = (b[2] - b[0], b[3] - b[1]);
    let mut j = |s: f64| rng.normal() * jitter * s;
    [b[0] + j(bw), b[1] + j(bh), b[2] + j(bw), b[3] + j(bh)]
}

/// The box the model draws around `id` in one view: the visible extent, around its nearest neighbour too when
/// the instance's traits say so, shifted and scaled by the instance's bias.
fn biased_box(t: &Traits, id: i32, seen: &BTreeMap<i32, Seen>, w: f64, h: f64) -> [f64; 4] {
    let mut b = tight(&seen[&id], w, h);
    if t.merge
        && let Some((d, o)) = nearest_other(id, seen, w, h)
        && d < 0.35
    {
        b = [b[0].min(o[0]), b[1].min(o[1]), b[2].max(o[2]), b[3].max(o[3])];
    }
    let (bw, bh) = ((b[2] - b[0]) * t.size, (b[3] - b[1]) * t.size);
    let c = [f64::midpoint(b[0], b[2]) + t.shift[0] * bw, f64::midpoint(b[1], b[3]) + t.shift[1] * bh];
    [c[0] - bw / 2.0, c[1] - bh / 2.0, c[0] + bw / 2.0, c[1] + bh / 2.0]
}

/// Phantoms per room of `qwen3b`: fitted to the paper's qwen/gpt items ratio at 90° (Table S4, 3.14 / 2.20 on
/// minival), the one detection-level figure that speaks to how much a weak model reports that is not there.
const PHANTOMS_QWEN3B: f64 = 2.0;

/// An object a model sees where there is none (PERCEPTION.md §5: objects in empty rooms and hallways, context
/// hallucinations such as a toilet in a bathroom corner): anchored in the world, so several views and nodes of its
/// room may report it, each with the phantom's propensity.
#[derive(Debug, Clone, PartialEq)]
pub struct Phantom {
    /// The room it is seen in.
    pub room: usize,
    /// The label the model gives it.
    pub category: &'static str,
    /// Its box, map frame, metres.
    pub min: [f64; 3],
    /// Its box, map frame, metres.
    pub max: [f64; 3],
    /// The chance that a view of it shows it (Beta(2, 1)).
    pub propensity: f64,
}

/// What a model hallucinates in a room of each kind, with weights, and each label's size (footprint x, y and
/// height, metres) and height above the floor.
fn phantom_kinds(kind: crate::house::RoomKind) -> &'static [(&'static str, f64)] {
    use crate::house::RoomKind;
    match kind {
        RoomKind::Bathroom => &[("toilet", 0.6), ("plant", 0.4)],
        RoomKind::Living => &[("tv_monitor", 0.4), ("sofa", 0.3), ("plant", 0.3)],
        RoomKind::Bedroom => &[("bed", 0.4), ("tv_monitor", 0.3), ("chair", 0.3)],
        RoomKind::Kitchen => &[("chair", 0.6), ("plant", 0.4)],
        RoomKind::Office => &[("tv_monitor", 0.5), ("chair", 0.5)],
        RoomKind::Hallway => &[("plant", 0.6), ("chair", 0.4)],
    }
}

fn phantom_size(category: &str) -> ([f64; 3], f64) {
    match category {
        "toilet" => ([0.4, 0.6, 0.75], 0.0),
        "sofa" => ([1.8, 0.8, 0.8], 0.0),
        "bed" => ([1.6, 2.0, 0.5], 0.0),
        "chair" => ([0.5, 0.5, 0.9], 0.0),
        "tv_monitor" => ([0.9, 0.12, 0.55], 0.8),
        _ => ([0.4, 0.4, 0.9], 0.0),
    }
}

/// The phantoms of `model` in `house`: a property of the model and the house, like [`traits`].
pub fn phantoms(model: Model, house: &House) -> Vec<Phantom> {
    let (profile, tuning) = (model.profile, &model.tuning);
    let rate = model.knobs().phantoms_per_room;
    let mut rng = Rng::new(0, &format!("phantoms/{}/{}", profile.name(), house.scene_id));
    let mut out = Vec::new();
    for room in &house.rooms {
        let n = rate.floor() as usize + usize::from(rng.chance(rate.fract()));
        for _ in 0..n {
            let Some(category) = weighted(&mut rng, phantom_kinds(room.kind)) else { continue };
            let (size, lift) = phantom_size(category);
            let r = room.rect;
            let inset = 0.4 + size[0].max(size[1]) / 2.0;
            if r[2] - r[0] <= 2.0 * inset || r[3] - r[1] <= 2.0 * inset {
                continue;
            }
            let (x, y) = (rng.range(r[0] + inset, r[2] - inset), rng.range(r[1] + inset, r[3] - inset));
            let z = crate::house::UPPER_FLOOR_Z_M * room.floor as f64 + lift;
            out.push(Phantom {
                room: room.id,
                category,
                min: [x - size[0] / 2.0, y - size[1] / 2.0, z],
                max: [x + size[0] / 2.0, y + size[1] / 2.0, z + size[2]],
                propensity: propensity(&mut rng, tuning),
            });
        }
    }
    out
}

/// The normalised box of `phantom` in a view from `camera` (its optical frame in the map), and its area in the
/// view's pixels; `None` when it is not in front of the camera or mostly outside the image.
fn project(phantom: &Phantom, camera: &nalgebra::Isometry3<f64>, view: &SemanticView<'_>) -> Option<([f64; 4], f64)> {
    let (w, h) = (f64::from(view.width), f64::from(view.height));
    let f = w / (2.0 * (view.hfov_deg.to_radians() / 2.0).tan());
    let inverse = camera.inverse();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for corner in 0..8 {
        let p = nalgebra::Point3::new(
            if corner & 1 == 0 { phantom.min[0] } else { phantom.max[0] },
            if corner & 2 == 0 { phantom.min[1] } else { phantom.max[1] },
            if corner & 4 == 0 { phantom.min[2] } else { phantom.max[2] },
        );
        let c = inverse * p;
        if c.z < 0.3 {
            return None;
        }
        let (u, v) = (f * c.x / c.z + w / 2.0, f * c.y / c.z + h / 2.0);
        lo = [lo[0].min(u), lo[1].min(v)];
        hi = [hi[0].max(u), hi[1].max(v)];
    }
    let area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
    let clipped = [lo[0].max(0.0), lo[1].max(0.0), hi[0].min(w), hi[1].min(h)];
    let inside = (clipped[2] - clipped[0]).max(0.0) * (clipped[3] - clipped[1]).max(0.0);
    (area > 0.0 && inside >= 0.5 * area)
        .then(|| ([clipped[0] / w, clipped[1] / h, clipped[2] / w, clipped[3] / h], inside))
}

/// The answer on the 2×2 panorama, in the local Qwen format (a JSON list of `{"bbox_2d", "label",
/// "confidence"}`, boxes in panorama pixels), clipped to the panorama, sometimes fenced or truncated.
fn panorama_text(items: &[(usize, String, [f64; 4], f64)], k: &Knobs, rng: &mut Rng) -> String {
    let [tw, th] = PANORAMA_TILE;
    let mut text = String::from("[");
    for (i, (v, label, b, conf)) in items.iter().enumerate() {
        let (col, row) = ((v % 2) as f64, (v / 2) as f64);
        let x = |u: f64| (tw * (col + u)).clamp(0.0, 2.0 * tw).round();
        let y = |u: f64| (th * (row + u)).clamp(0.0, 2.0 * th).round();
        if i > 0 {
            text.push(',');
        }
        let _ = write!(
            text,
            "{{\"bbox_2d\":[{}, {}, {}, {}],\"label\":\"{label}\",\"confidence\":{conf:.2}}}",
            x(b[0]),
            y(b[1]),
            x(b[2]),
            y(b[3])
        );
    }
    text.push(']');
    packaged(text, k, rng)
}

/// An answer as a model sends it: now and then truncated (the parser must record an error, not stop), often in a
/// ```json fence.
fn packaged(mut text: String, k: &Knobs, rng: &mut Rng) -> String {
    if rng.chance(k.malformed) {
        let cut = text.len() / 2;
        text.truncate(cut);
    } else if rng.chance(0.3) {
        text = format!("```json\n{text}\n```");
    }
    text
}

/// The simulated detector's raw answer for the four views of one node.
///
/// Deterministic in (`model`, `seed`, scene, node): the same capture gives the same text.
pub fn respond(model: Model, seed: u64, house: &House, node_id: u32, views: &[SemanticView<'_>]) -> String {
    respond_as(model, seed, house, node_id, views, Layout::Views)
}

/// [`respond`] for views sent in `layout`. On the 2×2 panorama a box is drawn in panorama pixels: the model
/// clips it to the panorama, not to its tile, so a box near a tile's edge may cross into the next tile (the
/// parser rejects it), and a box may land in another tile altogether (the right object, the wrong tile: the
/// parser reads it as another view's), in place of the four-image layout's wrong view index.
pub fn respond_as(
    model: Model,
    seed: u64,
    house: &House,
    node_id: u32,
    views: &[SemanticView<'_>],
    layout: Layout,
) -> String {
    let panorama = layout == Layout::Panorama2x2;
    let (profile, tune) = (model.profile, &model.tuning);
    let k = model.knobs();
    let mut rng = Rng::new(
        seed ^ u64::from(node_id).wrapping_mul(0x9e37_79b9),
        &format!("detect/{}/{}/{}", profile.name(), house.scene_id, node_id),
    );
    let object_of = instances(house);
    let mut traits_of: BTreeMap<i32, Traits> = BTreeMap::new();
    let phantoms_of =
        if views.iter().any(|v| v.map_from_camera.is_some()) { phantoms(model, house) } else { Vec::new() };
    let mut items = Vec::new();
    for (v, view) in views.iter().enumerate() {
        let (w, h) = (f64::from(view.width), f64::from(view.height));
        // What the model sees of an object is its pixels in the image it is sent, not its share of the image: a
        // wide view shows each object smaller but shows more of them.
        let request_scale = (REQUEST_WIDTH_PX / w).powi(2);
        let seen = objects_in(view);
        for (&id, s) in &seen {
            let Some(object) = object_of.get(&id) else { continue };
            let t = traits_of.entry(id).or_insert_with(|| traits(model, house, object)).clone();
            let px = s.pixels as f64 * request_scale;
            let b = biased_box(&t, id, &seen, w, h);
            let off_axis = view.off_axis_deg(f64::midpoint(b[0], b[2]), f64::midpoint(b[1], b[3])) / 45.0;
            let jitter = k.jitter * (1.0 + OFF_AXIS_GAIN * tune.off_axis * k.trait_scale * off_axis * off_axis);
            let moved = jittered(b, jitter, &mut rng);
            // Mostly clipped to the image like a model would, but sometimes slightly outside: the parser rejects those.
            // On the panorama it is clipped to the panorama, where the tile's edge is no edge.
            let clip = rng.chance(0.95);
            let b = if panorama { moved } else { moved.map(|x| if clip { x.clamp(0.0, 1.0) } else { x }) };
            // The right object on the wrong view (or in the wrong tile), or the box on its neighbour.
            let wrong = if panorama { WRONG_TILE } else { WRONG_VIEW };
            let reported_view = if views.len() > 1 && rng.chance(wrong * tune.wrong_view * k.trait_scale) {
                (v + 1 + rng.index(views.len() - 1)) % views.len()
            } else {
                v
            };
            let b = if rng.chance(NEIGHBOUR_BOX * tune.neighbour_box * k.trait_scale) {
                nearest_other(id, &seen, w, h).map_or(b, |(_, o)| o)
            } else {
                b
            };
            let p = k.max_p / (1.0 + (k.half_px / px.max(1e-9)).powi(2));
            let detect = rng.chance(p);
            // Each view draws whether the instance's errors show.
            let missed = rng.chance(t.miss);
            let shown = match &t.other {
                Some((other, q)) if rng.chance(*q) => Some(other.clone()),
                _ => t.label.clone(),
            };
            if missed {
                continue;
            }
            match shown {
                Some(label) if detect => {
                    let label = if rng.chance(k.confusion) {
                        let out_of_vocabulary = rng.chance(k.out_of_vocabulary / k.confusion);
                        confuse(&mut rng, &object.category, out_of_vocabulary).unwrap_or(label)
                    } else {
                        label
                    };
                    let conf = (k.conf_mean + k.conf_sd * rng.normal() - 0.1 * (1.0 - p)).clamp(0.3, 0.99);
                    items.push((reported_view, label, b, conf));
                }
                None if rng.chance(k.false_positive * (px / FALSE_POSITIVE_FULL_PX).min(1.0)) => {
                    // A one-off hallucination on a distractor, as it looks.
                    let Some(label) = weighted(&mut rng, hallucinations(&object.category)) else { continue };
                    let conf = (k.conf_mean - 0.1 + k.conf_sd * rng.normal()).clamp(0.3, 0.95);
                    items.push((v, label.to_owned(), b, conf));
                }
                _ => {}
            }
        }
        // What it sees that is not there: the phantoms of the room the camera stands in, where no object hides
        // them.
        let Some(camera) = &view.map_from_camera else { continue };
        let at = camera.translation.vector;
        let here = house.rooms.iter().find(|r| {
            (r.rect[0]..r.rect[2]).contains(&at.x)
                && (r.rect[1]..r.rect[3]).contains(&at.y)
                && (at.z - crate::house::UPPER_FLOOR_Z_M * r.floor as f64 - 1.25).abs() < 1.0
        });
        let Some(room) = here else { continue };
        for phantom in phantoms_of.iter().filter(|p| p.room == room.id) {
            let Some((b, inside)) = project(phantom, camera, view) else { continue };
            let covered = covered_share(view, &b);
            let px = inside * (1.0 - covered) * request_scale;
            let p = k.max_p / (1.0 + (k.half_px / px.max(1e-9)).powi(2));
            if covered < 0.5 && rng.chance(phantom.propensity) && rng.chance(p) {
                let b = jittered(b, k.jitter, &mut rng).map(|x| x.clamp(0.0, 1.0));
                let conf = (k.conf_mean - 0.05 + k.conf_sd * rng.normal()).clamp(0.3, 0.95);
                items.push((v, phantom.category.to_owned(), b, conf));
            }
        }
    }
    if panorama {
        return panorama_text(&items, &k, &mut rng);
    }
    let scale_1000 = rng.chance(k.scale_1000);
    let mut text = String::from("{\"detections\":[");
    for (i, (v, label, b, conf)) in items.iter().enumerate() {
        if i > 0 {
            text.push(',');
        }
        let _ = write!(
            text,
            "{{\"view_index\":{v},\"category\":\"{label}\",\"bbox_norm\":{},\"confidence\":{conf:.2}}}",
            fmt_box(*b, scale_1000)
        );
    }
    text.push_str("]}");
    packaged(text, &k, &mut rng)
}
