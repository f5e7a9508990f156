//! The one error type of `sstg-world`.

use std::path::PathBuf;

/// What can go wrong generating, rendering or writing the embedded world.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A filesystem operation failed.
    #[error(transparent)]
    Io(#[from] sstg_core::fsx::FileError),
    /// A world file is malformed.
    #[error("{path}: {problem}")]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// A request that cannot be served (unknown preset, scene, output directory in use).
    #[error("{0}")]
    BadInput(String),
    /// Navigable space could not be built.
    #[error(transparent)]
    Nav(#[from] sstg_nav::Error),
    /// A ROS bag could not be written.
    #[error(transparent)]
    Ros(#[from] sstg_ros::Error),
    /// A camera or geometry value was rejected.
    #[error(transparent)]
    Core(#[from] sstg_core::Error),
    /// The stage contract: a parameter, an input the runner did not give, a table.
    #[error(transparent)]
    Stage(#[from] sstg_stage_api::Error),
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

pub(crate) fn io(action: &'static str, path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Error {
    let named = sstg_core::fsx::io(action, path);
    move |source| Error::Io(named(source))
}
