//! The one error type of `sstg-tables`.

use std::path::PathBuf;

/// What can go wrong reading or writing a table. Every variant names the table and, where there is one,
/// the file.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A filesystem operation failed.
    #[error("table {table}: {action} {path}: {source}")]
    Io {
        /// Table name.
        table: &'static str,
        /// What was being done.
        action: &'static str,
        /// The path involved.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Parquet encoding or decoding failed.
    #[error("table {table}: parquet error in {path}: {source}")]
    Parquet {
        /// Table name.
        table: &'static str,
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: parquet::errors::ParquetError,
    },
    /// Arrow failed to build or convert a batch.
    #[error("table {table}: {source}")]
    Arrow {
        /// Table name.
        table: &'static str,
        /// The underlying error.
        source: arrow::error::ArrowError,
    },
    /// A column is missing or has a type that cannot be read as the expected one.
    #[error("table {table}: column {column}: {problem}{}", path.as_ref().map(|p| format!(" (in {})", p.display())).unwrap_or_default())]
    Column {
        /// Table name.
        table: &'static str,
        /// Column name.
        column: &'static str,
        /// What is wrong, and what was expected.
        problem: String,
        /// The file, when reading one.
        path: Option<PathBuf>,
    },
    /// A file written by another schema version of this table.
    #[error(
        "table {table}: {path} was written with schema version {found}; this sstg reads version {expected}. \
         Re-run the stage that makes {table} to rewrite it"
    )]
    SchemaVersion {
        /// Table name.
        table: &'static str,
        /// The file.
        path: PathBuf,
        /// Version in the file.
        found: String,
        /// Version this build reads.
        expected: u32,
    },
    /// A scene id that cannot name a partition directory.
    #[error(
        "table {table}: scene_id {scene_id:?} cannot name a partition directory; \
         expected letters, digits, '.', '_' or '-', not starting with '.'"
    )]
    BadSceneId {
        /// Table name.
        table: &'static str,
        /// The offending id.
        scene_id: String,
    },
    /// Two rows share a key.
    #[error("table {table}: duplicate key {key} (rows must be unique on {columns})")]
    DuplicateKey {
        /// Table name.
        table: &'static str,
        /// The repeated key, rendered.
        key: String,
        /// The key columns.
        columns: String,
    },
    /// The table directory does not exist.
    #[error("table {table} not found: {path} does not exist (the {table} table is made by the {maker} stage)")]
    Missing {
        /// Table name.
        table: &'static str,
        /// Where it was looked for.
        path: PathBuf,
        /// Which stage writes it.
        maker: &'static str,
    },
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
