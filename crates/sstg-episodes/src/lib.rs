//! # sstg-episodes
//!
//! The ObjectNav task of the embedded world, and the only crate that writes or reads its ground truth:
//!
//! * [`content`]: episodes and their goals (objects and goal viewpoints) in Habitat's format,
//!   `content/<scene>.json.gz`;
//! * [`world`]: generating a world (its houses through `sstg-world`, its content here), the `world` stage;
//! * [`rearrange`]: a changed world (objects moved, removed and added), its fresh content and the record of the
//!   changes, the `rearrange` stage.
//!
//! The information boundary is a crate rule: ARCHITECTURE.md's `[reach]` lets only the evaluator lane
//! (`sstg-eval`) and the crates that assemble runs reach this crate, so no mapping or planning code, and no
//! simulated detector or verifier, can name a goal. Its dependency rules are ARCHITECTURE.md's
//! `dependency-rules` block (checked by `tests/check_dependencies.py`).

pub mod content;
pub mod rearrange;
pub mod world;

/// `sstg-world`'s error for a file operation on `path`.
pub(crate) fn io(action: &'static str, path: &std::path::Path) -> impl FnOnce(std::io::Error) -> sstg_world::Error {
    let named = sstg_core::fsx::io(action, path);
    move |source| sstg_world::Error::Io(named(source))
}
