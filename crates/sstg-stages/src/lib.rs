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
//! Every stage is defined once, beside its `run` function, as an `impl` [`sstg_stage_api::Stage`]: its name, a
//! `VERSION` (bumped when its semantics change, so cached outputs are not reused), `Params` (serde, the
//! paper's values as defaults, unknown keys rejected), its declared inputs and outputs, and its report.
//! Rows that cannot be used are kept with their reason (`status` columns), never dropped silently.
//!
//! The information boundary: nothing here reads episodes' goals (the `goals` table or a world's `content/`
//! files); `tests/mapping.rs` proves mapping outputs do not change when they are removed or replaced, and
//! `sstg-eval/tests/lane.rs` proves the same of plan and verify.
//!
//! Its dependency rules are ARCHITECTURE.md's `dependency-rules` block (checked by `tests/check_dependencies.py`).

pub mod backend;
pub mod camera_node;
pub mod capture_check;
pub mod chat;
pub mod detect;
mod error;
pub mod execute;
pub mod fuse;
pub mod gather;
pub mod ground;
pub mod ingest;
pub mod navspace;
pub mod plan;
pub mod request;
pub mod route_graph;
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

/// Whether `p` is one recording: a rosbag2 directory (with `metadata.yaml`) or an `.mcap` file.
pub fn is_recording(p: &Path) -> bool {
    p.is_file() && p.extension().is_some_and(|e| e == "mcap") || p.join("metadata.yaml").exists()
}

/// The recordings directly inside `dir`, sorted by name.
fn recordings_in(dir: &Path) -> Result<Vec<std::path::PathBuf>> {
    let mut out = Vec::new();
    if !dir.is_dir() {
        return Ok(out);
    }
    for e in std::fs::read_dir(dir).map_err(error::io("listing", dir))? {
        let p = e.map_err(error::io("listing", dir))?.path();
        if is_recording(&p) {
            out.push(p);
        }
    }
    out.sort();
    Ok(out)
}

/// The scenes of a captures directory in sorted order, each with its recordings (one per survey):
/// `DIR/<scene>/` or `DIR/<scene>.mcap` (one survey), or `DIR/<scene>/<survey>/` (several surveys of the
/// scene, each a rosbag2 directory or `.mcap`; ingest orders them by stamp). `DIR` itself may be the one
/// recording (named by its directory or file stem) — what `sstg world survey` writes and what a robot records.
///
/// # Errors
/// When `dir` cannot be listed or holds no recording.
pub fn capture_scenes(dir: &Path) -> Result<Vec<(String, Vec<std::path::PathBuf>)>> {
    let stem = |p: &Path| p.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_owned();
    if is_recording(dir) {
        return Ok(vec![(stem(dir), vec![dir.to_path_buf()])]);
    }
    let mut out = Vec::new();
    let entries = std::fs::read_dir(dir).map_err(error::io("listing", dir))?;
    for e in entries {
        let p = e.map_err(error::io("listing", dir))?.path();
        if is_recording(&p) {
            out.push((stem(&p), vec![p]));
        } else if p.is_dir() {
            let surveys = recordings_in(&p)?;
            if !surveys.is_empty() {
                let name = p.file_name().and_then(|s| s.to_str()).unwrap_or("scene").to_owned();
                out.push((name, surveys));
            }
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

/// The recordings of `scene` in a captures directory ([`capture_scenes`]'s layouts), sorted by name; `captures`
/// itself when it is one recording.
///
/// # Errors
/// When the directory cannot be listed or has no recording of `scene`.
pub fn scene_recordings(captures: &Path, scene: &str) -> Result<Vec<std::path::PathBuf>> {
    if is_recording(captures) {
        return Ok(vec![captures.to_path_buf()]);
    }
    let one = captures.join(scene);
    if is_recording(&one) {
        return Ok(vec![one]);
    }
    let mcap = captures.join(format!("{scene}.mcap"));
    if is_recording(&mcap) {
        return Ok(vec![mcap]);
    }
    let several = recordings_in(&one)?;
    if several.is_empty() {
        return Err(Error::BadInput(format!("{}: no recording of scene {scene:?}", captures.display())));
    }
    Ok(several)
}
