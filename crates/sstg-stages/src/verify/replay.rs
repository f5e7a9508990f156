//! The `replay` verifier backend: recorded answers keyed by candidate signature.

use std::collections::BTreeMap;
use std::path::Path;

use sstg_tables::responses::Status;

use super::{Depth, Request, Response, Verifier};
use crate::error::{Error, Result, io};

/// Recorded verifier answers, JSON Lines: `{"signature": "...", "raw": "...", "depth_m": 1.2}` (`depth_m`
/// optional: the median depth over the box's central half, if it was measured).
///
/// To bring a real verifier's answers, run the stage once with an empty file: every verdict is `missing` and
/// carries the signature to answer (`SELECT DISTINCT signature FROM verdicts WHERE status = 'missing'`);
/// answer those and run it again.
pub struct ReplayVerifier {
    answers: BTreeMap<String, (Option<String>, Option<f64>)>,
}

impl ReplayVerifier {
    /// Reads `path`; a bad line is an error naming it.
    pub fn open(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(io("reading", path))?;
        let mut answers = BTreeMap::new();
        for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            let bad =
                |what: &str| Error::BadFile { path: path.to_path_buf(), problem: format!("line {}: {what}", i + 1) };
            let v: serde_json::Value = serde_json::from_str(line).map_err(|_| bad("not JSON"))?;
            let sig =
                v.get("signature").and_then(|s| s.as_str()).ok_or_else(|| bad("expected \"signature\" as a string"))?;
            let raw = v.get("raw").and_then(|s| s.as_str()).map(str::to_owned);
            answers.insert(sig.to_owned(), (raw, v.get("depth_m").and_then(serde_json::Value::as_f64)));
        }
        Ok(Self { answers })
    }
}

impl Verifier for ReplayVerifier {
    fn name(&self) -> String {
        "replay".into()
    }

    fn verify(&self, r: &Request) -> Result<Response> {
        Ok(match self.answers.get(&r.signature) {
            Some((raw, depth)) => Response {
                status: if raw.is_some() { Status::Ok } else { Status::RequestError },
                raw: raw.clone(),
                depth: Depth::Measured(*depth),
            },
            None => Response { status: Status::Missing, raw: None, depth: Depth::Measured(None) },
        })
    }
}
