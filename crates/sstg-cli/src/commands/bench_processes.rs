//! `sstg bench speed`'s process timings: re-fusions as a user runs them (`sstg run … --out NEW`, each its own
//! process), and fuse, plan and evaluate as separate processes beside the NumPy/SciPy reference
//! (tests/perf/reference.py) on a copy of the same run.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};

/// Re-fusions as processes: for each of `radii`, `sstg run PIPELINE --set fuse.cluster_radius_m=R --out
/// <out>-process-<i>` through `cache`.
pub struct Refusions {
    /// Wall time of each process, seconds.
    pub wall: Vec<f64>,
    /// Fuse's time in each (its cache entry's manifest), seconds.
    pub fuse: Vec<f64>,
}

fn sstg() -> Result<PathBuf> {
    std::env::current_exe().context("finding the sstg binary")
}

/// Runs `cmd` to completion, failing with its standard error when it fails; returns its wall time.
fn timed(cmd: &mut Command, what: &str) -> Result<f64> {
    Ok(timed_output(cmd, what)?.0)
}

/// [`timed`], with the standard output.
fn timed_output(cmd: &mut Command, what: &str) -> Result<(f64, String)> {
    let t = Instant::now();
    let out = cmd.output().with_context(|| format!("starting {what}"))?;
    let seconds = t.elapsed().as_secs_f64();
    if !out.status.success() {
        bail!("{what} failed ({}):\n{}", out.status, String::from_utf8_lossy(&out.stderr));
    }
    Ok((seconds, String::from_utf8_lossy(&out.stdout).into_owned()))
}

/// The seconds fuse took in the run at `run`: its entry's manifest in `cache`, named by the run's run.lock.
fn fuse_seconds(run: &Path, cache: &Path) -> Result<f64> {
    let fuse = fuse_record(run)?;
    let key = fuse["key"]
        .as_str()
        .with_context(|| format!("{}: the fuse stage has no key", run.join(sstg_pipeline::run::RUN_LOCK).display()))?;
    let manifest = cache.join("fuse").join(key).join("manifest.json");
    let text = std::fs::read_to_string(&manifest).with_context(|| format!("reading {}", manifest.display()))?;
    let m: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", manifest.display()))?;
    m["seconds"].as_f64().with_context(|| format!("{} has no seconds", manifest.display()))
}

/// `count` re-fusions of `pipeline` (TOML text) into new directories beside `out`, each with a radius in
/// [1.2, 1.7) m that no run has used (from `nanos`). A radius whose clusters an earlier run already had (the
/// cache then serves plan and everything after it) is not counted, and another is tried, up to 4 × `count`.
pub fn refusions(pipeline: &str, cache: &Path, out: &Path, count: usize, nanos: u32) -> Result<Refusions> {
    let scratch = tempfile::Builder::new().prefix("sstg-bench-").tempdir().context("creating a scratch directory")?;
    let toml = scratch.path().join("pipeline.toml");
    sstg_core::fsx::write_atomic(&toml, pipeline.as_bytes()).with_context(|| format!("writing {}", toml.display()))?;
    let mut r = Refusions { wall: Vec::new(), fuse: Vec::new() };
    let count = count.max(1);
    for i in 0..4 * count {
        if r.wall.len() == count {
            break;
        }
        let radius = 1.2 + f64::from((nanos / 7 + i as u32 * 99_991) % 999_983) * 5e-7;
        let dir = out.with_file_name(format!(
            "{}-process-{i}",
            out.file_name().map_or_else(|| "run".into(), |n| n.to_string_lossy())
        ));
        if dir.join(sstg_pipeline::run::RUN_LOCK).is_file() {
            std::fs::remove_dir_all(&dir).with_context(|| format!("removing {}", dir.display()))?;
        }
        let mut cmd = Command::new(sstg()?);
        cmd.arg("run").arg(&toml).arg("--cache").arg(cache).arg("--out").arg(&dir);
        cmd.arg("--set").arg(format!("fuse.cluster_radius_m={radius:.6}"));
        let (wall, stdout) = timed_output(&mut cmd, &format!("sstg run (re-fusion, radius {radius:.6})"))?;
        // `sstg run` prints a line per stage: "plan.fused   ran   0.29  …" when its clusters were new.
        let planned = stdout.lines().any(|l| l.split_whitespace().take(2).eq(["plan.fused", "ran"]));
        if planned {
            r.wall.push(wall);
            r.fuse.push(fuse_seconds(&dir, cache)?);
        }
        std::fs::remove_dir_all(&dir).with_context(|| format!("removing {}", dir.display()))?;
    }
    Ok(r)
}

/// fuse, plan and evaluate as processes, and the reference, on copies of one run.
pub struct Versus {
    /// Per repetition: (fuse, plan, evaluate) wall seconds.
    pub sstg: Vec<[f64; 3]>,
    /// The reference's wall seconds per repetition (empty: not measured), and why not.
    pub reference: Result<Vec<f64>, String>,
    /// The reference's own split of its last run (read, fuse, plan + evaluate).
    pub reference_phases: String,
    /// Clusters: sstg's, the reference's, and those with the same members in both.
    pub clusters: (usize, usize, usize),
}

/// The tables fuse, plan and evaluate read (and the world's files), linked into `copy`.
const TABLES: [&str; 9] =
    ["candidates", "episodes", "goals", "nodes", "edges", "detections", "views", "verdicts", "scenes"];

/// Runs fuse, plan and evaluate (`sstg stage NAME --out COPY --world W --cache C`, evaluate without the studies)
/// `runs` times on a copy of `run`, and the NumPy/SciPy reference as many times with `python` on the same
/// tables and the run's navigable space as grids (`sstg export navgrid`).
pub fn versus(run: &Path, cache: &Path, python: Option<&Path>, runs: usize) -> Result<Versus> {
    let scratch = tempfile::Builder::new().prefix("sstg-bench-").tempdir().context("creating a scratch directory")?;
    let copy = scratch.path().join("run");
    for t in TABLES {
        if run.join(t).is_dir() {
            sstg_core::fsx::link_tree(&run.join(t), &copy.join(t)).with_context(|| format!("linking {t}"))?;
        }
    }
    let world = run.join("world");
    // Both fuse with the run's own radius (the other fusion parameters are the defaults of both).
    let radius = cluster_radius(run)?;
    let fuse_set = format!("cluster_radius_m={radius}");
    let mut times = Vec::new();
    for rep in 0..runs.max(1) {
        let mut t = [0.0; 3];
        let stages = [("fuse", Some(fuse_set.as_str())), ("plan", None), ("evaluate", Some("studies=false"))];
        for (i, (stage, set)) in stages.iter().enumerate() {
            let mut cmd = Command::new(sstg()?);
            cmd.args(["stage", stage, "--out"]).arg(&copy).arg("--world").arg(&world).arg("--cache").arg(cache);
            if let Some(s) = set {
                cmd.args(["--set", s]);
            }
            t[i] = timed(&mut cmd, &format!("sstg stage {stage} (repetition {})", rep + 1))?;
        }
        times.push(t);
    }
    let members: Vec<sstg_tables::cluster_members::ClusterMemberRow> = sstg_tables::io::read_table(&copy, None)?;
    let mut ours: std::collections::BTreeMap<(String, String, u32), Vec<u32>> = std::collections::BTreeMap::new();
    for m in members {
        ours.entry((m.scene_id, m.category, m.cluster_id)).or_default().push(m.candidate_id);
    }
    let mut v = Versus {
        sstg: times,
        reference: Err(String::new()),
        reference_phases: String::new(),
        clusters: (ours.len(), 0, 0),
    };
    let Some(python) = python else {
        v.reference = Err("no Python with NumPy and SciPy (tests/run.sh makes tests/.venv; or give --python)".into());
        return Ok(v);
    };
    let script = Path::new("tests/perf/reference.py");
    if !script.is_file() {
        v.reference = Err(format!("{} not found (run from the repository)", script.display()));
        return Ok(v);
    }
    let grid = scratch.path().join("grid");
    let mut export = Command::new(sstg()?);
    export.args(["export", "navgrid", "--run"]).arg(run).arg("--out").arg(&grid);
    timed(&mut export, "sstg export navgrid")?;
    let json = scratch.path().join("reference.json");
    let mut walls = Vec::new();
    for rep in 0..runs.max(1) {
        let mut cmd = Command::new(python);
        cmd.arg(script).arg("--run").arg(&copy).arg("--grid").arg(&grid).arg("--out").arg(&json);
        cmd.arg("--cluster-radius").arg(format!("{radius}"));
        walls.push(timed(&mut cmd, &format!("the NumPy reference (repetition {})", rep + 1))?);
        eprintln!("the NumPy reference: repetition {}/{} took {:.1} s", rep + 1, runs.max(1), walls[rep]);
    }
    let text = std::fs::read_to_string(&json).with_context(|| format!("reading {}", json.display()))?;
    let doc: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("parsing {}", json.display()))?;
    let theirs: std::collections::BTreeSet<(String, Vec<u32>)> = doc["clusters"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|k| {
            let members =
                k["members"].as_array().into_iter().flatten().filter_map(serde_json::Value::as_u64).map(|m| m as u32);
            (k["scene_id"].as_str().unwrap_or_default().to_owned(), members.collect())
        })
        .collect();
    let same = ours
        .iter()
        .filter(|((scene, _, _), m)| {
            let mut m = (*m).clone();
            m.sort_unstable();
            theirs.contains(&(scene.clone(), m))
        })
        .count();
    v.clusters = (ours.len(), theirs.len(), same);
    v.reference_phases = doc["phases"]
        .as_object()
        .map(|p| {
            p.iter().map(|(k, s)| format!("{k} {:.1}", s.as_f64().unwrap_or(f64::NAN))).collect::<Vec<_>>().join(", ")
        })
        .unwrap_or_default();
    v.reference = Ok(walls);
    Ok(v)
}

/// The fusion radius `run` was made with (its run.lock's fuse parameters).
fn cluster_radius(run: &Path) -> Result<f64> {
    fuse_record(run)?["params"]["cluster_radius_m"].as_f64().with_context(|| {
        format!("{} records no fuse.cluster_radius_m", run.join(sstg_pipeline::run::RUN_LOCK).display())
    })
}

/// The fuse stage's record in the run.lock of `run` (its key, parameters, inputs and outputs).
fn fuse_record(run: &Path) -> Result<serde_json::Value> {
    let lock = run.join(sstg_pipeline::run::RUN_LOCK);
    let text = std::fs::read_to_string(&lock).with_context(|| format!("reading {}", lock.display()))?;
    let mut doc: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", lock.display()))?;
    doc["stages"]
        .as_array_mut()
        .and_then(|s| s.iter_mut().find(|s| s["id"] == "fuse"))
        .map(serde_json::Value::take)
        .with_context(|| format!("{} names no fuse stage", lock.display()))
}
