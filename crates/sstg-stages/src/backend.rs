//! The backends of the detector and the verifier: the simulated model, recorded answers, or a live endpoint.

use sstg_stage_api::{Input, paths};

sstg_tables::vocabulary_enum! {
    /// A detector or verifier backend.
    pub enum Backend {
        /// The embedded world's simulated model.
        Sim = "sim",
        /// Recorded answers (JSON Lines).
        Replay = "replay",
        /// A live chat-completions endpoint ([`crate::chat`]).
        Openai = "openai",
    }
}

#[allow(clippy::derivable_impls)] // the vocabulary macro takes no `#[default]` on a variant
impl Default for Backend {
    fn default() -> Self {
        Self::Sim
    }
}

impl Backend {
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
