//! The replay backend: recorded detector answers in JSON Lines, one request per line:
//! `{"scene_id": "...", "node_id": 12, "model": "gpt-5.4", "prompt_version": "...", "raw": "<text>"}`,
//! optional `latency_s`, `usage` (`prompt_tokens`, `completion_tokens`), `error` (a failed request, with `raw`
//! absent or null, recorded as it was written) and `backend` (the live run's `backend` column: when every line
//! names the same one, the replay's rows carry it, so an exported run replays byte for byte).
//! Only `raw` is parsed; nothing else in the line is trusted. A later line for the same node replaces an
//! earlier one (a re-request); nodes without a line are recorded as `missing`; lines for nodes that have
//! no views are listed in the notes.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde_json::Value;
use sstg_tables::views::ViewRow;

use super::{Answer, Detector};
use crate::error::{Error, Result, io};

#[derive(Debug, Clone)]
struct Line {
    number: usize,
    model: String,
    prompt_version: String,
    raw: Option<String>,
    error: Option<String>,
    latency_s: Option<f64>,
    tokens: (Option<u32>, Option<u32>),
    backend: Option<String>,
}

/// Recorded answers keyed by scene and node.
#[derive(Debug)]
pub struct ReplayDetector {
    path: PathBuf,
    lines: BTreeMap<(String, u32), Line>,
    replaced: usize,
    used: Mutex<BTreeSet<(String, u32)>>,
}

impl ReplayDetector {
    /// Reads `path`. A line that is not a JSON object with `scene_id` (string), `node_id` (non-negative
    /// integer) and `raw` (string) or `error` is an error naming the line.
    pub fn open(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(io("reading", path))?;
        Self::parse(path, &text)
    }

    /// Reads recorded answers from `text` (`path` names it in messages), as [`ReplayDetector::open`] does.
    pub fn parse(path: &Path, text: &str) -> Result<Self> {
        let mut lines = BTreeMap::new();
        let mut replaced = 0;
        for (i, line) in text.lines().enumerate() {
            let number = i + 1;
            if line.trim().is_empty() {
                continue;
            }
            let bad =
                |what: String| Error::BadFile { path: path.to_path_buf(), problem: format!("line {number}: {what}") };
            let v: Value = serde_json::from_str(line).map_err(|e| bad(format!("not JSON ({e})")))?;
            let Value::Object(obj) = &v else { return Err(bad("expected a JSON object".into())) };
            let text_field = |key: &str| obj.get(key).and_then(Value::as_str).map(str::to_owned);
            let scene = text_field("scene_id").ok_or_else(|| bad("expected \"scene_id\" as a string".into()))?;
            let node = obj
                .get("node_id")
                .and_then(Value::as_u64)
                .and_then(|n| u32::try_from(n).ok())
                .ok_or_else(|| bad("expected \"node_id\" as a non-negative integer".into()))?;
            let raw = match obj.get("raw") {
                None | Some(Value::Null) => None,
                Some(Value::String(s)) => Some(s.clone()),
                Some(other) => return Err(bad(format!("\"raw\" must be the model's text as a string, got {other}"))),
            };
            let error = text_field("error");
            if raw.is_none() && error.is_none() {
                return Err(bad("expected \"raw\" (the model's text) or \"error\" (why the request failed)".into()));
            }
            let entry = Line {
                number,
                model: text_field("model").unwrap_or_default(),
                prompt_version: text_field("prompt_version").unwrap_or_default(),
                raw,
                error,
                latency_s: obj.get("latency_s").and_then(Value::as_f64),
                backend: text_field("backend"),
                tokens: {
                    let t = |k: &str| {
                        obj.get("usage")
                            .and_then(|u| u.get(k))
                            .and_then(Value::as_u64)
                            .and_then(|n| u32::try_from(n).ok())
                    };
                    (t("prompt_tokens"), t("completion_tokens"))
                },
            };
            if lines.insert((scene, node), entry).is_some() {
                replaced += 1;
            }
        }
        if lines.is_empty() {
            return Err(Error::BadFile {
                path: path.to_path_buf(),
                problem: "holds no recorded answer (expected one JSON object per line, one per request); an empty \
                          replay would record every node as missing"
                    .into(),
            });
        }
        Ok(Self { path: path.to_path_buf(), lines, replaced, used: Mutex::new(BTreeSet::new()) })
    }

    /// Lines read (after replacements).
    pub fn len(&self) -> usize {
        self.lines.len()
    }

    /// Whether no line was read.
    pub fn is_empty(&self) -> bool {
        self.lines.is_empty()
    }
}

/// The replay JSON Lines of `responses`, one line per response in table order: what a live run answered, with
/// its `backend` column, so `backend = "replay"` reproduces its tables offline.
/// A response with no answer (`missing`) has no line: a replay records it as missing again.
pub fn export(responses: &[sstg_tables::responses::ResponseRow]) -> String {
    let mut out = String::new();
    for r in responses {
        if r.raw.is_none() && r.error.is_none() {
            continue;
        }
        let mut line = serde_json::json!({
            "scene_id": r.scene_id, "node_id": r.node_id, "backend": r.backend, "model": r.model,
            "prompt_version": r.prompt_version, "raw": r.raw,
        });
        if r.raw.is_none() {
            line["error"] = serde_json::json!(r.error);
        }
        if let Some(l) = r.latency_s {
            line["latency_s"] = serde_json::json!(l);
        }
        if r.prompt_tokens.is_some() || r.completion_tokens.is_some() {
            line["usage"] =
                serde_json::json!({"prompt_tokens": r.prompt_tokens, "completion_tokens": r.completion_tokens});
        }
        out.push_str(&line.to_string());
        out.push('\n');
    }
    out
}

impl Detector for ReplayDetector {
    fn label(&self) -> Option<String> {
        let mut names = self.lines.values().map(|l| l.backend.clone());
        let first = names.next()??;
        names.all(|n| n.as_deref() == Some(first.as_str())).then_some(first)
    }

    fn respond(&self, scene: &str, node_id: u32, _views: &[&ViewRow]) -> Result<Answer> {
        let key = (scene.to_owned(), node_id);
        let Some(line) = self.lines.get(&key) else {
            return Ok(Answer {
                raw: None,
                error: Some(format!("{} has no line for scene {scene} node {node_id}", self.path.display())),
                status: sstg_tables::responses::Status::Missing,
                model: String::new(),
                prompt_version: String::new(),
                latency_s: None,
                prompt_tokens: None,
                completion_tokens: None,
            });
        };
        if let Ok(mut used) = self.used.lock() {
            used.insert(key);
        }
        let status = if line.raw.is_some() {
            sstg_tables::responses::Status::Ok
        } else {
            sstg_tables::responses::Status::RequestError
        };
        Ok(Answer {
            raw: line.raw.clone(),
            error: line.error.clone(),
            status,
            model: line.model.clone(),
            prompt_version: line.prompt_version.clone(),
            latency_s: line.latency_s,
            prompt_tokens: line.tokens.0,
            completion_tokens: line.tokens.1,
        })
    }

    fn notes(&self) -> Vec<String> {
        let mut notes = Vec::new();
        if self.replaced > 0 {
            notes.push(format!(
                "{}: {} lines replaced an earlier line for the same node",
                self.path.display(),
                self.replaced
            ));
        }
        let used = self.used.lock().map(|u| u.clone()).unwrap_or_default();
        let unused: Vec<String> = self
            .lines
            .iter()
            .filter(|(k, _)| !used.contains(*k))
            .map(|((s, n), l)| format!("{s}/{n} (line {})", l.number))
            .collect();
        if !unused.is_empty() {
            notes.push(format!(
                "{}: {} lines name nodes without views and were not used: {}",
                self.path.display(),
                unused.len(),
                unused.join(", ")
            ));
        }
        notes
    }
}
