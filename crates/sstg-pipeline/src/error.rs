//! The one error type of `sstg-pipeline`.

use std::path::{Path, PathBuf};

/// What can stop a pipeline.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A pipeline file, a `--set` or a combination of sections that cannot be run.
    #[error("{0}")]
    Spec(String),
    /// A broken invariant: a bug in sstg, not a mistake in the pipeline file.
    #[error("internal error (a bug in sstg, please report it): {0}")]
    Internal(String),
    /// A file or directory could not be read or written.
    #[error(transparent)]
    Io(#[from] sstg_core::fsx::FileError),
    /// A stage failed; `stage` is its id in the pipeline (e.g. `fuse` or `control.qwen3b_fov90.detect`).
    #[error("stage {stage}: {source}")]
    Stage {
        /// The stage id.
        stage: String,
        /// The cause.
        source: Box<Error>,
    },
    /// A cache entry or run record that is not what it should be.
    #[error("{path}: {problem}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// A mapping or planning stage.
    #[error(transparent)]
    Stages(#[from] sstg_stages::Error),
    /// The evaluator lane.
    #[error(transparent)]
    Eval(#[from] sstg_eval::Error),
    /// Tables.
    #[error(transparent)]
    Tables(#[from] sstg_tables::Error),
    /// The embedded world.
    #[error(transparent)]
    World(#[from] sstg_world::Error),
    /// SQL (the paper tables).
    #[error(transparent)]
    Sql(#[from] sstg_sql::Error),
    /// A stage's own error, through the stage contract.
    #[error(transparent)]
    Other(Box<dyn std::error::Error + Send + Sync>),
}

impl From<sstg_stage_api::Error> for Error {
    /// A parameter or setting error is the pipeline's `Spec` (the same message); a stage's own error keeps its
    /// message.
    fn from(e: sstg_stage_api::Error) -> Self {
        use sstg_stage_api::Error as E;
        match e {
            E::BadInput(m) => Self::Spec(m),
            E::Internal(m) => Self::Internal(m),
            E::Io(f) => Self::Io(f),
            E::Tables(t) => Self::Tables(t),
            E::Stage(other) => Self::Other(other),
        }
    }
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// A closure for `map_err` that names the action and the path.
pub(crate) fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> Error {
    let named = sstg_core::fsx::io(action, path);
    move |source| Error::Io(named(source))
}
