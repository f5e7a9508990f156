//! The one error type of `sstg-stages`.

use std::path::PathBuf;

/// What can stop a stage. Problems with single rows (a malformed response, a detection without depth) are
/// not errors: they are recorded in the stage's output with their reason.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A filesystem operation failed.
    #[error(transparent)]
    Io(#[from] sstg_core::fsx::FileError),
    /// An input file is malformed (the file, where, and what was expected).
    #[error("{path}: {problem}")]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// A parameter or request that cannot be served.
    #[error("{0}")]
    BadInput(String),
    /// A broken invariant: a bug in sstg, not a mistake in the input.
    #[error("internal error (a bug in sstg, please report it): {0}")]
    Internal(String),
    /// An input table lacks what the stage needs.
    #[error("{table}: {problem}")]
    BadTable {
        /// The table.
        table: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// Reading or writing tables failed.
    #[error(transparent)]
    Tables(#[from] sstg_tables::Error),
    /// Navigable space could not be built or queried.
    #[error(transparent)]
    Nav(#[from] sstg_nav::Error),
    /// A ROS recording could not be read.
    #[error(transparent)]
    Ros(#[from] sstg_ros::Error),
    /// The embedded world could not be read.
    #[error(transparent)]
    World(#[from] sstg_world::Error),
    /// A geometry or statistics value was rejected.
    #[error(transparent)]
    Core(#[from] sstg_core::Error),
    /// Another stage's error, passed through the stage contract.
    #[error(transparent)]
    Stage(Box<dyn std::error::Error + Send + Sync>),
}

impl From<sstg_stage_api::Error> for Error {
    /// The contract's errors keep their meaning: the same variant where there is one.
    fn from(e: sstg_stage_api::Error) -> Self {
        use sstg_stage_api::Error as E;
        match e {
            E::Io(f) => Self::Io(f),
            E::BadInput(m) => Self::BadInput(m),
            E::Internal(m) => Self::Internal(m),
            E::Tables(t) => Self::Tables(t),
            E::Stage(other) => Self::Stage(other),
        }
    }
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

pub(crate) fn io(action: &'static str, path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Error {
    let named = sstg_core::fsx::io(action, path);
    move |source| Error::Io(named(source))
}
