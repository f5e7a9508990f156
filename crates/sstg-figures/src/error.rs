//! The one error type of `sstg-figures`.

/// What can stop the figures.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be written (or a directory created).
    #[error(transparent)]
    Io(#[from] sstg_core::fsx::FileError),
    /// A chart's query failed.
    #[error(transparent)]
    Sql(#[from] sstg_sql::Error),
    /// A map's table could not be read.
    #[error(transparent)]
    Tables(#[from] sstg_tables::Error),
    /// The navigable space of a map.
    #[error(transparent)]
    Stages(#[from] sstg_stages::Error),
    /// A navmesh or a picture.
    #[error(transparent)]
    Nav(#[from] sstg_nav::Error),
    /// The stage contract.
    #[error(transparent)]
    Stage(#[from] sstg_stage_api::Error),
    /// A broken invariant: a bug in sstg.
    #[error("internal error (a bug in sstg, please report it): {0}")]
    Internal(String),
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
