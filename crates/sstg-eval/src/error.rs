//! The one error type of `sstg-eval`.

/// What can stop the evaluator.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A request or parameter that cannot be served.
    #[error("{0}")]
    BadInput(String),
    /// The embedded world (episodes and goals) could not be read.
    #[error(transparent)]
    World(#[from] sstg_world::Error),
    /// A stage-level failure (navigable space, tables).
    #[error(transparent)]
    Stages(#[from] sstg_stages::Error),
}

impl From<sstg_stage_api::Error> for Error {
    /// Through sstg-stages' error, which keeps the contract's variants.
    fn from(e: sstg_stage_api::Error) -> Self {
        Self::Stages(e.into())
    }
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
