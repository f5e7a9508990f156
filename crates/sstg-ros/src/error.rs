//! The one error type of `sstg-ros`.

use std::path::PathBuf;

/// What can go wrong encoding, decoding or writing ROS data.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A CDR payload ended early or held an impossible value.
    #[error("CDR {type_name}: {problem} at byte {offset}")]
    Cdr {
        /// The message type being decoded.
        type_name: &'static str,
        /// What was wrong.
        problem: String,
        /// Byte offset in the payload.
        offset: usize,
    },
    /// The MCAP library failed.
    #[error("MCAP {path}: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: mcap::McapError,
    },
    /// A filesystem operation failed.
    #[error(transparent)]
    Io(#[from] sstg_core::fsx::FileError),
    /// The bag cannot be written as asked.
    #[error("bag {path}: {problem}")]
    Bag {
        /// The bag directory.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
