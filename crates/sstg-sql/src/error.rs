//! The one error type of `sstg-sql`.

use std::path::PathBuf;

/// What can go wrong opening a run or running SQL.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The run directory does not exist or cannot be listed.
    #[error("run directory {path}: {source}")]
    RunDir {
        /// The directory.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A query names an `sstg` table that this run does not have.
    #[error("{query_error}\n  {run}: table {table} is made by the {made_by} stage; run that stage first")]
    MissingTable {
        /// The table.
        table: String,
        /// The stage that writes it.
        made_by: &'static str,
        /// Where we looked, in words.
        run: String,
        /// DataFusion's own message.
        query_error: String,
    },
    /// A rendered table could not be written.
    #[error("writing {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// DataFusion rejected or failed the query (its message points at the SQL).
    #[error(transparent)]
    DataFusion(#[from] datafusion::error::DataFusionError),
    /// The stage contract: a parameter, an input the runner did not give, a directory.
    #[error(transparent)]
    Stage(#[from] sstg_stage_api::Error),
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
