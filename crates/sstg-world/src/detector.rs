//! The simulated detector: per node, raw text in the paper's response format
//! (`{"detections":[{"view_index", "category", "bbox_norm", "confidence"}]}`), from the semantic images.
//!
//! Its errors are correlated the way a real vision-language model's are (PERCEPTION.md §4). Each model draws,
//! once per object instance, latent [`Traits`]: whether it misses this instance from everywhere, a label it
//! consistently gives it instead of the true one (an armchair called a sofa, a cabinet called a TV), and a box
//! bias (shifted, oversized, or drawn around the object together with its nearest neighbour). Per view, on top,
//! come the detection draw (rising with the visible pixel fraction), box jitter, scattered confidences (some
//! under the 0.6 cut, and wrong labels as confident as right ones), occasional one-off confusions and labels
//! outside the vocabulary, boxes on a 0–1000 scale, ```json fences and truncated JSON. The simulated verifier
//! ([`crate::verifier`]) reads the same traits, so a consistently mislabelled object is confirmed on arrival.
//!
//! Traits are a property of the model and the instance: they are keyed by profile, scene and object id, not by
//! the run's seed (the seed moves the per-view draws only).
//!
//! Profiles stand in for the paper's detectors and are calibrated on detection-level statistics only (Table S4:
//! items per request, valid-depth fraction, fused/valid ratio; Table S6: per-category difficulty), never on
//! SR or SPL. The old `strong`, `mid` and `weak` profiles are gone; their names are refused with the new ones.
//!
//! | profile | stands in for | half-detection at visible fraction | max p | jitter | confidence | trait scale | per-view confusion | one-off false positives on a distractor | malformed |
//! |---|---|---|---|---|---|---|---|---|---|
//! | `gpt54` | GPT-5.4 | 0.6 % | 0.93 | 4 % | 0.88 ± 0.06 | 1.0 | 2 % | 2 % | 0.2 % |
//! | `mimo` | MiMo-v2.5 | 0.9 % | 0.90 | 6 % | 0.82 ± 0.08 | 1.5 | 5 % | 5 % | 1 % |
//! | `qwen3b` | Qwen2.5-VL-3B | 1.2 % | 0.85 | 15 % | 0.74 ± 0.10 | 3.5 | 10 % | 80 % | 3 % |
//!
//! A one-off confusion is a label outside the vocabulary ("couch", "tv", "armchair"; the strict parser rejects
//! it) with probability out-of-vocabulary / confusion (2 %/2 % for `gpt54`, 4 %/5 % for `mimo`, 8 %/10 % for
//! `qwen3b`), and otherwise another benchmark label.
//!
//! Trait rates at scale 1.0 (multiplied by the profile's trait scale, capped at 0.9): missed from everywhere —
//! tv_monitor 15 %, plant 12 %, toilet 6 %, sofa 6 %, chair 4 %, bed 3 %; consistent mislabels — armchair → sofa
//! 12 %, bed → sofa 4 %, sofa → bed 8 %, dining chair → sofa 1 %, toilet → chair 2 %; consistent hallucinations —
//! cabinet → tv_monitor 12 %, shelf → tv_monitor 10 %, stand → tv_monitor 6 %, table → chair 6 %, counter → bed
//! 1 %; box bias — centre shift σ 10 % of the box, size factor e^{N(0, 0.12)}, merged with the nearest neighbour
//! 15 % (shift and size spread scale with the square root of the trait scale).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::house::{House, Object};
use crate::rng::Rng;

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
    half_fraction: f64,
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
                half_fraction: 0.006,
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
            },
            Self::Mimo => Knobs {
                half_fraction: 0.009,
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
            },
            Self::Qwen3b => Knobs {
                half_fraction: 0.012,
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
            },
        }
    }
}

/// What one model believes about one object instance, the same from every view and node.
#[derive(Debug, Clone, PartialEq)]
pub struct Traits {
    /// The model never reports this instance.
    pub missed: bool,
    /// The label it gives the instance: the true category, a consistent mislabel, a consistent hallucination
    /// (a distractor given a benchmark label), or `None` for a distractor it leaves alone.
    pub label: Option<String>,
    /// Box centre shift, fractions of the box's width and height.
    pub shift: [f64; 2],
    /// Box size factor.
    pub size: f64,
    /// Draws the box around this object and its nearest visible neighbour.
    pub merge: bool,
}

fn is_armchair(o: &Object) -> bool {
    o.category == "chair" && (o.aabb.max[0] - o.aabb.min[0]).max(o.aabb.max[1] - o.aabb.min[1]) >= 0.6
}

/// The traits of `profile` for `object` of `house`.
pub fn traits(profile: Profile, house: &House, object: &Object) -> Traits {
    let s = profile.knobs().trait_scale;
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
        "cabinet" => ("tv_monitor", 0.12),
        "shelf" => ("tv_monitor", 0.10),
        "stand" => ("tv_monitor", 0.06),
        "table" => ("chair", 0.06),
        "counter" => ("bed", 0.01),
        _ => ("", 0.0),
    };
    let missed = rng.chance(p(miss));
    let swapped = rng.chance(p(rate));
    let benchmark = sstg_core::categories::is_benchmark_category(&object.category);
    let label = if swapped {
        Some(other.to_owned())
    } else if benchmark {
        Some(object.category.clone())
    } else {
        None
    };
    let shift = [0.10 * s.sqrt() * rng.normal(), 0.10 * s.sqrt() * rng.normal()];
    let size = (0.12 * s.sqrt() * rng.normal()).exp();
    let merge = rng.chance(p(0.15));
    Traits { missed, label, shift, size, merge }
}

/// The label `profile` reports for `object`, or `None` when it never reports it (a miss, or a distractor it
/// leaves alone): what the verifier shares with the detector.
pub fn perceived_label(profile: Profile, house: &House, object: &Object) -> Option<String> {
    let t = traits(profile, house, object);
    if t.missed { None } else { t.label }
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
}

struct Seen {
    pixels: usize,
    min: [u32; 2],
    max: [u32; 2],
}

fn objects_in(view: &SemanticView<'_>) -> BTreeMap<i32, Seen> {
    let mut out: BTreeMap<i32, Seen> = BTreeMap::new();
    for (i, &id) in view.ids.iter().enumerate() {
        if id <= 0 {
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

/// A one-off confusion: another benchmark label, or one outside the vocabulary the strict parser rejects.
fn confuse(category: &str, out_of_vocabulary: bool) -> String {
    if out_of_vocabulary {
        return match category {
            "sofa" => "couch",
            "tv_monitor" => "tv",
            "plant" => "potted plant",
            "bed" => "daybed",
            "toilet" => "toilet seat",
            _ => "armchair",
        }
        .to_owned();
    }
    // Chairs and screens are confused with words outside the vocabulary ("armchair", "tv"), not with a
    // benchmark label: chairs are the most numerous objects, and a one-off chair → sofa rate would flood the
    // sofa category (the consistent armchair → sofa trait models the real confusion).
    match category {
        "sofa" => "bed",
        "bed" => "sofa",
        "chair" => "armchair",
        "tv_monitor" => "tv",
        "toilet" => "chair",
        _ => "plant",
    }
    .to_owned()
}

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

/// The box the model draws around `id` in one view: the visible extent, around its nearest neighbour too when
/// the instance's traits say so, shifted and scaled by the instance's bias.
fn biased_box(t: &Traits, id: i32, seen: &BTreeMap<i32, Seen>, w: f64, h: f64) -> [f64; 4] {
    let mut b = tight(&seen[&id], w, h);
    if t.merge {
        let c = [f64::midpoint(b[0], b[2]), f64::midpoint(b[1], b[3])];
        let nearest = seen
            .iter()
            .filter(|(other, _)| **other != id)
            .map(|(_, s)| tight(s, w, h))
            .map(|o| ((f64::midpoint(o[0], o[2]) - c[0]).hypot(f64::midpoint(o[1], o[3]) - c[1]), o))
            .filter(|(d, _)| *d < 0.35)
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((_, o)) = nearest {
            b = [b[0].min(o[0]), b[1].min(o[1]), b[2].max(o[2]), b[3].max(o[3])];
        }
    }
    let (bw, bh) = ((b[2] - b[0]) * t.size, (b[3] - b[1]) * t.size);
    let c = [f64::midpoint(b[0], b[2]) + t.shift[0] * bw, f64::midpoint(b[1], b[3]) + t.shift[1] * bh];
    [c[0] - bw / 2.0, c[1] - bh / 2.0, c[0] + bw / 2.0, c[1] + bh / 2.0]
}

/// The simulated detector's raw answer for the four views of one node.
///
/// Deterministic in (`profile`, `seed`, scene, node): the same capture gives the same text.
pub fn respond(profile: Profile, seed: u64, house: &House, node_id: u32, views: &[SemanticView<'_>]) -> String {
    let k = profile.knobs();
    let mut rng = Rng::new(
        seed ^ u64::from(node_id).wrapping_mul(0x9e37_79b9),
        &format!("detect/{}/{}/{}", profile.name(), house.scene_id, node_id),
    );
    let object_of: BTreeMap<u32, &Object> = house.objects.iter().map(|o| (o.id, o)).collect();
    let mut traits_of: BTreeMap<u32, Traits> = BTreeMap::new();
    let mut items = Vec::new();
    for (v, view) in views.iter().enumerate() {
        let total = f64::from(view.width * view.height);
        let (w, h) = (f64::from(view.width), f64::from(view.height));
        let seen = objects_in(view);
        for (&id, s) in &seen {
            let Some(object) = object_of.get(&(id as u32)) else { continue };
            let t = traits_of.entry(id as u32).or_insert_with(|| traits(profile, house, object)).clone();
            let fraction = s.pixels as f64 / total;
            let b = biased_box(&t, id, &seen, w, h);
            let (bw, bh) = (b[2] - b[0], b[3] - b[1]);
            let j = |rng: &mut Rng, s: f64| rng.normal() * k.jitter * s;
            let jittered =
                [b[0] + j(&mut rng, bw), b[1] + j(&mut rng, bh), b[2] + j(&mut rng, bw), b[3] + j(&mut rng, bh)];
            // Mostly clipped to the image like a model would, but sometimes slightly outside: the parser rejects those.
            let clip = rng.chance(0.95);
            let b = jittered.map(|x| if clip { x.clamp(0.0, 1.0) } else { x });
            let p = k.max_p / (1.0 + (k.half_fraction / fraction.max(1e-9)).powi(2));
            let detect = rng.chance(p);
            match (&t.label, t.missed) {
                (Some(label), false) if detect => {
                    let truth = &object.category;
                    let one_off = rng.chance(k.confusion);
                    let label = if one_off {
                        confuse(truth, rng.chance(k.out_of_vocabulary / k.confusion))
                    } else {
                        label.clone()
                    };
                    let conf = (k.conf_mean + k.conf_sd * rng.normal() - 0.1 * (1.0 - p)).clamp(0.3, 0.99);
                    items.push((v, label, b, conf));
                }
                (None, false) if rng.chance(k.false_positive * (fraction * 50.0).min(1.0)) => {
                    // A one-off hallucination on a distractor.
                    let label = ["chair", "tv_monitor", "sofa", "bed", "plant", "toilet"][rng.index(6)].to_owned();
                    let conf = (k.conf_mean - 0.1 + k.conf_sd * rng.normal()).clamp(0.3, 0.95);
                    items.push((v, label, b, conf));
                }
                _ => {}
            }
        }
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
    if rng.chance(k.malformed) {
        // A truncated answer: the parser must record an error, not stop.
        let cut = text.len() / 2;
        text.truncate(cut);
    } else if rng.chance(0.3) {
        text = format!("```json\n{text}\n```");
    }
    text
}
