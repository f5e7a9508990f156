//! Running a pipeline: each stage from the cache or built, then the run directory assembled and swapped into
//! place whole.
//!
//! The run directory (`data/runs/<name>/` by default) holds copies of the cache entries' Parquet files (never links, so nothing done to a run reaches the
//! cache), so
//! `sstg sql`, `sstg tables`, polars and DuckDB read it like any run; a table that several stages write (e.g.
//! `outcomes` from both evaluation lanes, the studies and the controls) gets one `part-<i>.parquet` per stage
//! in each partition. `RUN/run.lock` records the key every stage used, its parameters and its inputs' digests;
//! it has no clock and no cache path, so the same inputs give the same bytes. The run is assembled in a hidden
//! sibling directory and renamed into place under a lock (`.<name>.lock` beside it), so a reader never sees
//! half a run and two runs into one directory take turns.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use serde_json::Value;
use sstg_stages::navspace::NavSource;

use crate::cache::{Artifact, Building, Cache, KeyInputs, Manifest, copy_tree, digest_path, write_atomic};
use crate::dag::{Dag, NavKind, Node, Src};
use crate::error::{Error, Result, io};
use crate::spec::{self, Pipeline};
use crate::stages;
use sstg_stage_api::{Ctx, Port};

/// The record of a run, `RUN/run.lock`.
pub const RUN_LOCK: &str = "run.lock";

/// The directory of the stage cache that keeps built navmeshes between runs ([`NavSpace::with_store`]).
///
/// [`NavSpace::with_store`]: sstg_stages::navspace::NavSpace::with_store
pub const NAVMESH_DIR: &str = sstg_stage_api::paths::NAVMESH_STORE;

/// An environment variable for tests: the id of a stage during which the process aborts, after the stage has
/// written its outputs into its temporary entry and before that entry is committed (as a kill would).
pub const ABORT_IN_STAGE: &str = "SSTG_ABORT_IN_STAGE";

/// How to run.
#[derive(Debug, Clone)]
pub struct Options {
    /// The cache directory.
    pub cache: PathBuf,
    /// The run directory.
    pub out: PathBuf,
    /// The `--set` settings applied (recorded in `run.lock`).
    pub settings: Vec<String>,
    /// Draw progress bars on stderr (only when it is a terminal) and print a line per stage.
    pub progress: bool,
}

/// Whether a stage ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Built now.
    Ran,
    /// Found in the cache.
    Cached,
}

/// One stage of a finished run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageRecord {
    /// Id in the DAG.
    pub id: String,
    /// Stage name.
    pub stage: String,
    /// Stage version.
    pub version: u32,
    /// The cache key.
    pub key: String,
    /// Canonical parameters.
    pub params: Value,
    /// Input name → digest.
    pub inputs: BTreeMap<String, String>,
    /// Output name → artifact.
    pub outputs: BTreeMap<String, Artifact>,
}

/// `run.lock`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunLock {
    /// The pipeline's name.
    pub pipeline: String,
    /// The `--set` settings.
    pub settings: Vec<String>,
    /// Every parameter of the pipeline, after the settings.
    pub parameters: Value,
    /// Every stage, in run order.
    pub stages: Vec<StageRecord>,
    /// Table → the stages whose rows it shows, in part order.
    pub tables: BTreeMap<String, Vec<String>>,
}

impl RunLock {
    /// Reads `dir/run.lock`, if there is one.
    pub fn read(dir: &Path) -> Result<Option<Self>> {
        let path = dir.join(RUN_LOCK);
        if !path.is_file() {
            return Ok(None);
        }
        let text = fs::read_to_string(&path).map_err(io("reading", &path))?;
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| Error::Corrupt { path, problem: format!("not a run record: {e}") })
    }
}

/// What one stage did in this run.
#[derive(Debug, Clone, PartialEq)]
pub struct StageResult {
    /// Id.
    pub id: String,
    /// Stage name.
    pub stage: String,
    /// Ran or cached.
    pub status: Status,
    /// Seconds in this run (a cached stage: the time to find it).
    pub seconds: f64,
    /// Seconds it took when it was built.
    pub built_seconds: f64,
    /// The process's peak resident memory while it was built, bytes ([`crate::memory`]).
    pub built_peak_bytes: Option<u64>,
    /// The stage's report (rows per table, counts by status).
    pub report: BTreeMap<String, Value>,
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct Summary {
    /// The run directory.
    pub run: PathBuf,
    /// Every stage.
    pub stages: Vec<StageResult>,
    /// The work around the stages (assembling the run directory), timed and measured like a stage.
    pub phases: Vec<Phase>,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// Work outside the stages (assembling the run, drawing figures), with its time and peak memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Phase {
    /// What it was.
    pub name: String,
    /// Seconds.
    pub seconds: f64,
    /// The process's peak resident memory during it, bytes ([`crate::memory`]).
    pub peak_bytes: Option<u64>,
}

impl Phase {
    /// Runs `f` as phase `name`.
    pub fn measure<T>(name: &str, f: impl FnOnce() -> T) -> (T, Self) {
        let started = Instant::now();
        let (out, peak_bytes) = crate::memory::measure(f);
        (out, Self { name: name.to_owned(), seconds: started.elapsed().as_secs_f64(), peak_bytes })
    }
}

impl Summary {
    /// The ids of the stages that ran.
    pub fn ran(&self) -> Vec<&str> {
        self.stages.iter().filter(|s| s.status == Status::Ran).map(|s| s.id.as_str()).collect()
    }
}

/// A stage's state while the DAG is walked.
struct Done {
    stage: String,
    key: String,
    manifest: Manifest,
}

struct Runner<'a> {
    cache: Cache,
    dag: &'a Dag,
    done: BTreeMap<String, Done>,
    external: BTreeMap<PathBuf, String>,
    staging: PathBuf,
    progress: bool,
    /// One navigable space per source, so a navmesh is built once per process, not once per stage.
    spaces: Vec<sstg_stages::navspace::NavSpace>,
}

impl Runner<'_> {
    fn space(&mut self, source: Option<NavSource>) -> Option<usize> {
        let source = source?;
        if let Some(i) = self.spaces.iter().position(|s| s.source() == &source) {
            return Some(i);
        }
        let store = self.cache.root().join(NAVMESH_DIR);
        self.spaces.push(sstg_stages::navspace::NavSpace::new(source).with_store(&store));
        Some(self.spaces.len() - 1)
    }

    fn external_digest(&mut self, path: &Path) -> Result<String> {
        if let Some(d) = self.external.get(path) {
            return Ok(d.clone());
        }
        let d = input_digest(path)?;
        self.external.insert(path.to_path_buf(), d.clone());
        Ok(d)
    }

    /// Input name → (path, digest), or the first upstream stage that has not run.
    fn resolve(&mut self, node: &Node) -> Result<BTreeMap<String, (PathBuf, String)>> {
        let mut out = BTreeMap::new();
        for (name, src) in &node.inputs {
            let resolved = match src {
                Src::Out(id, output) => {
                    let d = self
                        .done
                        .get(id)
                        .ok_or_else(|| Error::Internal(format!("stage {} reads {id}, which has not run", node.id)))?;
                    let art = d.manifest.outputs.get(*output).ok_or_else(|| Error::Corrupt {
                        path: self.cache.entry_dir(&d.stage, &d.key),
                        problem: format!("the entry has no output {output}"),
                    })?;
                    let entry = self.cache.entry_dir(&d.stage, &d.key);
                    let is_table = sstg_tables::lookup(output).is_some();
                    (if is_table { entry } else { entry.join(output) }, art.digest.clone())
                }
                Src::Path(p) => (p.clone(), self.external_digest(p)?),
                Src::Run => (self.staging.clone(), "-".to_owned()),
            };
            out.insert(name.clone(), resolved);
        }
        Ok(out)
    }

    fn key(
        node: &Node,
        inputs: &BTreeMap<String, (PathBuf, String)>,
    ) -> Result<(Value, BTreeMap<String, String>, String)> {
        let stage = stages::get(node.stage)?;
        let digests: BTreeMap<String, String> = inputs.iter().map(|(k, (_, d))| (k.clone(), d.clone())).collect();
        let key = KeyInputs {
            stage: stage.name(),
            version: stage.version(),
            params: &node.params,
            inputs: &digests,
            outputs: stage.outputs(),
        }
        .key();
        Ok((node.params.clone(), digests, key))
    }

    fn nav(node: &Node, inputs: &BTreeMap<String, (PathBuf, String)>) -> Option<NavSource> {
        let path = |name: &str| inputs.get(name).map(|(p, _)| p.clone());
        match node.nav? {
            NavKind::World => path("world").map(NavSource::World),
            NavKind::Map => path("nav").map(NavSource::Map),
            NavKind::Capture => path("nav").map(NavSource::Capture),
        }
    }

    fn step(&mut self, index: usize, node: &Node) -> Result<StageResult> {
        let started = Instant::now();
        let inputs = self.resolve(node)?;
        let (params, digests, key) = Self::key(node, &inputs)?;
        let stage = node.stage;
        let n = self.dag.nodes.len();
        let bar = bar(self.progress, &format!("[{}/{n}] {}", index + 1, node.id));
        let mut cached = self.cache.lookup(stage, &key)?;
        if cached.as_ref().is_some_and(|m| m.report.get(sstg_stage_api::INCOMPLETE) == Some(&Value::Bool(true))) {
            // Live requests failed last time: run it again (answers already received come from the answer cache).
            eprintln!("{}: the cached run has failed live requests; running it again", node.id);
            self.cache.discard(stage, &key)?;
            cached = None;
        }
        let found = match cached {
            Some(m) => Some(m),
            None => match self.cache.begin(stage, &key)? {
                None => self.cache.lookup(stage, &key)?,
                Some(building) => {
                    let m = self.build(node, &inputs, (params, digests, &key), building, &bar)?;
                    let r = self.finish(node, m, Status::Ran, started, &bar);
                    return Ok(r);
                }
            },
        };
        let m = found.ok_or_else(|| Error::Corrupt {
            path: self.cache.entry_dir(stage, &key),
            problem: "the entry vanished while it was being read".into(),
        })?;
        Ok(self.finish(node, m, Status::Cached, started, &bar))
    }

    fn build(
        &mut self,
        node: &Node,
        inputs: &BTreeMap<String, (PathBuf, String)>,
        (params, digests, key): (Value, BTreeMap<String, String>, &str),
        building: Building,
        bar: &indicatif::ProgressBar,
    ) -> Result<Manifest> {
        let started = Instant::now();
        let space = self.space(Self::nav(node, inputs));
        let stage = stages::get(node.stage)?;
        let progress = Bar(bar.clone());
        let ctx = Ctx {
            out: building.dir(),
            outputs: std::collections::BTreeMap::new(),
            inputs: inputs.iter().map(|(k, (p, _))| (k.clone(), p.clone())).collect(),
            digests: digests.clone(),
            nav: space.map(|i| -> &(dyn std::any::Any + Sync) { &self.spaces[i] }),
            answers: Some(self.cache.root().to_path_buf()),
            scene: None,
            progress: &progress,
        };
        let (result, peak) = crate::memory::measure(|| stage.run(&node.params, &ctx));
        if let Some(space) = space.map(|i| &self.spaces[i]) {
            // Keeping meshes is an optimisation: a failure to write one is said, and the run goes on.
            if let Err(e) = space.persist() {
                eprintln!("{}: keeping the navmeshes built: {e}", node.id);
            }
        }
        let report = match result {
            Ok(r) => r.to_json(),
            Err(e) => {
                building.abandon();
                return Err(Error::Stage { stage: node.id.clone(), source: Box::new(e.into()) });
            }
        };
        if std::env::var(ABORT_IN_STAGE).is_ok_and(|v| v == node.id) {
            eprintln!("{ABORT_IN_STAGE}={}: aborting mid-stage", node.id);
            std::process::abort();
        }
        let mut outputs = BTreeMap::new();
        for o in stage.outputs().iter().map(Port::name) {
            let path = building.dir().join(o);
            let digest = digest_path(&path)?;
            let rows = report.get(&format!("rows.{o}")).and_then(Value::as_u64);
            outputs.insert(o.to_owned(), Artifact { digest, rows });
        }
        let m = Manifest {
            stage: stage.name().to_owned(),
            version: stage.version(),
            key: key.to_owned(),
            params,
            inputs: digests,
            outputs,
            report,
            seconds: started.elapsed().as_secs_f64(),
            peak_rss_bytes: peak,
            files: BTreeMap::new(),
        };
        building.commit(m)
    }

    fn finish(
        &mut self,
        node: &Node,
        m: Manifest,
        status: Status,
        started: Instant,
        bar: &indicatif::ProgressBar,
    ) -> StageResult {
        bar.finish_and_clear();
        let r = StageResult {
            id: node.id.clone(),
            stage: m.stage.clone(),
            status,
            seconds: started.elapsed().as_secs_f64(),
            built_seconds: m.seconds,
            built_peak_bytes: m.peak_rss_bytes,
            report: m.report.clone(),
        };
        if self.progress {
            let what = match status {
                Status::Ran => {
                    format!("ran in {:.2} s, peak {} MiB", r.seconds, crate::memory::mib(r.built_peak_bytes))
                }
                Status::Cached => format!("cached ({})", &m.key[..12]),
            };
            eprintln!("{:<28} {what}{}", node.id, rows_line(&r.report));
        }
        if let Some(Value::Array(notes)) = r.report.get("notes") {
            for n in notes.iter().filter_map(Value::as_str).filter(|n| n.starts_with(sstg_stage_api::WARNING)) {
                eprintln!("{}: {n}", node.id);
            }
        }
        self.done.insert(node.id.clone(), Done { stage: m.stage.clone(), key: m.key.clone(), manifest: m });
        r
    }
}

/// A stage's progress on a bar.
struct Bar(indicatif::ProgressBar);

impl sstg_stage_api::Progress for Bar {
    fn message(&self, text: &str) {
        self.0.set_message(text.to_owned());
    }
    fn length(&self, steps: u64) {
        self.0.set_length(steps);
        self.0.set_position(0);
    }
    fn step(&self) {
        self.0.inc(1);
    }
}

fn bar(progress: bool, prefix: &str) -> indicatif::ProgressBar {
    if !progress {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new_spinner().with_prefix(prefix.to_owned());
    b.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {prefix} {wide_msg} {pos}/{len} {elapsed}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    b.enable_steady_tick(std::time::Duration::from_millis(200));
    b
}

/// `rows: candidates 23706, …` for a stage's report.
pub fn rows_line(report: &BTreeMap<String, Value>) -> String {
    let rows: Vec<String> =
        report.iter().filter_map(|(k, v)| Some(format!("{} {}", k.strip_prefix("rows.")?, v))).collect();
    if rows.is_empty() { String::new() } else { format!("; rows: {}", rows.join(", ")) }
}

/// The digest of a file or directory the pipeline file names. A map_server YAML is read with the image it names,
/// so both are its input: a new image (the same YAML) is new work.
pub fn input_digest(path: &Path) -> Result<String> {
    let named = |e| match e {
        Error::Corrupt { path, .. } => {
            Error::Spec(format!("{}: no such file or directory (named by the pipeline file)", path.display()))
        }
        other => other,
    };
    let d = digest_path(path).map_err(named)?;
    let files = if path.is_file() { sstg_nav::build::files_read(path).unwrap_or_default() } else { Vec::new() };
    if files.len() < 2 {
        return Ok(d);
    }
    let mut all = d;
    for f in &files[1..] {
        all.push(' ');
        all.push_str(&digest_path(f).map_err(named)?);
    }
    Ok(sstg_core::ids::sha256_hex(all.as_bytes()))
}

/// The run directory's lock, held while a run writes it.
struct RunGuard {
    _file: File,
}

fn lock_run(out: &Path) -> Result<RunGuard> {
    let parent = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    fs::create_dir_all(parent).map_err(io("creating", parent))?;
    let name = out.file_name().map_or_else(|| "run".into(), |n| n.to_string_lossy().into_owned());
    let path = parent.join(format!(".{name}.lock"));
    let file =
        File::options().create(true).truncate(false).write(true).open(&path).map_err(io("opening lock", &path))?;
    if file.try_lock().is_err() {
        eprintln!("waiting for another run writing {}", out.display());
        file.lock().map_err(io("locking", &path))?;
    }
    Ok(RunGuard { _file: file })
}

/// Runs `pipeline`: every stage from the cache or built, then the run directory.
pub fn run(pipeline: &Pipeline, opts: &Options) -> Result<Summary> {
    run_then(pipeline, opts, |_| ()).map(|(summary, ())| summary)
}

/// Runs `pipeline`, then `then` on the finished run directory while it is still locked, so what `then` adds
/// (figures, a report) cannot mix with another run's tables. A run that fails leaves no staging directory.
pub fn run_then<T>(pipeline: &Pipeline, opts: &Options, then: impl FnOnce(&Summary) -> T) -> Result<(Summary, T)> {
    check_places(opts)?;
    let dag = crate::dag::build(pipeline)?;
    let _guard = lock_run(&opts.out)?;
    refuse_foreign(&opts.out)?;
    // The run is assembled beside `out` and swapped into place whole; a failed run's staging directory is
    // removed by its guard, and one a killed run left is removed here (`Staging::beside`).
    let staging = sstg_core::fsx::Staging::beside(&opts.out).map_err(io("creating", &opts.out))?;
    let summary = run_locked(pipeline, opts, &dag, staging)?;
    let after = then(&summary);
    Ok((summary, after))
}

/// `path` made absolute against the current directory, with `.` and `..` resolved by name (the longest
/// existing ancestor is canonicalised, so a symlinked parent compares as itself).
fn absolute(path: &Path) -> Result<PathBuf> {
    use std::path::Component;
    let cwd = std::env::current_dir().map_err(io("reading the current directory", Path::new(".")))?;
    let mut out = PathBuf::new();
    for c in cwd.join(path).components() {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::CurDir => {}
            other => out.push(other),
        }
    }
    let mut existing = out.clone();
    let mut rest = Vec::new();
    while !existing.exists() {
        let Some(name) = existing.file_name().map(std::ffi::OsStr::to_owned) else { break };
        rest.push(name);
        existing.pop();
    }
    let mut resolved = fs::canonicalize(&existing).unwrap_or(existing);
    resolved.extend(rest.iter().rev());
    Ok(resolved)
}

/// Refuses, before any work, a run directory that a run cannot replace whole (the current directory or one
/// above it) and a cache inside the run directory (the swap would delete it) or a run inside the cache.
pub fn check_places(opts: &Options) -> Result<()> {
    let out = absolute(&opts.out)?;
    let cwd = absolute(Path::new("."))?;
    if out.parent().is_none() || cwd.starts_with(&out) {
        return Err(Error::Spec(format!(
            "--out {} is the current directory or one above it: a run replaces its directory whole; give it a \
             directory of its own, such as data/runs/NAME",
            opts.out.display()
        )));
    }
    let cache = absolute(&opts.cache)?;
    if cache.starts_with(&out) {
        return Err(Error::Spec(format!(
            "--cache {} is inside --out {}: a run replaces its directory whole and would take the cache with it; \
             keep the cache beside the runs (the default is data/cache)",
            opts.cache.display(),
            opts.out.display()
        )));
    }
    if out.starts_with(&cache) {
        return Err(Error::Spec(format!(
            "--out {} is inside --cache {}: the cache holds only its entries; give the run a directory of its own",
            opts.out.display(),
            opts.cache.display()
        )));
    }
    Ok(())
}

/// The body of a run, with the run directory locked: stages, then the staging directory swapped into place.
fn run_locked(pipeline: &Pipeline, opts: &Options, dag: &Dag, guard: sstg_core::fsx::Staging) -> Result<Summary> {
    let started = Instant::now();
    let staging = guard.path().to_path_buf();
    let mut runner = Runner {
        cache: Cache::new(&opts.cache),
        dag,
        done: BTreeMap::new(),
        external: BTreeMap::new(),
        staging: staging.clone(),
        progress: opts.progress,
        spaces: Vec::new(),
    };
    let mut stages = Vec::new();
    let mut phases = Vec::new();
    for (i, node) in dag.nodes.iter().enumerate() {
        if node.stage == <stages::Tables as sstg_stage_api::Stage>::NAME {
            let (r, phase) =
                Phase::measure("assemble the run's tables", || assemble(&runner, dag, &staging, &opts.out));
            r?;
            phases.push(phase);
        }
        stages.push(runner.step(i, node)?);
    }
    // The rendered tables, then the record, then the swap.
    for dir in [sstg_stage_api::paths::TABLES, sstg_stage_api::paths::FIGURES, sstg_stage_api::paths::EXAMPLE] {
        if let Some(d) = runner.done.get(dir) {
            let drawn = runner.cache.entry_dir(&d.stage, &d.key).join(dir);
            if drawn.is_dir() {
                copy_tree(&drawn, &staging.join(dir))?;
            }
        }
    }
    let lock = RunLock {
        pipeline: pipeline.name.clone(),
        settings: opts.settings.clone(),
        parameters: serde_json::to_value(pipeline).map_err(|e| Error::Spec(e.to_string()))?,
        stages: dag
            .nodes
            .iter()
            .filter_map(|n| {
                let d = runner.done.get(&n.id)?;
                Some(StageRecord {
                    id: n.id.clone(),
                    stage: d.stage.clone(),
                    version: d.manifest.version,
                    key: d.key.clone(),
                    params: d.manifest.params.clone(),
                    inputs: d.manifest.inputs.clone(),
                    outputs: d.manifest.outputs.clone(),
                })
            })
            .collect(),
        tables: dag.exposed.iter().map(|(t, n)| ((*t).to_owned(), n.clone())).collect(),
    };
    let text = serde_json::to_string_pretty(&lock).map_err(|e| Error::Spec(e.to_string()))?;
    write_atomic(&staging.join(RUN_LOCK), format!("{text}\n").as_bytes())?;
    swap(guard, &opts.out)?;
    Ok(Summary { run: opts.out.clone(), stages, phases, seconds: started.elapsed().as_secs_f64() })
}

/// Links the exposed tables (and the world) into the staging directory.
fn assemble(runner: &Runner<'_>, dag: &Dag, staging: &Path, out: &Path) -> Result<()> {
    fs::create_dir_all(staging).map_err(io("creating", staging))?;
    for (table, nodes) in &dag.exposed {
        for (part, id) in nodes.iter().enumerate() {
            let Some(d) = runner.done.get(id) else { continue };
            let entry = runner.cache.entry_dir(&d.stage, &d.key);
            let parts = Parts { entry: &entry, checks: &d.manifest.files, previous: &out.join(table), part };
            parts.copy(&entry.join(table), &staging.join(table), Path::new(table))?;
        }
    }
    let world = match &dag.world {
        Some(Src::Out(id, output)) => {
            runner.done.get(id).map(|d| runner.cache.entry_dir(&d.stage, &d.key).join(output))
        }
        Some(Src::Path(p)) => Some(p.clone()),
        _ => None,
    };
    let final_abs = if out.is_absolute() {
        out.to_path_buf()
    } else {
        std::env::current_dir().map_err(io("reading the current directory", Path::new(".")))?.join(out)
    };
    match world {
        Some(w) if matches!(dag.world, Some(Src::Out(..))) => {
            // The run keeps its own links to the world, so `sstg nav` and `sstg figures` work after the cache
            // is cleared.
            copy_tree(&w, &staging.join("world"))?;
            NavSource::World(final_abs.join("world")).record(staging)?;
        }
        Some(w) => NavSource::World(w).record(staging)?,
        None => {
            if let Some(n) = dag.node("ingest")
                && let Some((_, src)) = n.inputs.iter().find(|(k, _)| k == "nav")
            {
                let p = match src {
                    Src::Path(p) => Some(p.clone()),
                    Src::Out(id, o) => runner.done.get(id).map(|d| runner.cache.entry_dir(&d.stage, &d.key).join(o)),
                    Src::Run => None,
                };
                if let Some(p) = p {
                    let source = match n.nav {
                        Some(NavKind::Map) => NavSource::Map(p),
                        _ => NavSource::Capture(p),
                    };
                    source.record(staging)?;
                }
            }
        }
    }
    Ok(())
}

/// One exposed part of a table being assembled: its cache entry and the entry's file checks, and where the run
/// being replaced holds the table.
struct Parts<'a> {
    entry: &'a Path,
    checks: &'a BTreeMap<String, crate::cache::FileCheck>,
    previous: &'a Path,
    part: usize,
}

impl Parts<'_> {
    /// Puts `from/<partition>/part-0.parquet` in the run as `to/<partition>/part-<part>.parquet` (`rel`: `from`
    /// within the entry), never as the cache's own file (a file changed in a run must not change what the cache
    /// serves):
    /// - where the run being replaced holds the file with the length and CRC-32 the entry's manifest records, that
    ///   file is hard-linked (the old run is removed when the new one takes its place);
    /// - otherwise the entry's shared run copy ([`shared_copy`]) is hard-linked, so every run directory that
    ///   exposes an unchanged table holds the same one copy of it (a re-fusion into a new directory no longer
    ///   copies the 614 MB `frames` of `full`);
    /// - where links cannot be made (the run on another file system), the file is copied.
    ///
    /// Each carries its entry file's modification time, so the checks read only files whose time has changed.
    fn copy(&self, from: &Path, to: &Path, rel: &Path) -> Result<()> {
        fs::create_dir_all(to).map_err(io("creating", to))?;
        for e in fs::read_dir(from).map_err(io("listing", from))? {
            let e = e.map_err(io("listing", from))?;
            let src = e.path();
            if src.is_dir() {
                self.copy(&src, &to.join(e.file_name()), &rel.join(e.file_name()))?;
            } else if src.extension().is_some_and(|x| x == "parquet") {
                let name = format!("part-{}.parquet", self.part);
                let dst = to.join(&name);
                let key = rel.join(e.file_name()).to_string_lossy().replace('\\', "/");
                let inside = rel.strip_prefix(rel.iter().next().unwrap_or_default()).unwrap_or(rel);
                let old = self.previous.join(inside).join(&name);
                let check = self.checks.get(&key);
                let reusable = check.is_some_and(|check| crate::cache::holds(&old, check));
                let from_old = reusable && fs::hard_link(&old, &dst).is_ok();
                let from_shared = !from_old
                    && check.is_some_and(|check| {
                        shared_copy(self.entry, &key, &src, check)
                            .is_ok_and(|shared| fs::hard_link(shared, &dst).is_ok())
                    });
                if !from_old && !from_shared {
                    fs::copy(&src, &dst).map_err(io("copying", &src))?;
                }
                if !from_shared && let Some(check) = check {
                    // The entry's time from here on (a shared copy was given it when it was made).
                    crate::cache::stamp_like(&dst, check);
                }
            }
        }
        Ok(())
    }
}

/// The shared run copy of an entry's file `key` (`src`): `<entry>/.shared/<key>`, a copy of the entry's file made
/// the first time a run exposes it, read-only, with the entry file's modification time. Run directories hard-link
/// it, so they share it with each other but never with the cache: a file changed in place in a run changes the
/// other runs' copy too, but not what the cache serves, and the next run that finds the copy changed (its length
/// or time, then its CRC-32) makes a new one from the entry. Hidden, so the entry's own checks never see it; it
/// goes when the entry goes.
fn shared_copy(entry: &Path, key: &str, src: &Path, check: &crate::cache::FileCheck) -> Result<PathBuf> {
    let shared = entry.join(SHARED).join(key);
    if crate::cache::holds(&shared, check) {
        return Ok(shared);
    }
    let dir = shared.parent().unwrap_or(entry);
    fs::create_dir_all(dir).map_err(io("creating", dir))?;
    sstg_core::fsx::copy_atomic(src, &shared, |tmp| {
        crate::cache::stamp_like(tmp, check);
        let mut perms = fs::metadata(tmp)?.permissions();
        perms.set_readonly(true);
        fs::set_permissions(tmp, perms)
    })
    .map_err(io("copying", src))?;
    Ok(shared)
}

/// The directory of an entry's shared run copies ([`shared_copy`]).
pub const SHARED: &str = ".shared";

/// A non-empty directory without `run.lock` is somebody else's: a run never replaces it.
fn refuse_foreign(out: &Path) -> Result<()> {
    if out.exists() && !out.join(RUN_LOCK).is_file() && fs::read_dir(out).map_err(io("listing", out))?.next().is_some()
    {
        return Err(Error::Spec(format!(
            "{} exists and is not a run directory (it has no {RUN_LOCK}); choose another --out",
            out.display()
        )));
    }
    Ok(())
}

/// Moves the finished run into place: the old one aside first, so `out` is always one whole run.
fn swap(staging: sstg_core::fsx::Staging, out: &Path) -> Result<()> {
    if out.exists() {
        refuse_foreign(out)?;
    }
    staging.commit().map_err(io("renaming into place", out))?;
    Ok(())
}

/// What `--explain` says about one stage.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Id.
    pub id: String,
    /// Whether it will run.
    pub runs: bool,
    /// Why (or why not).
    pub why: Vec<String>,
}

/// Which stages `run` would run and why, without running any.
pub fn explain(pipeline: &Pipeline, opts: &Options) -> Result<Vec<Plan>> {
    let dag = crate::dag::build(pipeline)?;
    let previous = RunLock::read(&opts.out)?;
    let prev = |id: &str| previous.as_ref().and_then(|l| l.stages.iter().find(|s| s.id == id));
    let mut runner = Runner {
        cache: Cache::new(&opts.cache),
        dag: &dag,
        done: BTreeMap::new(),
        external: BTreeMap::new(),
        staging: PathBuf::new(),
        progress: false,
        spaces: Vec::new(),
    };
    let mut plans = Vec::new();
    let mut will_run: Vec<String> = Vec::new();
    for node in &dag.nodes {
        let upstream: Vec<String> = node
            .inputs
            .iter()
            .filter_map(|(name, s)| match s {
                Src::Out(id, _) if will_run.contains(id) => Some(format!("input {name} comes from {id}, which runs")),
                _ => None,
            })
            .collect();
        if !upstream.is_empty() {
            let mut why = upstream;
            why.dedup();
            if let Some(p) = prev(&node.id) {
                why.extend(spec::diff(&p.params, &node.params));
            }
            plans.push(Plan { id: node.id.clone(), runs: true, why });
            will_run.push(node.id.clone());
            continue;
        }
        let inputs = runner.resolve(node)?;
        let (params, digests, key) = Runner::key(node, &inputs)?;
        let stage = stages::get(node.stage)?;
        let found = runner.cache.lookup(stage.name(), &key)?;
        if found.as_ref().is_some_and(|m| m.report.get(sstg_stage_api::INCOMPLETE) == Some(&Value::Bool(true))) {
            plans.push(Plan {
                id: node.id.clone(),
                runs: true,
                why: vec!["its cached run has failed live requests (only those are sent again)".into()],
            });
            will_run.push(node.id.clone());
            continue;
        }
        if let Some(m) = found {
            plans.push(Plan { id: node.id.clone(), runs: false, why: vec![format!("cached ({})", &key[..12])] });
            runner.done.insert(node.id.clone(), Done { stage: m.stage.clone(), key, manifest: m });
            continue;
        }
        let mut why = Vec::new();
        match prev(&node.id) {
            Some(p) => {
                if p.version != stage.version() {
                    why.push(format!("stage version {} → {}", p.version, stage.version()));
                }
                why.extend(spec::diff(&p.params, &params).into_iter().map(|d| format!("parameter {d}")));
                for (k, d) in &digests {
                    match p.inputs.get(k) {
                        Some(old) if old == d => {}
                        Some(_) => why.push(format!("input {k} changed")),
                        None => why.push(format!("new input {k}")),
                    }
                }
                if why.is_empty() {
                    why.push("same key as the last run, but its cache entry is gone".into());
                }
            }
            None => why.push("not in the cache".into()),
        }
        plans.push(Plan { id: node.id.clone(), runs: true, why });
        will_run.push(node.id.clone());
    }
    Ok(plans)
}
