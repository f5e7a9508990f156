//! The backends of the detector and the verifier: the simulated model, recorded answers, or a live endpoint.

use serde::Serialize;
use sstg_stage_api::{Input, paths};

/// A detector or verifier backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// The embedded world's simulated model.
    #[default]
    Sim,
    /// Recorded answers (JSON Lines).
    Replay,
    /// A live chat-completions endpoint ([`crate::chat`]).
    Openai,
}

impl Backend {
    /// The name in parameter files.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Sim => "sim",
            Self::Replay => "replay",
            Self::Openai => "openai",
        }
    }

    /// What the backend reads besides the stage's tables: the world (and, for detection, the captures'
    /// semantic images), or the recorded answers.
    pub fn inputs(self, sim: &[&'static str]) -> Vec<Input> {
        match self {
            Self::Sim => sim.iter().map(|p| Input::path(p)).collect(),
            Self::Replay => vec![Input::path(paths::REPLAY)],
            Self::Openai => Vec::new(),
        }
    }
}

impl std::fmt::Display for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.as_str())
    }
}
