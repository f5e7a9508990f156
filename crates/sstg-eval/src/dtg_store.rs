//! Goal distances kept between runs: the evaluator's DTG of a STOP pose (the geodesic to the nearest goal
//! viewpoint of its category) depends only on the goals, the navigable space and the pose, and a re-fusion
//! visits mostly the same poses as the run before it (a cluster's STOP is one of its candidates'). Kept in a side
//! cache of the stage cache (`sstg_core::store`, `dtg/<hh>/<key>.tsv`), the key a SHA-256 of the goals' and the
//! navigable space's digests salted with the code's versions; each line `scene, category, x, y, z, distance` with the coordinates and distance as the
//! bits of their doubles (`-` for unreachable), so what is read back is what was computed.
//!
//! Evaluator lane only: these are distances to goals, so only `sstg-eval` reads or writes them.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::metrics::DtgKey;

/// The directory of the stage cache that keeps goal distances.
pub const DIR: &str = "dtg";

/// Bumped whenever the same goals, space and pose could give another distance.
const VERSION: u32 = 1;

/// Where the distances for these goals and this navigable space are kept, when the runner keeps caches and
/// knows both digests (the pipeline does; `sstg stage` does not).
pub fn path(root: Option<&Path>, goals_digest: Option<&str>, nav_digest: Option<&str>) -> Option<PathBuf> {
    let (root, goals, nav) = (root?, goals_digest?, nav_digest?);
    let salt = format!(
        "sstg goal distances {VERSION} navmesh {} {}",
        sstg_nav::mesh::STORE_FORMAT,
        sstg_nav::mesh::BUILD_VERSION
    );
    let store = sstg_core::store::Store::new(root, DIR, salt, "tsv");
    Some(store.path(&store.key(&["goals", goals, "nav", nav])))
}

/// The distances kept at `path` (none when there is no such file). A line that does not read back whole is
/// skipped: its distance is computed again.
pub fn read(path: &Path) -> Vec<(DtgKey, Option<f64>)> {
    let Ok(text) = std::fs::read_to_string(path) else { return Vec::new() };
    let bits = |s: &str| u64::from_str_radix(s, 16).ok();
    text.lines()
        .filter_map(|line| {
            let f: Vec<&str> = line.split('\t').collect();
            let [scene, category, x, y, z, d] = f[..] else { return None };
            let d = if d == "-" { None } else { Some(f64::from_bits(bits(d)?)) };
            Some(((scene.to_owned(), category.to_owned(), [bits(x)?, bits(y)?, bits(z)?]), d))
        })
        .collect()
}

/// Writes `known` to `path` (atomically) when it holds distances `had` did not.
///
/// # Errors
/// When the file cannot be written.
pub fn write(path: &Path, had: &[(DtgKey, Option<f64>)], known: &[(DtgKey, Option<f64>)]) -> std::io::Result<bool> {
    let old: BTreeSet<&DtgKey> = had.iter().map(|(k, _)| k).collect();
    if known.iter().all(|(k, _)| old.contains(k)) {
        return Ok(false);
    }
    let mut text = String::with_capacity(known.len() * 96);
    for ((scene, category, p), d) in known {
        if scene.contains(['\t', '\n']) || category.contains(['\t', '\n']) {
            continue;
        }
        let _ = write!(text, "{scene}\t{category}\t{:x}\t{:x}\t{:x}\t", p[0], p[1], p[2]);
        match d {
            Some(d) => {
                let _ = writeln!(text, "{:x}", d.to_bits());
            }
            None => text.push_str("-\n"),
        }
    }
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    sstg_core::fsx::write_atomic(path, text.as_bytes())?;
    Ok(true)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    #![allow(clippy::disallowed_methods)] // a damaged line is appended directly

    use super::*;

    #[test]
    fn distances_read_back_to_the_bit_and_damage_costs_only_its_line() {
        let dir = tempfile::tempdir().unwrap();
        let file = path(Some(dir.path()), Some("goals-digest"), Some("world-digest")).unwrap();
        assert_ne!(file, path(Some(dir.path()), Some("other goals"), Some("world-digest")).unwrap());
        assert!(path(None, Some("g"), Some("w")).is_none() && path(Some(dir.path()), None, Some("w")).is_none());
        let key =
            |s: &str, x: f64| (s.to_owned(), "chair".to_owned(), [x.to_bits(), 2.5f64.to_bits(), 0.0f64.to_bits()]);
        let known = vec![(key("a", 0.1 + 0.2), Some(1.0 / 3.0)), (key("b", -7.25), None)];
        assert!(read(&file).is_empty(), "no file yet");
        assert!(write(&file, &[], &known).unwrap());
        let back = read(&file);
        assert_eq!(back, known);
        assert!(!write(&file, &back, &known).unwrap(), "nothing new: not written again");
        let mut text = std::fs::read_to_string(&file).unwrap();
        text.push_str("c\tchair\tzz\t0\t0\t0\nshort line\n");
        std::fs::write(&file, text).unwrap();
        assert_eq!(read(&file), known);
    }
}
