//! `sstg stage NAME`: one stage alone, reading and writing the tables of DESIGN.md.
//!
//! Everything here is derived from the stage's own definition (`impl Stage`, listed in
//! `sstg_pipeline::stages::STAGES`): its parameters, the tables it reads from `--in`, the paths it reads from
//! `--world`, `--capture` and `--responses`, and the report it prints.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use clap::builder::{PossibleValue, PossibleValuesParser};
use sstg_core::fsx::OutputDir;
use sstg_pipeline::stages;
use sstg_stage_api::AnyStage;
use sstg_stage_api::params;
use sstg_stage_api::{Ctx, Port, Quiet, paths};
use sstg_stages::navspace::{NavSource, NavSpace};

fn stage_names() -> PossibleValuesParser {
    PossibleValuesParser::new(stages::standalone().map(|s| PossibleValue::new(s.name()).help(s.about())))
}

#[derive(Debug, Args)]
pub struct StageArgs {
    /// The stage to run.
    #[arg(value_parser = stage_names())]
    pub name: String,
    /// Directory with the input tables (from earlier stages); defaults to --out.
    #[arg(long = "in")]
    pub input: Option<PathBuf>,
    /// Directory the stage writes its tables to (created if needed; its tables are replaced atomically).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Set a parameter: --set key=value (repeatable; nested keys with dots, e.g. topics.rgb=/cam/rgb).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub settings: Vec<String>,
    /// Print the stage's parameters and their values, and exit.
    #[arg(long)]
    pub show_params: bool,
    /// The embedded world (`sstg world generate`): navigable space, scene order, and the simulated detector.
    #[arg(long)]
    pub world: Option<PathBuf>,
    /// Survey captures: a directory of per-scene recordings, one rosbag2 directory, or one .mcap (ingest; the
    /// sim detector's semantic images).
    #[arg(long)]
    pub capture: Option<PathBuf>,
    /// Navigable space: world:DIR, map:FILE (map_server YAML or Habitat .navmesh) or capture:PATH (the /map
    /// topic). Default: --world, else what an earlier stage recorded in --in, else --capture's /map.
    #[arg(long)]
    pub nav: Option<String>,
    /// Recorded model answers for the replay backend (JSON Lines; sets backend=replay).
    #[arg(long)]
    pub responses: Option<PathBuf>,
    /// Scene id when the input is a single map or recording (default: the file or directory name).
    #[arg(long)]
    pub scene: Option<String>,
    /// detect only: after the stage, write its responses as replay JSON Lines to FILE, so the run can be
    /// reproduced offline, byte for byte (`--responses FILE`).
    #[arg(long, value_name = "FILE")]
    pub export_replay: Option<PathBuf>,
    /// A stage cache (`sstg run --cache`): the navmeshes, with their corner graphs, are read from its navmesh
    /// store and any built here are kept there, so a stage alone does not rebuild what a pipeline built.
    #[arg(long, env = "SSTG_CACHE")]
    pub cache: Option<PathBuf>,
}

/// The stage's parameters: its defaults, `backend = replay` when answers are given, then `--set`.
fn configure(stage: &dyn AnyStage, args: &StageArgs) -> Result<serde_json::Value> {
    let mut settings = Vec::new();
    if args.responses.is_some() && stage.defaults().get("backend").is_some() {
        settings.push(("backend".to_owned(), "replay".to_owned()));
    }
    for s in &args.settings {
        settings.push(params::parse_setting(s)?);
    }
    Ok(stage.configure(None, &settings)?)
}

/// What a command gives a stage besides its parameters: the directory of its input tables, the files and
/// directories of its flags, the navigable space and the scene id. `sstg stage` and every command that runs a
/// method (`sstg world generate|survey|rearrange`, `sstg tables`) build the stage's context from it
/// ([`execute`]), so each runs exactly what a pipeline runs.
#[derive(Debug, Clone, Default)]
pub struct Given {
    /// Directory with the input tables.
    pub input: PathBuf,
    /// `--world DIR`.
    pub world: Option<PathBuf>,
    /// `--capture PATH`.
    pub capture: Option<PathBuf>,
    /// `--responses FILE.jsonl`.
    pub responses: Option<PathBuf>,
    /// `--run DIR` (the tables stage).
    pub run: Option<PathBuf>,
    /// `--nav world:DIR|map:FILE|capture:PATH`.
    pub nav: Option<String>,
    /// `--scene ID`.
    pub scene: Option<String>,
    /// A navigable space already built, shared by several stages as a pipeline's runner shares it (`sstg bench`);
    /// without it each stage builds its own from the source the flags name.
    pub space: Option<std::sync::Arc<NavSpace>>,
    /// Run a stage that uses the navigable space without one when none is given or recorded (the figures then
    /// draw their charts and no maps) instead of refusing.
    pub space_optional: bool,
    /// Where navmeshes are kept between processes (a stage cache's navmesh store), for a space built here.
    pub navmesh_store: Option<PathBuf>,
}

impl Given {
    fn from_args(args: &StageArgs, input: PathBuf) -> Self {
        Self {
            input,
            world: args.world.clone(),
            capture: args.capture.clone(),
            responses: args.responses.clone(),
            run: None,
            nav: args.nav.clone(),
            scene: args.scene.clone(),
            space: None,
            space_optional: false,
            navmesh_store: args.cache.as_ref().map(|c| c.join(sstg_stage_api::paths::NAVMESH_STORE)),
        }
    }

    fn nav_source(&self) -> Result<Option<NavSource>> {
        if let Some(spec) = &self.nav {
            return Ok(Some(NavSource::parse(spec)?));
        }
        if let Some(w) = &self.world {
            return Ok(Some(NavSource::World(w.clone())));
        }
        if let Some(recorded) = NavSource::recorded(&self.input)? {
            return Ok(Some(recorded));
        }
        Ok(self.capture.clone().map(NavSource::Capture))
    }

    /// The flag that gives path input `port`, and what it is for.
    fn path(&self, stage: &str, port: &str) -> Result<Option<&PathBuf>> {
        let (given, flag, what) = match port {
            paths::WORLD => (&self.world, "--world DIR", "the embedded world (the sim backend's objects and views)"),
            paths::CAPTURES => (&self.capture, "--capture PATH", "the survey captures"),
            paths::REPLAY => (&self.responses, "--responses FILE.jsonl", "the recorded answers of the replay backend"),
            paths::RUN => (&self.run, "--run DIR", "a run directory"),
            _ => return Ok(None),
        };
        match given {
            Some(p) => Ok(Some(p)),
            None => bail!("{stage} reads {what}: give {flag}"),
        }
    }
}

/// Runs `stage` with `params` on what `given` holds, writing into `out` (path outputs where `outputs` places
/// them), and records the navigable space it used beside its tables.
pub fn execute(
    stage: &dyn AnyStage,
    params: &serde_json::Value,
    given: &Given,
    out: &Path,
    outputs: std::collections::BTreeMap<String, PathBuf>,
) -> Result<sstg_stage_api::Report> {
    let mut inputs = std::collections::BTreeMap::new();
    for i in stage.inputs(params)? {
        match i.port {
            Port::Table { name, .. } => {
                // A missing required table is named (with the stage that makes it) when the stage reads it.
                if !i.optional || given.input.join(name).is_dir() {
                    inputs.insert(name.to_owned(), given.input.clone());
                }
            }
            Port::Path(name) => match given.path(stage.name(), name) {
                Ok(Some(p)) => {
                    inputs.insert(name.to_owned(), p.clone());
                }
                Ok(None) => {}
                // An optional path that was not given is simply left out.
                Err(_) if i.optional => {}
                Err(e) => return Err(e),
            },
            // A family gathers inputs that a pipeline's lanes name (`views@<lane>`); alone there are none.
            Port::Family(_) => {}
        }
    }
    let source = if stage.nav() && given.space_optional {
        given.nav_source()?
    } else if stage.nav() {
        Some(given.nav_source()?.context(
            "this stage needs the navigable space: give --world DIR or --nav world:DIR|map:FILE|capture:PATH \
             (or run ingest or topology into the same directory first, which records it)",
        )?)
    } else {
        None
    };
    // The space given (shared by several stages), else one built from the source; none for a stage without it.
    let built = if given.space.is_none() {
        source.clone().map(|s| match &given.navmesh_store {
            Some(store) => NavSpace::new(s).with_store(store),
            None => NavSpace::new(s),
        })
    } else {
        None
    };
    let space = if stage.nav() { given.space.as_deref().or(built.as_ref()) } else { None };
    let ctx = Ctx {
        inputs,
        outputs,
        nav: space.map(|s| -> &(dyn std::any::Any + Sync) { s }),
        scene: given.scene.clone(),
        ..Ctx::new(out, &Quiet)
    };
    let report = stage.run(params, &ctx)?;
    if let Some(s) = &source {
        s.record(out)?;
    }
    if let Some(space) = built {
        space.persist()?;
        sstg_core::drop_later(space);
    }
    Ok(report)
}

/// Runs the registry's stage `name` as a pipeline would, for a command whose `--out DIR` is the stage's one path
/// output `port` itself (`sstg world generate --out`, `sstg figures --out`): its parameters are its defaults with
/// `set` applied (typed JSON values, so a text such as `0.25` stays text where the parameter is text), and nothing
/// but that output is kept.
pub fn run_into(
    name: &str,
    set: &[(&str, serde_json::Value)],
    given: &Given,
    (port, out): (&str, &Path),
) -> Result<sstg_stage_api::Report> {
    let stage = stages::get(name)?;
    let mut params = stage.defaults();
    if let Some(fields) = params.as_object_mut() {
        for (key, value) in set {
            fields.insert((*key).to_owned(), value.clone());
        }
    }
    let params = stage.configure(Some(&params), &[])?;
    let scratch = tempfile::Builder::new().prefix("sstg-stage-").tempdir().context("creating a scratch directory")?;
    let outputs = std::collections::BTreeMap::from([(port.to_owned(), out.to_path_buf())]);
    execute(stage, &params, given, scratch.path(), outputs)
}

fn dirs(args: &StageArgs) -> Result<(PathBuf, PathBuf, OutputDir)> {
    let out = args.out.clone().or_else(|| args.input.clone()).context("give --out DIR (and --in DIR for inputs)")?;
    let input = args.input.clone().unwrap_or_else(|| out.clone());
    let created = OutputDir::create(&out).with_context(|| format!("creating {}", out.display()))?;
    Ok((input, out, created))
}

pub fn run(args: &StageArgs) -> Result<ExitCode> {
    let started = Instant::now();
    let stage = stages::get(&args.name)?;
    let params = configure(stage, args)?;
    if args.show_params {
        let listing = params::listing(&params);
        if listing.is_empty() {
            println!("{} has no parameters", stage.name());
        }
        for (k, v) in listing {
            println!("{}.{k} = {v}", stage.name());
        }
        return Ok(ExitCode::SUCCESS);
    }
    if args.export_replay.is_some() && stage.name() != "detect" {
        bail!("--export-replay is for the detect stage (its responses); {} has none", stage.name());
    }
    let (input, out, created) = dirs(args)?;
    let given = Given::from_args(args, input);
    let report = execute(stage, &params, &given, &out, std::collections::BTreeMap::new())?;
    // A report quotes what a stage read (frame ids, an endpoint's errors): control characters print as escapes.
    for line in &report.details {
        eprintln!("{}", sstg_core::text::printable(line));
    }
    for n in &report.notes {
        eprintln!("note: {}", sstg_core::text::printable(n));
    }
    created.keep();
    if let Some(file) = &args.export_replay {
        let responses: Vec<sstg_tables::responses::ResponseRow> = sstg_tables::io::read_table(&out, None)?;
        let text = sstg_stages::detect::replay::export(&responses);
        sstg_core::fsx::write_atomic(file, text.as_bytes()).with_context(|| format!("writing {}", file.display()))?;
        eprintln!("{} responses written as replay lines to {}", text.lines().count(), file.display());
    }
    println!("{} -> {}", sstg_core::text::printable(&report.summary), out.display());
    eprintln!("{} took {:.2} s", stage.name(), started.elapsed().as_secs_f64());
    if report.problems > 0 {
        eprintln!(
            "{} found {} problems (listed above); everything readable was read and the tables were written",
            stage.name(),
            report.problems
        );
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}
