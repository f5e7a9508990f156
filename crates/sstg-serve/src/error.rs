//! The one error type of `sstg-serve`.

/// What can stop the service, or one request to it.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The journal cannot be opened, read or appended to.
    #[error("journal: {0}")]
    Journal(String),
    /// The run, an address or a setting is not what the service needs.
    #[error("{0}")]
    Setup(String),
    /// A request the map cannot answer as asked (words no category matches, a start off the navmesh, …).
    #[error(transparent)]
    Stages(#[from] sstg_stages::Error),
    /// A run's table.
    #[error(transparent)]
    Tables(#[from] sstg_tables::Error),
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
