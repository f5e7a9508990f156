//! `sstg run PIPELINE.toml` and `sstg demo`: a whole pipeline through the stage cache, then the run's tables,
//! figures, the example Nav2 bag (the `example` stage) and `report.md`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Result, bail};
use clap::Args;
use sstg_figures::example;
use sstg_pipeline::run::{self, Options, Status, Summary};
use sstg_pipeline::spec::Pipeline;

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
    let (summary, outputs) = run::run_then(&p, &opts, finish)?;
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

/// The report; returns the outputs worth a link.
fn finish(summary: &Summary) -> Result<Vec<(String, PathBuf)>> {
    use sstg_stage_api::paths;
    let run_dir = &summary.run;
    let mut outputs = Vec::new();
    // The figures and the example request are stages of the pipeline, drawn into the run with its tables.
    if run_dir.join(paths::FIGURES).is_dir() {
        outputs.push(("figures (PNG and SVG)".to_owned(), PathBuf::from(paths::FIGURES)));
    }
    let example = Path::new(paths::EXAMPLE);
    if run_dir.join(example).join(example::BAG).is_dir() {
        let what = summary
            .stages
            .iter()
            .find(|s| s.id == paths::EXAMPLE)
            .and_then(|s| s.report.get(example::REQUEST)?.as_str())
            .unwrap_or("the example request");
        outputs.push((format!("Nav2 bag for {what}"), example.join(example::BAG)));
        outputs.push(("its picture".to_owned(), example.join(format!("{}.png", example::PICTURE))));
    }
    let report = sstg_pipeline::report::write(summary, &outputs)?;
    outputs.push(("report".to_owned(), report.strip_prefix(run_dir).unwrap_or(&report).to_path_buf()));
    Ok(outputs)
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
    p.outputs.example = true;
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
    let (summary, outputs) = run::run_then(&p, &opts, finish)?;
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
