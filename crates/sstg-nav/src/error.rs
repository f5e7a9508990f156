//! The one error type of `sstg-nav`.

use std::path::PathBuf;

/// What can go wrong building or querying navigable space. Each variant names the file or point involved.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A map file (YAML, PGM, PNG, .navmesh) is malformed.
    #[error("{path}: {problem}")]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What is wrong and what was expected.
        problem: String,
    },
    /// Parameters or in-memory input that cannot build a navmesh.
    #[error("{0}")]
    BadInput(String),
    /// The input has no navigable space left after thresholds, speck removal and inflation.
    #[error("{what} has no navigable space{hint}")]
    NoFreeSpace {
        /// What was built.
        what: String,
        /// What to try.
        hint: String,
    },
    /// A query point is not on the navmesh (and was not snapped).
    #[error("point ({x:.3}, {y:.3}, {z:.3}) is not on the navmesh{hint}")]
    OffMesh {
        /// x, metres.
        x: f64,
        /// y, metres.
        y: f64,
        /// z, metres.
        z: f64,
        /// What to try.
        hint: &'static str,
    },
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// `e` with `what` (a file or map name) in front of a bare input problem, so the message says where.
pub(crate) fn within(what: &str, e: Error) -> Error {
    match e {
        Error::BadInput(problem) => Error::BadInput(format!("{what}: {problem}")),
        other => other,
    }
}

pub(crate) fn bad_file(path: &std::path::Path, problem: impl Into<String>) -> Error {
    Error::BadFile { path: path.to_path_buf(), problem: problem.into() }
}
