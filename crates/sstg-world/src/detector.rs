//! The simulated detector: per node, raw text in the paper's response format
//! (`{"detections":[{"view_index", "category", "bbox_norm", "confidence"}]}`), from the semantic images.
//!
//! It is noisy on purpose, so the real parser and every failure path are exercised: detection probability
//! rises with the object's visible pixel fraction, boxes jitter, confidences scatter (some under the 0.6
//! cut), false positives land on distractors, categories get confused (sofa↔bed, chair→sofa, plants missed),
//! boxes are sometimes given on a 0–1000 scale, sometimes in a ```json fence, and rarely the JSON is broken.
//!
//! Profiles (roughly the paper's detectors):
//!
//! | profile | like | half-detection at visible fraction | max p | box jitter | confidence | false positives / view | confusion | 0–1000 boxes | malformed |
//! |---|---|---|---|---|---|---|---|---|---|
//! | `strong` | GPT-5.4 | 0.3 % | 0.97 | 3 % | 0.90 ± 0.05 | 0.03 | 3 % | 10 % | 0.2 % |
//! | `mid` | MiMo | 0.6 % | 0.90 | 6 % | 0.82 ± 0.08 | 0.08 | 8 % | 30 % | 1 % |
//! | `weak` | Qwen-3B | 1.5 % | 0.75 | 12 % | 0.72 ± 0.10 | 0.15 | 15 % | 50 % | 5 % |

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::house::House;
use crate::rng::Rng;

/// A detector profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// Like GPT-5.4.
    Strong,
    /// Like MiMo.
    Mid,
    /// Like Qwen-3B.
    Weak,
}

struct Knobs {
    half_fraction: f64,
    max_p: f64,
    jitter: f64,
    conf_mean: f64,
    conf_sd: f64,
    false_positive: f64,
    confusion: f64,
    scale_1000: f64,
    malformed: f64,
}

impl Profile {
    /// Parses `strong`, `mid` or `weak`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "strong" => Some(Self::Strong),
            "mid" => Some(Self::Mid),
            "weak" => Some(Self::Weak),
            _ => None,
        }
    }

    /// The model name recorded in `responses`.
    pub fn model(self) -> &'static str {
        match self {
            Self::Strong => "sim-strong",
            Self::Mid => "sim-mid",
            Self::Weak => "sim-weak",
        }
    }

    fn knobs(self) -> Knobs {
        match self {
            Self::Strong => Knobs {
                half_fraction: 0.003,
                max_p: 0.97,
                jitter: 0.03,
                conf_mean: 0.90,
                conf_sd: 0.05,
                false_positive: 0.03,
                confusion: 0.03,
                scale_1000: 0.1,
                malformed: 0.002,
            },
            Self::Mid => Knobs {
                half_fraction: 0.006,
                max_p: 0.90,
                jitter: 0.06,
                conf_mean: 0.82,
                conf_sd: 0.08,
                false_positive: 0.08,
                confusion: 0.08,
                scale_1000: 0.3,
                malformed: 0.01,
            },
            Self::Weak => Knobs {
                half_fraction: 0.015,
                max_p: 0.75,
                jitter: 0.12,
                conf_mean: 0.72,
                conf_sd: 0.10,
                false_positive: 0.15,
                confusion: 0.15,
                scale_1000: 0.5,
                malformed: 0.05,
            },
        }
    }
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

fn confuse(category: &str) -> String {
    match category {
        "sofa" => "bed",
        "bed" | "chair" => "sofa",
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

/// The simulated detector's raw answer for the four views of one node.
///
/// Deterministic in (`profile`, `seed`, scene, node): the same capture gives the same text.
pub fn respond(profile: Profile, seed: u64, house: &House, node_id: u32, views: &[SemanticView<'_>]) -> String {
    let k = profile.knobs();
    let mut rng = Rng::new(
        seed ^ u64::from(node_id).wrapping_mul(0x9e37_79b9),
        &format!("detect/{}/{}", house.scene_id, node_id),
    );
    let category_of: BTreeMap<u32, &str> = house.objects.iter().map(|o| (o.id, o.category.as_str())).collect();
    let mut items = Vec::new();
    for (v, view) in views.iter().enumerate() {
        let total = f64::from(view.width * view.height);
        for (id, seen) in objects_in(view) {
            let Some(&category) = category_of.get(&(id as u32)) else { continue };
            let fraction = seen.pixels as f64 / total;
            let benchmark = sstg_core::categories::is_benchmark_category(category);
            let (w, h) = (f64::from(view.width), f64::from(view.height));
            let bbox = [
                f64::from(seen.min[0]) / w,
                f64::from(seen.min[1]) / h,
                f64::from(seen.max[0] + 1) / w,
                f64::from(seen.max[1] + 1) / h,
            ];
            let (bw, bh) = (bbox[2] - bbox[0], bbox[3] - bbox[1]);
            let j = |rng: &mut Rng, s: f64| rng.normal() * k.jitter * s;
            let jittered = [
                bbox[0] + j(&mut rng, bw),
                bbox[1] + j(&mut rng, bh),
                bbox[2] + j(&mut rng, bw),
                bbox[3] + j(&mut rng, bh),
            ];
            // Mostly clipped to the image like a model would, but sometimes slightly outside: the parser rejects those.
            let clip = rng.chance(0.95);
            let b = jittered.map(|x| if clip { x.clamp(0.0, 1.0) } else { x });
            if benchmark {
                let mut p = k.max_p / (1.0 + (k.half_fraction / fraction.max(1e-9)).powi(2));
                if category == "plant" {
                    p *= 0.8; // plants are missed more often
                }
                if !rng.chance(p) {
                    continue;
                }
                let label = if rng.chance(k.confusion) { confuse(category) } else { category.to_owned() };
                let conf = (k.conf_mean + k.conf_sd * rng.normal() - 0.1 * (1.0 - p)).clamp(0.3, 0.99);
                items.push((v, label, b, conf));
            } else if rng.chance(k.false_positive * (fraction * 50.0).min(1.0)) {
                // A distractor mistaken for a benchmark object.
                let label = ["chair", "tv_monitor", "sofa", "bed", "plant", "toilet"][rng.index(6)].to_owned();
                let conf = (k.conf_mean - 0.1 + k.conf_sd * rng.normal()).clamp(0.3, 0.95);
                items.push((v, label, b, conf));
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
