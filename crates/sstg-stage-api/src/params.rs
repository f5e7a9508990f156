//! Stage parameters from `key=value` settings (`sstg stage NAME --set key=value`, and the pipeline files).
//!
//! Every stage's parameters are a `serde` struct with the paper's values as defaults and
//! `deny_unknown_fields`. A setting names a field (nested fields with dots); its value is read as JSON when
//! it parses as JSON (`0.8`, `true`, `"text"`) and as a plain string otherwise. An unknown key is an error
//! that lists the valid keys with their current values.

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

use crate::error::{Error, Result};

/// Splits `key=value`.
pub fn parse_setting(setting: &str) -> Result<(String, String)> {
    match setting.split_once('=') {
        Some((k, v)) if !k.trim().is_empty() => Ok((k.trim().to_owned(), v.trim().to_owned())),
        _ => Err(Error::BadInput(format!("setting {setting:?}: expected key=value, e.g. cluster_radius_m=1.5"))),
    }
}

/// The flattened `key = value` list of `params` (dotted keys for nested fields), sorted by key.
pub fn listing<P: Serialize>(params: &P) -> Vec<(String, String)> {
    let mut out = Vec::new();
    if let Ok(v) = serde_json::to_value(params) {
        flatten("", &v, &mut out);
    }
    out.sort();
    out
}

fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, String)>) {
    match v {
        Value::Object(map) => {
            for (k, child) in map {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&key, child, out);
            }
        }
        other => out.push((prefix.to_owned(), other.to_string())),
    }
}

/// `params` with each `(key, value)` applied in order.
pub fn apply<P: Serialize + DeserializeOwned>(stage: &str, params: &P, settings: &[(String, String)]) -> Result<P> {
    let mut root = serde_json::to_value(params).map_err(|e| Error::BadInput(format!("{stage} parameters: {e}")))?;
    for (key, raw) in settings {
        let valid = || listing(params).iter().map(|(k, v)| format!("{k} (now {v})")).collect::<Vec<_>>().join(", ");
        let no_parameter =
            || Error::BadInput(format!("{stage} has no parameter {key:?}; its parameters are: {}", valid()));
        // A key the parameters leave out while it has its default (`survey.epoch`, `survey.pose_noise.*`) is
        // still a key: it is added, and the parameters' own check (unknown fields are refused) decides.
        let mut added = false;
        let mut slot = &mut root;
        for part in key.split('.') {
            slot = match slot {
                Value::Object(map) => {
                    if !map.contains_key(part) {
                        map.insert(part.to_owned(), Value::Object(serde_json::Map::new()));
                        added = true;
                    }
                    map.get_mut(part).ok_or_else(|| unreachable_key(key))?
                }
                _ => return Err(no_parameter()),
            };
        }
        let value = serde_json::from_str::<Value>(raw).unwrap_or_else(|_| Value::String(raw.clone()));
        *slot = value;
        if let Some(text) = as_text::<P>(&root, key, raw) {
            root = text;
            continue;
        }
        serde_json::from_value::<P>(root.clone()).map_err(|e| {
            if added && e.to_string().contains("unknown field") {
                no_parameter()
            } else {
                Error::BadInput(format!("{stage}.{key} = {raw}: {e}; its parameters are: {}", valid()))
            }
        })?;
    }
    serde_json::from_value(root).map_err(|e| Error::BadInput(format!("{stage} parameters: {e}")))
}

/// `root` with the value at the dotted `path` taken as the text `raw`, when `root` does not decode as `P` only
/// because that value read as JSON (`0.5`, `true`) where a text parameter is (`survey.nodes = "0.5"`); `None` when
/// that is not the trouble.
pub fn as_text<P: DeserializeOwned>(root: &Value, path: &str, raw: &str) -> Option<Value> {
    let wants_text =
        serde_json::from_value::<P>(root.clone()).is_err_and(|e| e.to_string().contains("expected a string"));
    if !wants_text {
        return None;
    }
    let mut retry = root.clone();
    let mut at = &mut retry;
    for part in path.split('.') {
        at = at.get_mut(part)?;
    }
    if at.is_string() {
        return None;
    }
    *at = Value::String(raw.to_owned());
    serde_json::from_value::<P>(retry.clone()).is_ok().then_some(retry)
}

fn unreachable_key(key: &str) -> Error {
    Error::Internal(format!("parameter {key:?} vanished while being set"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct P {
        radius_m: f64,
        name: String,
        inner: Inner,
    }
    #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Inner {
        on: bool,
    }
    impl Default for P {
        fn default() -> Self {
            Self { radius_m: 1.2, name: "x".into(), inner: Inner::default() }
        }
    }
    impl Default for Inner {
        fn default() -> Self {
            Self { on: true }
        }
    }

    #[test]
    fn settings_apply_and_unknown_keys_list_the_valid_ones() {
        let set = |k: &str, v: &str| vec![(k.to_owned(), v.to_owned())];
        let p = apply("fuse", &P::default(), &set("radius_m", "1.5")).unwrap();
        assert_eq!(p.radius_m, 1.5);
        assert_eq!(apply("fuse", &P::default(), &set("name", "plain text")).unwrap().name, "plain text");
        assert!(!apply("fuse", &P::default(), &set("inner.on", "false")).unwrap().inner.on);
        let err = apply("fuse", &P::default(), &set("radius", "1")).unwrap_err().to_string();
        assert!(err.contains("no parameter \"radius\"") && err.contains("radius_m (now 1.2)"), "{err}");
        assert_eq!(apply("fuse", &P::default(), &set("name", "0.5")).unwrap().name, "0.5", "a number for a text key");
        let err = apply("fuse", &P::default(), &set("radius_m", "big")).unwrap_err().to_string();
        assert!(err.contains("fuse.radius_m = big"), "{err}");
        assert!(parse_setting("novalue").is_err());
        assert_eq!(parse_setting(" a = 1 ").unwrap(), ("a".into(), "1".into()));
    }
}
