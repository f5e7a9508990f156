//! One definition per stage: its name, version, parameters, what it reads and writes, and how it runs.
//!
//! Each stage module implements [`Stage`] beside its `run` function. The pipeline (`sstg-pipeline`'s
//! registry) and `sstg stage NAME` are both derived from that one description:
//! - the pipeline wires a stage's declared [`Input`]s to the outputs of the stages before it and keys its
//!   cache entry by the name, the version, the parameters, the input digests and the declared outputs with
//!   their tables' schema versions;
//! - `sstg stage NAME` reads the declared tables from `--in`, the declared paths from `--world`, `--capture`
//!   and `--responses`, and prints the stage's [`Report`].
//!
//! Adding a stage is its module (with its `impl Stage`) and one line in the registry.

use std::any::Any;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;
use sstg_tables::Table;
use sstg_tables::io::{read_table, write_table};

use crate::error::{Error, Result};

/// Inputs that are files or directories rather than tables.
pub mod paths {
    /// The embedded world directory (`sstg world generate`).
    pub const WORLD: &str = "world";
    /// Survey captures: a directory of per-scene recordings, one rosbag2 directory or one `.mcap`.
    pub const CAPTURES: &str = "captures";
    /// Recorded model answers (JSON Lines) for a replay backend (`[replay] detect` or `verify`).
    pub const REPLAY: &str = "replay";
    /// Plan's known geodesics (`geodesics.bin`), reused by a later plan over the same candidates.
    pub const GEODESICS: &str = "geodesics";
    /// The rendered paper tables.
    pub const TABLES: &str = "tables";
    /// The drawn figures (PNG and SVG).
    pub const FIGURES: &str = "figures";
    /// The demo's example request: a Nav2 bag and its picture.
    pub const EXAMPLE: &str = "example";
    /// The directory of the cache (the answer caches' root, [`super::Ctx::answers`]) that keeps built navmeshes.
    pub const NAVMESH_STORE: &str = "navmesh";
    /// The run directory being assembled (read by the `tables` stage).
    pub const RUN: &str = "run";
}

/// Something a stage reads or writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Port {
    /// A table of DESIGN.md, with the schema version its rows are written in.
    Table {
        /// The table name.
        name: &'static str,
        /// `Table::VERSION`.
        schema_version: u32,
    },
    /// A file or directory (see [`paths`]).
    Path(&'static str),
    /// Every input whose name matches a pattern, `*` standing for any run of characters (`views@*`: each lane's
    /// views; `*#*`: every part of every table the run shows). The runner gives each match under its own name.
    Family(&'static str),
}

impl Port {
    /// The table `T`.
    pub const fn table<T: Table>() -> Self {
        Self::Table { name: T::NAME, schema_version: T::VERSION }
    }

    /// Its name: the table's, or the path's.
    pub const fn name(&self) -> &'static str {
        match self {
            Self::Table { name, .. } | Self::Path(name) | Self::Family(name) => name,
        }
    }

    /// Whether input `name` is one this port stands for: its own name, or a match of its family's pattern.
    pub fn matches(&self, name: &str) -> bool {
        match self {
            Self::Family(pattern) => glob(pattern, name),
            other => other.name() == name,
        }
    }

    /// Whether it is a table.
    pub const fn is_table(&self) -> bool {
        matches!(self, Self::Table { .. })
    }
}

/// A declared input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Input {
    /// What is read.
    pub port: Port,
    /// Whether the stage runs without it (and does less).
    pub optional: bool,
}

impl Input {
    /// The table `T`, required.
    pub const fn table<T: Table>() -> Self {
        Self { port: Port::table::<T>(), optional: false }
    }

    /// A file or directory, required.
    pub const fn path(name: &'static str) -> Self {
        Self { port: Port::Path(name), optional: false }
    }

    /// Every input matching `pattern` ([`Port::Family`]); none is no error.
    pub const fn family(pattern: &'static str) -> Self {
        Self { port: Port::Family(pattern), optional: true }
    }

    /// The same input, optional.
    #[must_use]
    pub const fn optional(self) -> Self {
        Self { optional: true, ..self }
    }
}

/// Progress of a long stage, shown by whoever runs it.
pub trait Progress: Sync {
    /// What is being done now.
    fn message(&self, _text: &str) {}
    /// How many steps there are, from 0.
    fn length(&self, _steps: u64) {}
    /// One more step done.
    fn step(&self) {}
}

/// Progress that shows nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Quiet;

impl Progress for Quiet {}

/// What a stage gets: where to write, where each input is, the navigable space.
pub struct Ctx<'a> {
    /// The directory the stage writes into (tables as `<table>/`, paths as `<name>` unless [`Ctx::outputs`] places
    /// them elsewhere).
    pub out: &'a Path,
    /// Path output name → where to write it instead of `out/<name>` (a command's `--out DIR` is the world or the
    /// captures directory itself). Empty in a pipeline.
    pub outputs: BTreeMap<String, PathBuf>,
    /// Input name → path: for a table, the directory that holds it; else the file or directory itself.
    pub inputs: BTreeMap<String, PathBuf>,
    /// Input name → content digest, when the runner knows it (the pipeline does; `sstg stage` does not).
    pub digests: BTreeMap<String, String>,
    /// The navigable space, for stages that declare [`Stage::NAV`]. It is held opaque here: the navigable space
    /// is built from the embedded world's floor plans, recordings and map files, which live in crates above this
    /// one; a stage asks for the type it expects with [`Ctx::nav`].
    pub nav: Option<&'a (dyn Any + Sync)>,
    /// Root of the answer caches kept across runs (`verify-answers/`, `chat-answers/`), when the runner keeps
    /// them (the pipeline: its cache directory).
    pub answers: Option<PathBuf>,
    /// The scene id to give a single map or recording (`sstg stage --scene`).
    pub scene: Option<String>,
    /// Progress.
    pub progress: &'a dyn Progress,
}

impl<'a> Ctx<'a> {
    /// A context writing into `out` with nothing given yet: the runner fills in the inputs, the navigable space and
    /// the rest (`Ctx { inputs, ..Ctx::new(out, progress) }`).
    pub fn new(out: &'a Path, progress: &'a dyn Progress) -> Self {
        Self {
            out,
            outputs: BTreeMap::new(),
            inputs: BTreeMap::new(),
            digests: BTreeMap::new(),
            nav: None,
            answers: None,
            scene: None,
            progress,
        }
    }

    /// Where to write path output `name`: `out/<name>`, or where [`Ctx::outputs`] places it.
    pub fn output(&self, name: &str) -> PathBuf {
        self.outputs.get(name).cloned().unwrap_or_else(|| self.out.join(name))
    }

    /// The path of input `name`.
    ///
    /// # Errors
    /// [`Error::Internal`] when the runner did not provide an input the stage declared.
    pub fn path(&self, name: &str) -> Result<&Path> {
        self.inputs
            .get(name)
            .map(PathBuf::as_path)
            .ok_or_else(|| Error::Internal(format!("the stage was given no input {name:?}")))
    }

    /// Whether input `name` was given (optional inputs).
    pub fn has(&self, name: &str) -> bool {
        self.inputs.contains_key(name)
    }

    /// The navigable space, as the type `T` the stage expects (sstg-stages' `NavSpace`).
    ///
    /// # Errors
    /// [`Error::Internal`] when the runner did not build it for a stage that declared it, or built another type.
    pub fn nav<T: Any>(&self) -> Result<&T> {
        let space = self.nav.ok_or_else(|| Error::Internal("the stage was given no navigable space".into()))?;
        let any: &dyn Any = space;
        any.downcast_ref::<T>().ok_or_else(|| {
            Error::Internal(format!("the navigable space given is not a {}", std::any::type_name::<T>()))
        })
    }

    /// The rows of input table `T`.
    ///
    /// # Errors
    /// When the table is missing or cannot be read.
    pub fn read<T: Table>(&self) -> Result<Vec<T>> {
        Ok(read_table::<T>(self.path(T::NAME)?, None)?)
    }

    /// The rows of optional input table `T`, empty when it was not given.
    ///
    /// # Errors
    /// When the table was given but cannot be read.
    pub fn read_optional<T: Table>(&self) -> Result<Vec<T>> {
        if self.has(T::NAME) { self.read() } else { Ok(Vec::new()) }
    }

    /// Writes output table `T` and counts its rows in `report`.
    ///
    /// # Errors
    /// When the table cannot be written.
    pub fn put<T: Table>(&self, report: &mut Report, rows: &[T]) -> Result<()> {
        write_table(self.out, rows)?;
        report.rows.insert(T::NAME.to_owned(), rows.len());
        Ok(())
    }
}

/// The report key of [`Report::phases`] (`read 0.052, compute 0.151, write 0.060`).
pub const PHASES: &str = "phases";

/// The report key of [`Report::incomplete`].
pub const INCOMPLETE: &str = "incomplete";

/// How a note that people must see begins: `sstg run` prints such notes on stderr whenever it runs the stage or
/// takes it from the cache (`sstg stage` prints every note).
pub const WARNING: &str = "warning: ";

/// What a stage reports: rows per output table, counts by status, figures, and lines for people.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Report {
    /// Output table → rows written.
    pub rows: BTreeMap<String, usize>,
    /// A status column → value → count (`candidates` → `ok` → 2,301).
    pub counts: BTreeMap<String, BTreeMap<String, usize>>,
    /// Other figures (`geodesic_calls`, `retained`, …).
    pub figures: BTreeMap<String, Value>,
    /// Notes for people (a replay line that matched nothing, …).
    pub notes: Vec<String>,
    /// Problems found in the input; the stage still wrote everything readable. `sstg stage` exits 2.
    pub problems: usize,
    /// The first problems, named.
    pub problem_examples: Vec<String>,
    /// Per-scene lines for people (`sstg stage` prints them to stderr).
    pub details: Vec<String>,
    /// One line for people: what was written.
    pub summary: String,
    /// Where the stage's time went (`read`, `compute`, `write`), seconds, in order: for people and benchmarks;
    /// a stage that records none has none.
    pub phases: Vec<(String, f64)>,
    /// Part of the output stands for live requests that failed and may succeed on a later try: a pipeline
    /// does not reuse such an entry but runs the stage again (its answer cache makes that cost only the failed
    /// requests).
    pub incomplete: bool,
}

impl Report {
    /// Sets figure `name`.
    pub fn figure(&mut self, name: &str, value: impl Into<Value>) {
        self.figures.insert(name.to_owned(), value.into());
    }

    /// Records phase `name` as the time since `since`, and returns now (the start of the next phase).
    pub fn phase(&mut self, name: &str, since: std::time::Instant) -> std::time::Instant {
        let now = std::time::Instant::now();
        self.phases.push((name.to_owned(), now.duration_since(since).as_secs_f64()));
        now
    }

    /// Sets the counts of `name`.
    pub fn count(&mut self, name: &str, counts: &BTreeMap<String, usize>) {
        self.counts.insert(name.to_owned(), counts.clone());
    }

    /// `ok 12, missing 3` for the counts of `name`.
    pub fn counts_line(&self, name: &str) -> String {
        self.counts
            .get(name)
            .map(|m| m.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", "))
            .unwrap_or_default()
    }

    /// The report as flat JSON, as the pipeline's cache manifest and `report.md` keep it: `rows.<table>`,
    /// each count map and figure under its name, `notes`, `problems`, `problem_examples`.
    pub fn to_json(&self) -> BTreeMap<String, Value> {
        let mut m = BTreeMap::new();
        for (t, n) in &self.rows {
            m.insert(format!("rows.{t}"), Value::from(*n));
        }
        for (k, c) in &self.counts {
            m.insert(k.clone(), Value::Object(c.iter().map(|(s, n)| (s.clone(), Value::from(*n))).collect()));
        }
        for (k, v) in &self.figures {
            m.insert(k.clone(), v.clone());
        }
        if !self.notes.is_empty() {
            m.insert("notes".into(), Value::from(self.notes.clone()));
        }
        if self.incomplete {
            m.insert(INCOMPLETE.into(), Value::Bool(true));
        }
        if !self.phases.is_empty() {
            let text: Vec<String> = self.phases.iter().map(|(k, s)| format!("{k} {s:.3}")).collect();
            m.insert(PHASES.into(), Value::from(text.join(", ")));
        }
        if self.problems > 0 || !self.problem_examples.is_empty() {
            m.insert("problems".into(), Value::from(self.problems));
            m.insert("problem_examples".into(), Value::from(self.problem_examples.clone()));
        }
        m
    }
}

/// The parameters of a stage that has none (an empty section; any key is refused).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoParams {}

/// Who runs a stage besides a pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A method stage a person also runs alone: `sstg stage NAME`, its tables read from `--in`.
    Stage,
    /// A stage with a command of its own, which runs it through the same registry (`world generate`).
    Command(&'static str),
    /// Only a pipeline runs it: it joins the outputs of several lanes (`gather`, `costs`).
    Pipeline,
}

/// A stage: written once, beside its `run` function.
pub trait Stage: 'static {
    /// Parameters: serde, documented, the paper's values as defaults, unknown keys refused.
    type Params: Serialize + DeserializeOwned + Default + Clone + std::fmt::Debug + PartialEq + Send + Sync;
    /// The stage's error.
    type Error: std::error::Error + Send + Sync + From<Error> + 'static;

    /// The name (`sstg stage NAME`, the cache directory).
    const NAME: &'static str;
    /// Bump when the stage's output changes for the same inputs and parameters (the cache key has it).
    const VERSION: u32;
    /// One line for `--help`: what it reads and writes.
    const ABOUT: &'static str;
    /// What it writes.
    const OUTPUTS: &'static [Port];
    /// Whether it needs the navigable space.
    const NAV: bool;
    /// Whether it belongs to the evaluator lane (the only stages that may read ground truth).
    const EVALUATOR: bool = false;
    /// Who runs it besides a pipeline.
    const KIND: Kind = Kind::Stage;

    /// Whether the parameters are usable: finite and within their documented bounds. Called wherever
    /// parameters are made (`sstg stage --set`, pipeline files, `--set` on a pipeline) before anything runs.
    ///
    /// # Errors
    /// [`Error::BadInput`] naming the parameter, its value and its bounds.
    fn check(_params: &Self::Params) -> Result<(), Self::Error> {
        Ok(())
    }

    /// What it reads with these parameters (a backend's inputs, an optional table).
    ///
    /// # Errors
    /// When the parameters name a backend or mode that does not exist.
    fn inputs(params: &Self::Params) -> Result<Vec<Input>, Self::Error>;

    /// Runs the stage into `ctx.out`.
    ///
    /// # Errors
    /// When an input cannot be read or the stage cannot produce its outputs.
    fn run(params: &Self::Params, ctx: &Ctx<'_>) -> Result<Report, Self::Error>;
}

/// Checks a parameter against its bounds: finite, and `lo ≤ value ≤ hi` (`lo_open`: `lo < value`).
///
/// # Errors
/// [`Error::BadInput`]: `fuse.cluster_radius_m = -1: expected a number in (0, 100]`.
pub fn bounded(name: &str, value: f64, (lo, lo_open): (f64, bool), hi: f64) -> Result<()> {
    let low_ok = if lo_open { value > lo } else { value >= lo };
    if value.is_finite() && low_ok && value <= hi {
        return Ok(());
    }
    Err(Error::BadInput(format!(
        "{name} = {}: expected a number in {}{lo}, {hi}]",
        sstg_core::text::number(value),
        if lo_open { "(" } else { "[" }
    )))
}

/// Whether `name` matches `pattern`, each `*` in it standing for any run of characters (possibly empty).
fn glob(pattern: &str, name: &str) -> bool {
    let mut parts = pattern.split('*');
    let Some(first) = parts.next() else { return pattern == name };
    let Some(mut rest) = name.strip_prefix(first) else { return false };
    let parts: Vec<&str> = parts.collect();
    let Some((last, middle)) = parts.split_last() else { return rest.is_empty() };
    for part in middle {
        match rest.find(part) {
            Some(at) => rest = &rest[at + part.len()..],
            None => return false,
        }
    }
    rest.len() >= last.len() && rest.ends_with(last)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_range_error_prints_its_number_briefly() {
        let e = bounded("fuse.cluster_radius_m", 1e300, (0.0, true), 100.0).unwrap_err().to_string();
        assert!(e.contains("fuse.cluster_radius_m = 1e300: expected a number in (0, 100]"), "{e}");
    }

    #[test]
    fn a_family_matches_its_pattern_only() {
        let views = Port::Family("views@*");
        assert!(views.matches("views@stale") && views.matches("views@updated-0.25"));
        assert!(!views.matches("views") && !views.matches("responses@stale"));
        let parts = Port::Family("*#*");
        assert!(parts.matches("nodes#0") && parts.matches("outcomes#12"));
        assert!(!parts.matches("nodes") && !parts.matches("run"));
        assert!(Port::Path("run").matches("run") && !Port::Path("run").matches("runs"));
    }
}
