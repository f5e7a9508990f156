//! The local Qwen parsers (REFERENCE.md §3, `local_rgbd_semantics.py`), for responses recorded from a
//! small local model on the 90° camera: `qwen-panorama-v1` reads boxes on the 1280×720 2×2 panorama the
//! model was shown and assigns each to its tile; `qwen-view-v1` is the repair path on 0–1000 per-view
//! coordinates, recovering `bbox_2d`/`label` pairs from malformed JSON.
//!
//! Both return items in the same shape as [`super::parser`], with the box normalised to its view.

use super::json::{Value, loads};
use super::parser::{Item, statuses};
use sstg_core::categories::is_benchmark_category;

/// Parser version of the panorama parser.
pub const PANORAMA_VERSION: &str = "qwen-panorama-v1";
/// Parser version of the per-view repair parser.
pub const VIEW_VERSION: &str = "qwen-view-v1";
/// The local parsers' confidence cut.
pub const MIN_CONFIDENCE: f64 = 0.55;
/// Confidence when the model gives none.
pub const DEFAULT_CONFIDENCE: f64 = 0.7;
/// Panorama tile size, pixels.
pub const TILE: (f64, f64) = (640.0, 360.0);

fn greedy(s: &str, open: char, close: char) -> Option<&str> {
    let (a, b) = (s.find(open)?, s.rfind(close)?);
    (a < b).then(|| &s[a..=b])
}

fn items_of(raw: &str) -> Result<Vec<Value>, String> {
    let cleaned = raw.trim().replace("```json", "").replace("```", "");
    let text = greedy(&cleaned, '[', ']').or_else(|| greedy(&cleaned, '{', '}'));
    let Some(text) = text else { return Ok(Vec::new()) };
    match loads(text)? {
        Value::List(xs) => Ok(xs),
        d @ Value::Dict(_) => match d.get("detections") {
            Some(Value::List(xs)) => Ok(xs.clone()),
            _ => Ok(vec![d]),
        },
        _ => Ok(Vec::new()),
    }
}

fn label_of(item: &Value) -> Option<String> {
    match item.get("label").or_else(|| item.get("category")) {
        Some(Value::Str(s)) => Some(s.clone()),
        _ => None,
    }
}

fn number(v: &Value) -> Option<f64> {
    match v {
        Value::Int(i) => Some(*i as f64),
        Value::Float(f) => Some(*f),
        _ => None,
    }
}

fn confidence_of(item: &Value) -> Option<f64> {
    match item.get("confidence") {
        None => Some(DEFAULT_CONFIDENCE),
        Some(v) => number(v),
    }
}

fn box_of(item: &Value) -> Option<[f64; 4]> {
    match item.get("bbox_2d") {
        Some(Value::List(xs)) if xs.len() == 4 => {
            let v: Option<Vec<f64>> = xs.iter().map(number).collect();
            v.map(|v| [v[0], v[1], v[2], v[3]])
        }
        _ => None,
    }
}

fn item(category: Option<String>, confidence: Option<f64>, view: i64, bbox: Option<[f64; 4]>) -> Item {
    Item { status: statuses::OK, view_index: Some(view), category, confidence, bbox, scaled_from_1000: false }
}

fn judge(it: &mut Item, accepts: &dyn Fn(&str) -> bool) {
    let c = it.confidence.unwrap_or(f64::NAN);
    it.status = if !it.category.as_deref().is_some_and(accepts) {
        statuses::CATEGORY
    } else if !c.is_finite() {
        statuses::NONFINITE_CONFIDENCE
    } else if c < MIN_CONFIDENCE {
        statuses::LOW_CONFIDENCE
    } else {
        it.status
    };
}

/// `parse(raw)`: boxes in panorama pixels, each assigned to the tile it lies in (a box spanning two
/// tiles is rejected as `rejected_box`).
pub fn parse_panorama(raw: &str) -> Result<Vec<Item>, String> {
    parse_panorama_in(raw, &is_benchmark_category)
}

/// [`parse_panorama`], keeping the categories `accepts` takes.
pub fn parse_panorama_in(raw: &str, accepts: &dyn Fn(&str) -> bool) -> Result<Vec<Item>, String> {
    let mut out = Vec::new();
    for v in items_of(raw)? {
        let (tw, th) = TILE;
        let Some(b) = box_of(&v) else {
            out.push(Item { status: statuses::BAD_BBOX, ..item(label_of(&v), confidence_of(&v), -1, None) });
            continue;
        };
        let [x1, y1, x2, y2] = b;
        let valid = 0.0 <= x1 && x1 < x2 && x2 <= 2.0 * tw && 0.0 <= y1 && y1 < y2 && y2 <= 2.0 * th;
        let col = (u8::from(x1 >= tw), u8::from(x2 > tw));
        let row = (u8::from(y1 >= th), u8::from(y2 > th));
        let (c, r) = (f64::from(col.0), f64::from(row.0));
        let view = i64::from(row.0 * 2 + col.0);
        let norm = [(x1 - c * tw) / tw, (y1 - r * th) / th, (x2 - c * tw) / tw, (y2 - r * th) / th];
        let mut it = item(label_of(&v), confidence_of(&v), view, Some(norm));
        if !valid || col.0 != col.1 || row.0 != row.1 {
            it.status = statuses::BOX;
        }
        judge(&mut it, accepts);
        out.push(it);
    }
    Ok(out)
}

/// `parse_view(raw, view)`: boxes on 0–1000 coordinates of one view; on malformed JSON, the
/// `"bbox_2d": [...]` and `"label": "..."` pairs are recovered from the text.
pub fn parse_view(raw: &str, view: i64) -> Vec<Item> {
    parse_view_in(raw, view, &is_benchmark_category)
}

/// [`parse_view`], keeping the categories `accepts` takes.
pub fn parse_view_in(raw: &str, view: i64, accepts: &dyn Fn(&str) -> bool) -> Vec<Item> {
    let values = items_of(raw).unwrap_or_else(|_| recover(raw));
    values
        .iter()
        .map(|v| {
            let Some(b) = box_of(v) else {
                return Item { status: statuses::BAD_BBOX, ..item(label_of(v), confidence_of(v), view, None) };
            };
            let norm = b.map(|x| x / 1000.0);
            let mut it = item(label_of(v), confidence_of(v), view, Some(norm));
            if !(0.0 <= norm[0]
                && norm[0] < norm[2]
                && norm[2] <= 1.0
                && 0.0 <= norm[1]
                && norm[1] < norm[3]
                && norm[3] <= 1.0)
            {
                it.status = statuses::BOX;
            }
            judge(&mut it, accepts);
            it
        })
        .collect()
}

/// The regex repair: each `"bbox_2d": [a, b, c, d]` with the next `"label": "..."` after it.
fn recover(raw: &str) -> Vec<Value> {
    let mut out = Vec::new();
    let mut rest = raw;
    while let Some(i) = rest.find("\"bbox_2d\"") {
        rest = &rest[i + 9..];
        let (Some(a), Some(b)) = (rest.find('['), rest.find(']')) else { break };
        if b < a {
            break;
        }
        let nums: Vec<Value> =
            rest[a + 1..b].split(',').filter_map(|s| s.trim().parse::<f64>().ok()).map(Value::Float).collect();
        rest = &rest[b..];
        let label = rest.find("\"label\"").and_then(|j| {
            let after = &rest[j + 7..];
            let q1 = after.find('"')?;
            let q2 = after[q1 + 1..].find('"')?;
            Some(after[q1 + 1..q1 + 1 + q2].to_owned())
        });
        let mut kv = vec![("bbox_2d".to_owned(), Value::List(nums))];
        if let Some(l) = label {
            kv.push(("label".to_owned(), Value::Str(l)));
        }
        out.push(Value::Dict(kv));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The authors' `tests/test_local_rgbd_semantics.py`.
    #[test]
    fn authors_local_parser_cases() {
        assert_eq!(parse_panorama("```json\n[]\n```").unwrap(), vec![]);
        let items = parse_panorama(r#"[{"bbox_2d":[700,400,900,600],"label":"chair","confidence":0.8}]"#).unwrap();
        assert_eq!(items.len(), 1);
        assert_eq!((items[0].status.as_str(), items[0].view_index), ("ok", Some(3)));
        let (u, v) = items[0].center().unwrap();
        assert!((u - 0.25).abs() < 1e-12 && (v - 140.0 / 360.0).abs() < 1e-12, "{u} {v}");
        let items = parse_view(r#"[{"bbox_2d":[100,200,500,800],"label":"plant","confidence":0.9}]"#, 2);
        assert_eq!(items.len(), 1);
        let it = &items[0];
        assert_eq!(
            (it.status.as_str(), it.category.as_deref(), it.confidence, it.view_index),
            ("ok", Some("plant"), Some(0.9), Some(2))
        );
        assert_eq!(it.center(), Some((0.3, 0.5)));
        assert_eq!(it.bbox, Some([0.1, 0.2, 0.5, 0.8]));
    }

    #[test]
    fn spanning_boxes_are_rejected_and_broken_json_is_repaired() {
        let items = parse_panorama(r#"[{"bbox_2d":[600,10,700,100],"label":"bed"}]"#).unwrap();
        assert_eq!(items[0].status.as_str(), "rejected_box");
        let items = parse_view(r#"[{"bbox_2d": [100, 200, 500, 800], "label": "sofa", "confidence": 0.9"#, 1);
        assert_eq!(items.len(), 1);
        assert_eq!((items[0].status.as_str(), items[0].category.as_deref()), ("ok", Some("sofa")));
    }
}
