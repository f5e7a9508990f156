//! The mapping detector's response parser, version `bbox-norm-or-1000-v2`, exactly as the authors' code
//! (REFERENCE.md §3, `peterai_rgbd_semantics.py:parse_output`):
//!
//! 1. strip, drop the Markdown fences, take the text from the first `{` to the last `}` (greedy);
//! 2. `json.loads` it (Python semantics: [`super::json`]) and iterate `detections`;
//! 3. per item: `category` (or `label` only when `category` is absent), `int(view_index)`,
//!    `float(confidence)`, four `float`s of `bbox_norm`: a `TypeError`/`ValueError` skips the item, a missing
//!    key fails the whole response (a `KeyError`, as in Python);
//! 4. the 1000-scale rule: if the largest coordinate is above 1 and all four lie in [0, 1000], divide by 1000;
//! 5. reject a category that is not exactly one of the six, a view outside 0–3;
//! 6. reject confidence below 0.60 and boxes that are not `0 ≤ x1 < x2 ≤ 1`, `0 ≤ y1 < y2 ≤ 1` (no clamping).
//!
//! One departure: a non-finite confidence (`NaN`, `Infinity`) passes the authors' `< 0.60` test; here it is
//! rejected as `rejected_nonfinite_confidence`, since no ranking or fusion is defined on it.
//! Every item gets a status, so SQL can count why detections were dropped.

use super::json::{Value, loads};
use sstg_core::categories::is_benchmark_category;

/// The parser version recorded in `responses`.
pub const PARSER_VERSION: &str = "bbox-norm-or-1000-v2";
/// The authors' confidence cut.
pub const MIN_CONFIDENCE: f64 = 0.60;

/// One item of `detections`, parsed or not.
#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    /// `ok` or why not (see [`statuses`]).
    pub status: Status,
    /// The view index, when it converted.
    pub view_index: Option<i64>,
    /// The category, when it was a string.
    pub category: Option<String>,
    /// The confidence, when it converted.
    pub confidence: Option<f64>,
    /// The box (after the 1000 rule), when it converted.
    pub bbox: Option<[f64; 4]>,
    /// Whether the 1000-scale rule divided the box.
    pub scaled_from_1000: bool,
}

/// The statuses an item can have (the `detections.status` vocabulary).
pub use sstg_tables::detections::Status;

/// The statuses by the names the parser's rules use.
pub mod statuses {
    use super::Status;
    /// Kept.
    pub const OK: Status = Status::Ok;
    /// `int(view_index)` failed.
    pub const BAD_VIEW_INDEX: Status = Status::SkippedBadViewIndex;
    /// `float(confidence)` failed.
    pub const BAD_CONFIDENCE: Status = Status::SkippedBadConfidence;
    /// `bbox_norm` is not four numbers.
    pub const BAD_BBOX: Status = Status::SkippedBadBbox;
    /// Not one of the six categories (exact, case-sensitive).
    pub const CATEGORY: Status = Status::RejectedCategory;
    /// View outside 0–3.
    pub const VIEW: Status = Status::RejectedViewIndex;
    /// Confidence below 0.60.
    pub const LOW_CONFIDENCE: Status = Status::RejectedLowConfidence;
    /// Confidence NaN or infinite.
    pub const NONFINITE_CONFIDENCE: Status = Status::RejectedNonfiniteConfidence;
    /// Box outside [0, 1] or empty.
    pub const BOX: Status = Status::RejectedBox;
}

impl Item {
    /// The box centre (u, v).
    pub fn center(&self) -> Option<(f64, f64)> {
        self.bbox.map(|b| (f64::midpoint(b[0], b[2]), f64::midpoint(b[1], b[3])))
    }
}

/// Python's `int(x)`; `Err(true)` for an uncaught error (`OverflowError`), `Err(false)` for a
/// `TypeError`/`ValueError`.
fn py_int(v: &Value) -> Result<i64, bool> {
    match v {
        Value::Bool(b) => Ok(i64::from(*b)),
        Value::Int(i) => i64::try_from(*i).map_err(|_| false),
        Value::Float(f) if f.is_nan() => Err(false),
        Value::Float(f) if f.is_infinite() => Err(true),
        Value::Float(f) => Ok(f.trunc() as i64),
        Value::Str(s) => {
            let t = s.trim();
            let digits = t.strip_prefix(['+', '-']).unwrap_or(t);
            let ok = !digits.is_empty()
                && !digits.starts_with('_')
                && !digits.ends_with('_')
                && !digits.contains("__")
                && digits.chars().all(|c| c.is_ascii_digit() || c == '_');
            if ok { t.replace('_', "").parse::<i64>().map_err(|_| false) } else { Err(false) }
        }
        _ => Err(false),
    }
}

/// Python's `float(x)`.
fn py_float(v: &Value) -> Option<f64> {
    match v {
        Value::Bool(b) => Some(f64::from(u8::from(*b))),
        Value::Int(i) => Some(*i as f64),
        Value::Float(f) => Some(*f),
        Value::Str(s) => py_float_str(s),
        _ => None,
    }
}

fn py_float_str(s: &str) -> Option<f64> {
    let t = s.trim();
    let lower = t.to_ascii_lowercase();
    let body = lower.strip_prefix(['+', '-']).unwrap_or(&lower);
    let sign = if lower.starts_with('-') { -1.0 } else { 1.0 };
    match body {
        "nan" => return Some(f64::NAN),
        "inf" | "infinity" => return Some(sign * f64::INFINITY),
        _ => {}
    }
    if t.contains("__") || t.starts_with('_') || t.ends_with('_') {
        return None;
    }
    let cleaned = t.replace('_', "");
    if cleaned.is_empty() || !cleaned.chars().all(|c| c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '+' | '-')) {
        return None;
    }
    cleaned.parse().ok()
}

/// `x1, y1, x2, y2 = map(float, bbox)`: four floats, or `None` (the item is skipped).
fn py_bbox(v: Option<&Value>) -> Option<[f64; 4]> {
    let items: Vec<Option<f64>> = match v? {
        Value::List(xs) => xs.iter().map(py_float).collect(),
        Value::Str(s) => s.chars().map(|c| py_float_str(&c.to_string())).collect(),
        Value::Dict(kv) => kv.iter().map(|(k, _)| py_float_str(k)).collect(),
        _ => return None,
    };
    let floats: Option<Vec<f64>> = items.into_iter().collect();
    let f = floats?;
    (f.len() == 4).then(|| [f[0], f[1], f[2], f[3]])
}

/// Python's `max` over four floats (the first wins unless a later one is greater; NaN never is).
fn py_max(b: &[f64; 4]) -> f64 {
    b[1..].iter().fold(b[0], |m, &v| if v > m { v } else { m })
}

/// Parses one raw response into its items, or the reason the whole response fails; the six benchmark
/// categories are kept (REFERENCE.md §3).
pub fn parse(raw: &str) -> Result<Vec<Item>, String> {
    parse_in(raw, &is_benchmark_category)
}

/// [`parse`], keeping the categories `accepts` takes (a configured vocabulary, `detect.categories`).
pub fn parse_in(raw: &str, accepts: &dyn Fn(&str) -> bool) -> Result<Vec<Item>, String> {
    let cleaned = raw.trim().replace("```json", "").replace("```", "");
    let (Some(start), Some(end)) = (cleaned.find('{'), cleaned.rfind('}')) else {
        return Err("no JSON object in the response (nothing from '{' to '}')".into());
    };
    if end < start {
        return Err("no JSON object in the response (nothing from '{' to '}')".into());
    }
    let data = loads(&cleaned[start..=end]).map_err(|e| format!("not JSON: {e}"))?;
    let Value::Dict(_) = data else {
        return Err(format!("the JSON is a {}, not an object", data.type_name()));
    };
    let list: Vec<&Value> = match data.get("detections") {
        None => Vec::new(),
        Some(Value::List(xs)) => xs.iter().collect(),
        // Iterating an empty dict or string yields nothing in Python; anything else fails below.
        Some(Value::Dict(kv)) if kv.is_empty() => Vec::new(),
        Some(Value::Str(s)) if s.is_empty() => Vec::new(),
        Some(other) => return Err(format!("\"detections\" is a {}, not a list of objects", other.type_name())),
    };
    let mut out = Vec::with_capacity(list.len());
    for (i, item) in list.into_iter().enumerate() {
        if !matches!(item, Value::Dict(_)) {
            return Err(format!("detection {i} is a {}, not an object", item.type_name()));
        }
        let category = match item.get("category") {
            Some(v) => v.clone(),
            None => item.get("label").cloned().unwrap_or(Value::Null),
        };
        let category = match category {
            Value::Str(s) => Some(s),
            _ => None,
        };
        let mut it = Item {
            status: statuses::OK,
            view_index: None,
            category,
            confidence: None,
            bbox: None,
            scaled_from_1000: false,
        };
        let view = item.get("view_index").ok_or_else(|| format!("detection {i} has no \"view_index\""))?;
        match py_int(view) {
            Ok(v) => it.view_index = Some(v),
            Err(true) => return Err(format!("detection {i}: view_index {view:?} cannot be an integer")),
            Err(false) => {
                it.status = statuses::BAD_VIEW_INDEX;
                out.push(it);
                continue;
            }
        }
        let conf = item.get("confidence").ok_or_else(|| format!("detection {i} has no \"confidence\""))?;
        let Some(c) = py_float(conf) else {
            it.status = statuses::BAD_CONFIDENCE;
            out.push(it);
            continue;
        };
        it.confidence = Some(c);
        let Some(mut b) = py_bbox(item.get("bbox_norm")) else {
            it.status = statuses::BAD_BBOX;
            out.push(it);
            continue;
        };
        if py_max(&b) > 1.0 && b.iter().all(|v| (0.0..=1000.0).contains(v)) {
            b = b.map(|v| v / 1000.0);
            it.scaled_from_1000 = true;
        }
        it.bbox = Some(b);
        let c = it.confidence.unwrap_or(f64::NAN);
        let view = it.view_index.unwrap_or(-1);
        it.status = if !it.category.as_deref().is_some_and(accepts) {
            statuses::CATEGORY
        } else if !(0..=3).contains(&view) {
            statuses::VIEW
        } else if !c.is_finite() {
            statuses::NONFINITE_CONFIDENCE
        } else if c < MIN_CONFIDENCE {
            statuses::LOW_CONFIDENCE
        } else if !(0.0 <= b[0] && b[0] < b[2] && b[2] <= 1.0 && 0.0 <= b[1] && b[1] < b[3] && b[3] <= 1.0) {
            statuses::BOX
        } else {
            statuses::OK
        };
        out.push(it);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn statuses_of(raw: &str) -> Vec<&'static str> {
        parse(raw).unwrap().iter().map(|i| i.status.as_str()).collect()
    }

    fn det(view: &str, cat: &str, bbox: &str, conf: &str) -> String {
        format!(r#"{{"view_index": {view}, "category": {cat}, "bbox_norm": {bbox}, "confidence": {conf}}}"#)
    }

    #[test]
    fn a_plain_response_parses() {
        let raw = format!(r#"{{"detections": [{}]}}"#, det("2", "\"sofa\"", "[0.1, 0.2, 0.5, 0.8]", "0.9"));
        let items = parse(&raw).unwrap();
        assert_eq!(items.len(), 1);
        let it = &items[0];
        assert_eq!((it.status.as_str(), it.view_index, it.category.as_deref()), ("ok", Some(2), Some("sofa")));
        assert_eq!(it.center(), Some((0.3, 0.5)));
    }

    #[test]
    fn fences_and_prose_around_the_json_are_ignored_greedily() {
        let raw = format!(
            "Here you go:\n```json\n{{\"detections\": [{}]}}\n```\nHope this helps {{:}}",
            det("0", "\"bed\"", "[0.1, 0.1, 0.2, 0.2]", "0.7")
        );
        // Greedy: the text runs to the last '}', which makes it invalid JSON, as in Python.
        assert!(parse(&raw).unwrap_err().contains("not JSON"));
        let raw = format!("```json\n{{\"detections\": [{}]}}\n```", det("0", "\"bed\"", "[0.1, 0.1, 0.2, 0.2]", "0.7"));
        assert_eq!(statuses_of(&raw), ["ok"]);
    }

    #[test]
    fn the_1000_rule_and_its_quirk() {
        let raw = format!(r#"{{"detections": [{}]}}"#, det("1", "\"chair\"", "[100, 200, 900, 800]", "0.8"));
        let it = &parse(&raw).unwrap()[0];
        assert!(it.scaled_from_1000);
        assert_eq!(it.bbox, Some([0.1, 0.2, 0.9, 0.8]));
        // Slightly over 1 and all within [0, 1000]: divided, a tiny valid box.
        let raw = format!(r#"{{"detections": [{}]}}"#, det("1", "\"chair\"", "[0.5, 0.5, 1.2, 0.9]", "0.8"));
        let it = &parse(&raw).unwrap()[0];
        assert_eq!((it.status.as_str(), it.scaled_from_1000), ("ok", true));
        assert_eq!(it.bbox, Some([0.0005, 0.0005, 0.0012, 0.0009]));
        // Out of [0, 1000] on one side: not scaled, and rejected (never clamped).
        let raw = format!(r#"{{"detections": [{}]}}"#, det("1", "\"chair\"", "[-0.1, 0.2, 0.5, 0.9]", "0.8"));
        assert_eq!(statuses_of(&raw), ["rejected_box"]);
    }

    #[test]
    fn conversions_follow_python() {
        let d =
            |view: &str| format!(r#"{{"detections": [{}]}}"#, det(view, "\"plant\"", "[0.1, 0.1, 0.2, 0.2]", "0.9"));
        assert_eq!(parse(&d("2.9")).unwrap()[0].view_index, Some(2), "a float is truncated");
        assert_eq!(parse(&d("\"2\"")).unwrap()[0].view_index, Some(2), "a numeric string is accepted");
        assert_eq!(parse(&d("true")).unwrap()[0].view_index, Some(1), "int(True) is 1");
        assert_eq!(statuses_of(&d("\"2.0\"")), ["skipped_bad_view_index"]);
        assert_eq!(statuses_of(&d("null")), ["skipped_bad_view_index"]);
        assert_eq!(statuses_of(&d("7")), ["rejected_view_index"]);
        assert!(parse(&d("Infinity")).is_err(), "int(inf) raises OverflowError, which is not caught");
        let c = |conf: &str| format!(r#"{{"detections": [{}]}}"#, det("0", "\"plant\"", "[0.1, 0.1, 0.2, 0.2]", conf));
        assert_eq!(statuses_of(&c("\"0.9\"")), ["ok"]);
        assert_eq!(statuses_of(&c("0.59")), ["rejected_low_confidence"]);
        assert_eq!(statuses_of(&c("0.6")), ["ok"]);
        assert_eq!(statuses_of(&c("NaN")), ["rejected_nonfinite_confidence"]);
        assert_eq!(statuses_of(&c("\"high\"")), ["skipped_bad_confidence"]);
        assert_eq!(statuses_of(&c("[0.9]")), ["skipped_bad_confidence"]);
        let b = |bbox: &str| format!(r#"{{"detections": [{}]}}"#, det("0", "\"plant\"", bbox, "0.9"));
        assert_eq!(statuses_of(&b("[0.1, 0.1, 0.2]")), ["skipped_bad_bbox"]);
        assert_eq!(statuses_of(&b("null")), ["skipped_bad_bbox"]);
        assert_eq!(statuses_of(&b("[0.1, \"0.1\", 0.2, 0.2]")), ["ok"]);
        assert_eq!(statuses_of(&b("[0.2, 0.1, 0.1, 0.2]")), ["rejected_box"]);
        assert_eq!(statuses_of(&b("[0.1, 0.1, 0.1, 0.2]")), ["rejected_box"], "x1 < x2 strictly");
    }

    #[test]
    fn categories_are_exact_with_label_only_as_a_fallback() {
        let one = |item: &str| format!(r#"{{"detections": [{item}]}}"#);
        let base = r#""view_index": 0, "bbox_norm": [0.1, 0.1, 0.2, 0.2], "confidence": 0.9"#;
        for (cat, status) in [
            ("tv_monitor", "ok"),
            ("tv", "rejected_category"),
            ("Chair", "rejected_category"),
            ("couch", "rejected_category"),
        ] {
            assert_eq!(statuses_of(&one(&format!(r#"{{"category": "{cat}", {base}}}"#))), [status], "{cat}");
        }
        assert_eq!(statuses_of(&one(&format!(r#"{{"label": "sofa", {base}}}"#))), ["ok"]);
        assert_eq!(
            statuses_of(&one(&format!(r#"{{"category": null, "label": "sofa", {base}}}"#))),
            ["rejected_category"],
            "label is used only when category is absent"
        );
        assert_eq!(statuses_of(&one(&format!(r#"{{"category": 5, {base}}}"#))), ["rejected_category"]);
    }

    #[test]
    fn malformed_responses_fail_whole_with_a_reason() {
        for (raw, why) in [
            ("I see a sofa.", "no JSON object"),
            ("{\"detections\": [}", "not JSON"),
            ("{\"detections\": 5}", "is a int"),
            ("{\"detections\": [1]}", "detection 0 is a int"),
            ("{\"detections\": [{\"category\": \"bed\", \"confidence\": 0.9}]}", "no \"view_index\""),
            ("{\"detections\": [{\"view_index\": 0, \"category\": \"bed\"}]}", "no \"confidence\""),
        ] {
            let err = parse(raw).unwrap_err();
            assert!(err.contains(why), "{raw}: {err}");
        }
        assert_eq!(parse("{}").unwrap(), vec![]);
        assert_eq!(parse("{\"detections\": []}").unwrap(), vec![]);
        assert_eq!(parse("{\"detections\": {}}").unwrap(), vec![]);
        // Duplicates are kept; fusion deduplicates later.
        let d = r#"{"view_index": 0, "category": "bed", "bbox_norm": [0.1, 0.1, 0.2, 0.2], "confidence": 0.9}"#;
        assert_eq!(statuses_of(&format!(r#"{{"detections": [{d}, {d}]}}"#)), ["ok", "ok"]);
    }
}
