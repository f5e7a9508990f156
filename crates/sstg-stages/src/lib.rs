//! # sstg-stages
//!
//! The mapping and planning stages of the method (paper §Method, Algorithm 1), each a pure function over
//! tables in its own module: [`topology`] → `nodes`, `edges`; [`ingest`] → `scenes`, `nodes`, `views`, `frames`; [`detect`] →
//! `responses`, `detections`; [`ground`] → `candidates` (the residual layer H^R); [`fuse`] → `clusters`,
//! `cluster_members` (H^F); and the [`camera_node`] baseline. The planning lane: [`plan`] → `visits`,
//! `variants` and [`verify`] → `verdicts`; [`execute`] turns visits into Nav2 bags, [`request`] turns words
//! into categories, [`route_graph`] exports the topology for Nav2's Route Server. REFERENCE.md §1–§10 say what
//! the authors' code does; the stages reproduce it and make the paper's reading a parameter where they differ.
//!
//! Every stage is defined once, beside its `run` function, as an `impl` [`stage::Stage`]: its name, a
//! `VERSION` (bumped when its semantics change, so cached outputs are not reused), `Params` (serde, the
//! paper's values as defaults, unknown keys rejected), its declared inputs and outputs, and its report.
//! Rows that cannot be used are kept with their reason (`status` columns), never dropped silently.
//!
//! The information boundary: nothing here reads episodes' goals (the `goals` table or a world's `content/`
//! files); `tests/mapping.rs` proves mapping outputs do not change when they are removed or replaced, and
//! `sstg-eval/tests/lane.rs` proves the same of plan and verify.
//!
//! Its dependency rules are ARCHITECTURE.md's `dependency-rules` block (checked by `tests/check_dependencies.py`).

pub mod camera_node;
pub mod capture_check;
pub mod chat;
pub mod detect;
mod error;
pub mod execute;
pub mod fuse;
pub mod ground;
pub mod ingest;
pub mod navspace;
pub mod params;
pub mod plan;
pub mod request;
pub mod route_graph;
pub mod stage;
pub mod topology;
pub mod trajectory;
pub mod verify;

pub use error::{Error, Result};

use std::path::Path;

/// Writes `bytes` to `path` atomically ([`sstg_core::fsx::write_atomic`], naming the path on failure).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    sstg_core::fsx::write_atomic(path, bytes).map_err(error::io("writing", path))
}

/// The scenes of a world, in scene-index order (the order seeds use).
pub fn world_scenes(world: &Path) -> Result<Vec<(String, u32)>> {
    let w = sstg_world::world::World::open(world)?;
    Ok(w.manifest.scenes.iter().enumerate().map(|(i, s)| (s.clone(), i as u32)).collect())
}

/// The scenes of a captures directory (`DIR/<scene>/` recordings) in sorted order, or the one recording
/// `DIR` itself (named by its directory or file stem) — what `sstg world survey` writes and what a robot
/// records.
pub fn capture_scenes(dir: &Path) -> Result<Vec<(String, std::path::PathBuf)>> {
    let is_recording =
        |p: &Path| p.is_file() && p.extension().is_some_and(|e| e == "mcap") || p.join("metadata.yaml").exists();
    if is_recording(dir) {
        let stem = dir.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_owned();
        return Ok(vec![(stem, dir.to_path_buf())]);
    }
    let mut out = Vec::new();
    let entries = std::fs::read_dir(dir).map_err(error::io("listing", dir))?;
    for e in entries {
        let p = e.map_err(error::io("listing", dir))?.path();
        if is_recording(&p) {
            let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_owned();
            out.push((stem, p));
        }
    }
    out.sort();
    if out.is_empty() {
        return Err(Error::BadInput(format!(
            "{}: no recording (a rosbag2 directory with metadata.yaml, or an .mcap file), and no directory of them",
            dir.display()
        )));
    }
    Ok(out)
}
