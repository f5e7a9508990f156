//! The error of the stage contract: what the context, the parameters and a type-erased stage can fail with.

/// What the contract itself can fail with. Each method crate's error converts from it (`From<Error>`), variant
/// by variant where they mean the same, so a stage's `?` keeps the message it had.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A filesystem operation failed.
    #[error(transparent)]
    Io(#[from] sstg_core::fsx::FileError),
    /// A parameter, setting or request that cannot be served (it names the key, the value and what is valid).
    #[error("{0}")]
    BadInput(String),
    /// A broken invariant: a bug in sstg, not a mistake in the input.
    #[error("internal error (a bug in sstg, please report it): {0}")]
    Internal(String),
    /// Reading or writing tables failed.
    #[error(transparent)]
    Tables(#[from] sstg_tables::Error),
    /// A stage's own error, as a type-erased stage ([`crate::AnyStage`]) returns it.
    #[error(transparent)]
    Stage(Box<dyn std::error::Error + Send + Sync>),
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// A closure for `map_err` that names the action and the path.
pub fn io(action: &'static str, path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Error {
    let named = sstg_core::fsx::io(action, path);
    move |source| Error::Io(named(source))
}
