//! `sstg run PIPELINE.toml` and `sstg demo`: a whole pipeline through the stage cache, then the run's tables,
//! figures, an example Nav2 bag and `report.md`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use sstg_pipeline::run::{self, Options, Status, Summary};
use sstg_pipeline::spec::Pipeline;
use sstg_tables::episodes::EpisodeRow;
use sstg_tables::io::read_table;

/// The pipeline `sstg demo` runs, embedded so the binary works from any directory.
const PAPER_TOML: &str = include_str!("../../../../pipelines/paper.toml");

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The pipeline file (pipelines/minival.toml, full.toml or paper.toml, or your own).
    pub pipeline: PathBuf,
    /// The run directory (default: data/runs/<pipeline name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Change one parameter: --set section.key=value (repeatable), e.g. --set fuse.cluster_radius_m=1.5.
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub settings: Vec<String>,
    /// Print which stages would run and why (which parameter or input changed), and run nothing.
    #[arg(long)]
    pub explain: bool,
    /// The stage cache.
    #[arg(long, env = "SSTG_CACHE", default_value = "data/cache")]
    pub cache: PathBuf,
    /// No progress bars or per-stage lines (the summary is still printed).
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// The run directory.
    #[arg(long, default_value = "data/runs/demo")]
    pub out: PathBuf,
    /// The main lane's world: minival (2 scenes, 30 episodes; ~18 s) or full (36 scenes, 1,000 episodes; ~5 min).
    #[arg(long, default_value = "minival", value_parser = ["minival", "full"])]
    pub preset: String,
    /// The stage cache.
    #[arg(long, env = "SSTG_CACHE", default_value = "data/cache")]
    pub cache: PathBuf,
    /// No progress bars or per-stage lines.
    #[arg(long, short)]
    pub quiet: bool,
}

fn apply_settings(p: &mut Pipeline, settings: &[String]) -> Result<()> {
    for s in settings {
        p.set(s)?;
    }
    Ok(())
}

pub fn run(args: &RunArgs) -> Result<ExitCode> {
    let mut p = Pipeline::read(&args.pipeline)?;
    apply_settings(&mut p, &args.settings)?;
    let out = args.out.clone().unwrap_or_else(|| Path::new("data/runs").join(&p.name));
    let opts = Options { cache: args.cache.clone(), out, settings: args.settings.clone(), progress: !args.quiet };
    if args.explain {
        return explain(&p, &opts);
    }
    // Figures and the report are drawn while the run directory is still locked.
    let (summary, outputs) = run::run_then(&p, &opts, |s| finish(s, false))?;
    let outputs = outputs?;
    print_summary(&summary, &outputs);
    Ok(ExitCode::SUCCESS)
}

fn explain(p: &Pipeline, opts: &Options) -> Result<ExitCode> {
    let plans = run::explain(p, opts)?;
    let runs = plans.iter().filter(|x| x.runs).count();
    println!(
        "{} ({} stages: {runs} would run, {} are cached) -> {}",
        p.name,
        plans.len(),
        plans.len() - runs,
        opts.out.display()
    );
    for x in &plans {
        let state = if x.runs { "run" } else { "cached" };
        println!("  {:<28} {state:<7} {}", x.id, x.why.first().map_or("", String::as_str));
        for more in x.why.iter().skip(1) {
            println!("  {:<28} {:<7} {more}", "", "");
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The example bag (demo) and the report; returns the outputs worth a link.
fn finish(summary: &Summary, example: bool) -> Result<Vec<(String, PathBuf)>> {
    let run_dir = &summary.run;
    let mut outputs = Vec::new();
    let mut phases = Vec::new();
    // The figures are a stage of the pipeline (`figures`), drawn into the run with its tables.
    if run_dir.join(sstg_stage_api::paths::FIGURES).is_dir() {
        outputs.push(("figures (PNG and SVG)".to_owned(), PathBuf::from("figures")));
    }
    if example {
        let (made, phase) = run::Phase::measure("example request", || example_request(run_dir, &summary.tables_key));
        phases.push(phase);
        match made {
            Ok(Some(what)) => {
                outputs.push((format!("Nav2 bag for {what}"), PathBuf::from("example/nav_bag")));
                outputs.push(("its picture".to_owned(), PathBuf::from("example/request.png")));
            }
            Ok(None) => eprintln!("no episode to make an example request from"),
            Err(e) => {
                let _ = std::fs::remove_dir_all(run_dir.join("example")); // nothing half-written is left
                eprintln!("the example request failed (the run itself is complete): {e:#}");
            }
        }
    }
    let mut with_phases = summary.clone();
    with_phases.phases.extend(phases);
    let report = sstg_pipeline::report::write(&with_phases, &outputs)?;
    outputs.push(("report".to_owned(), report.strip_prefix(run_dir).unwrap_or(&report).to_path_buf()));
    Ok(outputs)
}

/// Answers the first episode's request from the run, as a user would with `sstg nav`: a Nav2 bag and a picture.
fn example_request(run_dir: &Path, tables_key: &str) -> Result<Option<String>> {
    let episodes: Vec<EpisodeRow> = read_table(run_dir, None)?;
    let Some(e) = episodes.first() else { return Ok(None) };
    let dir = run_dir.join("example");
    let request = format!("find the {}", e.category.replace('_', " "));
    let what = format!("\"{request}\" in {} (episode {})", e.scene_id, e.episode_key);
    if std::fs::read_to_string(dir.join(run::TABLES_KEY)).is_ok_and(|k| k.trim() == tables_key) {
        return Ok(Some(what));
    }
    if dir.exists() {
        std::fs::remove_dir_all(&dir).with_context(|| format!("removing {}", dir.display()))?;
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let args = super::nav::NavArgs {
        run: run_dir.to_path_buf(),
        scene: e.scene_id.clone(),
        start: format!("{},{},{},{}", e.start_x_m, e.start_y_m, e.start_z_m, e.start_yaw_rad),
        request: request.clone(),
        policy: super::nav::PolicyName::FusionAware,
        k: 3,
        separation: 2.0,
        bag: Some(dir.join("nav_bag")),
        render: Some(dir.join("request.png")),
        nav: None,
        synonyms: None,
    };
    super::nav::nav(&args)?;
    sstg_core::fsx::write_atomic(&dir.join(run::TABLES_KEY), tables_key.as_bytes())?;
    Ok(Some(what))
}

fn print_summary(summary: &Summary, outputs: &[(String, PathBuf)]) {
    let ran = summary.stages.iter().filter(|s| s.status == Status::Ran).count();
    println!(
        "\n{} stages: {ran} ran, {} from the cache, in {:.1} s",
        summary.stages.len(),
        summary.stages.len() - ran,
        summary.seconds
    );
    println!("{:<28} {:<7} {:>9}  rows written", "stage", "status", "seconds");
    for s in &summary.stages {
        let status = if s.status == Status::Ran { "ran" } else { "cached" };
        let secs = if s.status == Status::Ran { s.seconds } else { s.built_seconds };
        let rows = run::rows_line(&s.report);
        println!("{:<28} {status:<7} {secs:>9.2}  {}", s.id, rows.trim_start_matches("; rows: "));
    }
    println!("\nrun: {}", summary.run.display());
    for (label, path) in outputs {
        println!("  {label}: {}", summary.run.join(path).display());
    }
}

pub fn demo(args: &DemoArgs) -> Result<ExitCode> {
    let started = Instant::now();
    let mut p = Pipeline::parse(PAPER_TOML)?;
    p.name = "demo".into();
    let settings = vec![format!("world.preset={}", args.preset)];
    apply_settings(&mut p, &settings)?;
    if args.out.exists() && !args.out.join(run::RUN_LOCK).is_file() && args.out.read_dir()?.next().is_some() {
        bail!("{} exists and is not a run directory; give another --out", args.out.display());
    }
    eprintln!(
        "sstg demo: the embedded world ({}), surveyed into ROS 2 bags, mapped, queried, verified and scored as in the \
         paper (pipelines/paper.toml); cache {}",
        args.preset,
        args.cache.display()
    );
    let opts = Options { cache: args.cache.clone(), out: args.out.clone(), settings, progress: !args.quiet };
    let (summary, outputs) = run::run_then(&p, &opts, |s| finish(s, true))?;
    let outputs = outputs?;
    print_summary(&summary, &outputs);
    for t in ["table4_ablation", "table6_topk"] {
        if let Some(text) = sstg_pipeline::report::table_md(&summary.run, t) {
            println!("\n{}", text.trim_end());
        }
    }
    if let Ok(m) = sstg_pipeline::perception::Perception::measure(&summary.run) {
        println!("\nEach component's effect on the main lane (paired by episode, exact McNemar):");
        let mut unresolved = false;
        for (name, a, b) in sstg_pipeline::perception::EFFECTS {
            if let Some((g, l, pv)) = m.paired(a, b) {
                let p = if pv < 1e-3 { format!("{pv:.1e}") } else { format!("{pv:.3}") };
                println!("  {name}: {g} gains, {l} losses, p = {p}");
                unresolved |= pv >= 0.05;
            }
        }
        if unresolved && args.preset == "minival" {
            println!(
                "  minival's 30 episodes are too few to resolve an effect this size (p ≥ 0.05 above); \
                 `sstg demo --preset full` runs the 1,000-episode split and resolves them."
            );
        }
    }
    println!(
        "\ndemo done in {secs:.1} s. Next: sstg tables --run {run}, sstg sql --run {run}, or open {run}/report.md",
        secs = started.elapsed().as_secs_f64(),
        run = summary.run.display()
    );
    println!(
        "Map maintenance (the house changed, re-surveyed in part, the map updated over time; Table M1): \
         sstg run pipelines/maintenance.toml (--set world.preset=minival for a one-minute run)"
    );
    Ok(ExitCode::SUCCESS)
}
