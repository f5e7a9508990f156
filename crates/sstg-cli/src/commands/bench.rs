//! `sstg bench`: timings of the method's stages, as medians over repetitions.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Subcommand;
use sstg_stages::navspace::{NavSource, NavSpace};

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Every mapping stage on the embedded world, as a pipeline runs them (through the registry, each writing
    /// its tables; the navmeshes built once and shared): navmesh, topology, ingest, detect with the sim backend,
    /// ground, fuse. REPEAT times in process; prints the median of each and each stage's report.
    Mapping {
        /// The world (`sstg world generate`).
        #[arg(long)]
        world: PathBuf,
        /// Its captures (`sstg world survey`).
        #[arg(long)]
        capture: PathBuf,
        /// Repetitions.
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        /// Fusion's min_support (2 is the full run's, 1 the minival controls').
        #[arg(long, default_value_t = 2)]
        min_support: u32,
    },
    /// The planning lane as a pipeline runs it (through the registry): corner graphs, fuse, plan (every paper
    /// variant), verify (sim, the default variants and rules), evaluate and the studies, on a run whose mapping
    /// tables and episodes exist (read from links, never changed); REPEAT times, medians.
    Planning {
        /// A run directory with nodes, edges, detections, candidates, clusters, episodes and goals.
        #[arg(long)]
        run: PathBuf,
        /// The world (navigable space and the simulated verifier).
        #[arg(long)]
        world: PathBuf,
        /// Repetitions.
        #[arg(long, default_value_t = 3)]
        repeat: usize,
    },
    /// Perception against the paper: runs the main lane of PRESET (pipelines/minival.toml or full.toml, through
    /// the stage cache, studies off) with the simulated detector and verifier PROFILE and camera FOV, then prints
    /// the detection-level statistics the world is checked against (Table S4: items per request, valid-depth
    /// fraction, fused/valid ratio) beside the paper's row, SR per category (Table S6), SR per variant and the
    /// grounding, fusion and recovery gains with exact McNemar p. `--run DIR` measures an existing run instead.
    ///
    /// `--sensitivity` varies each free knob of the simulated detector and verifier (`detect.tuning.*` and
    /// `verify.tuning.*`, the same in both) by each of FACTORS, one at a time, and prints one table: the Table S4
    /// statistics and the grounding, fusion and recovery gains of every variant beside the baseline's, then which
    /// of those effects hold in every variant and which knobs move them. The runs go to OUT/<knob>-x<factor>
    /// (default data/runs/sensitivity-PRESET-PROFILE-FOV) and share the survey through the stage cache; each is
    /// removed once measured unless --keep-runs (any of them is `sstg bench perception --set
    /// detect.tuning.K=F --set verify.tuning.K=F` again). On full, 27 runs take about 25 minutes on 2 cores.
    Perception {
        /// The world: full (36 scenes, 1,000 episodes) or minival (2 scenes, 30 episodes).
        #[arg(long, default_value = "full", value_parser = ["minival", "full"])]
        preset: String,
        /// Detector and verifier profile: gpt54, mimo or qwen3b.
        #[arg(long, default_value = "gpt54")]
        profile: String,
        /// Camera: 90 (640×360) or 120 (640×640) degrees.
        #[arg(long, default_value_t = 120.0)]
        fov: f64,
        /// More settings for the pipeline (section.key=value), e.g. --set survey.depth_model=ideal.
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        settings: Vec<String>,
        /// The run directory (default: data/runs/perception-PRESET-PROFILE-FOV).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Measure this run instead of running one.
        #[arg(long, conflicts_with_all = ["out", "settings", "sensitivity"])]
        run: Option<PathBuf>,
        /// Vary each free knob by each of --factors, one at a time, and print the sensitivity table.
        #[arg(long)]
        sensitivity: bool,
        /// The factors of the sensitivity study (comma-separated multipliers).
        #[arg(long, value_delimiter = ',', default_value = "0.5,2", requires = "sensitivity")]
        factors: Vec<f64>,
        /// Keep the sensitivity study's run directories.
        #[arg(long, requires = "sensitivity")]
        keep_runs: bool,
        /// The stage cache.
        #[arg(long, env = "SSTG_CACHE", default_value = "data/cache")]
        cache: PathBuf,
    },
    /// What users wait on, in one table beside the targets: the PRESET pipeline through the cache (each stage's
    /// build time and the peak resident memory, from the manifests), re-fusion (the pipeline again after one
    /// `fuse.*` change, to a radius never used, so each call adds one re-fusion to the cache), the survey at the
    /// paper's 640×640 on SAMPLE scenes scaled to all by node count, and long geodesics (≥ 10 m) on a real map.
    /// The fresh-clone build figure is `tests/fresh_clone.sh`'s.
    Speed {
        /// The world: full (36 scenes, 1,000 episodes) or minival (2 scenes, 30 episodes).
        #[arg(long, default_value = "full", value_parser = ["minival", "full"])]
        preset: String,
        /// The stage cache.
        #[arg(long, env = "SSTG_CACHE", default_value = "data/cache")]
        cache: PathBuf,
        /// The run directory (default: data/runs/bench-speed-PRESET).
        #[arg(long)]
        out: Option<PathBuf>,
        /// The map the geodesics are timed on.
        #[arg(long, default_value = "data/maps/willow/willow.yaml")]
        map: PathBuf,
        /// Scenes surveyed at 640×640.
        #[arg(long, default_value_t = 2)]
        sample: usize,
        /// Random pairs for the geodesics (those ≥ 10 m apart along the path are timed).
        #[arg(long, default_value_t = 2000)]
        pairs: usize,
        /// Re-fusions run as processes (`sstg run … --out NEW`, each a new radius): their wall time and fuse's,
        /// median and max.
        #[arg(long, default_value_t = 5)]
        refusions: usize,
        /// Repetitions of fuse, plan and evaluate as processes, and of the NumPy/SciPy reference beside them.
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        /// The Python that runs tests/perf/reference.py (with NumPy, SciPy and polars; default tests/.venv's,
        /// which tests/run.sh makes).
        #[arg(long)]
        python: Option<PathBuf>,
    },
    /// Fuzzes every reader of outside input (MCAP files, CDR messages, map images and YAML, rosbag2
    /// metadata.yaml, compressed colour images, Habitat navmeshes, pipeline files and --set lines, replay JSONL,
    /// detector and verifier answers) with INPUTS inputs each,
    /// mutated from valid seeds (bit flips, boundary-value words, hostile text tokens, cut and repeated spans).
    /// Prints inputs, panics, the slowest input and throughput per target; exits 1 if anything panicked, with
    /// the panicking inputs (and each target's slowest input) written to --crashes.
    Fuzz {
        /// Inputs per target.
        #[arg(long, default_value_t = 1_000_000)]
        inputs: u64,
        /// Only this target (see the list in the output).
        #[arg(long)]
        target: Option<String>,
        /// The generator's seed (the same seed tries the same inputs).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Where panicking inputs, and each target's slowest input, are written.
        #[arg(long, default_value = "data/fuzz-crashes")]
        crashes: PathBuf,
    },
    /// Ingest's peak resident memory on a capture of GB gigabytes: synthesises one in the survey convention
    /// (640×640 noise images zstd cannot shrink, so the bag is as large as its images) in DIR/capture, or reuses
    /// it, then runs the ingest stage as the pipeline does and prints the capture size, the time and the peak.
    CaptureMemory {
        /// Gigabytes of images in the capture.
        #[arg(long, default_value_t = 5.0)]
        gb: f64,
        /// Where the capture and the ingested tables go (the capture is kept for reruns).
        #[arg(long, default_value = "data/bench/capture-memory")]
        dir: PathBuf,
    },
    /// Navigable space against the size of the building: generated office floors (`sstg map generate`) from a
    /// house to a campus, each with its navmesh build, corner graph (or why none), short, long and one-to-many
    /// geodesics (one-to-many stops after 10 s per size), the topology with its derived pool and node cap, and the
    /// peak memory. One Markdown row per size.
    Scale {
        /// Footprints, WIDTHxDEPTH in metres.
        #[arg(long, value_delimiter = ',', default_value = "25x20,45x30,70x50,100x75,150x110,200x150")]
        sizes: Vec<String>,
        /// Pairs per query measurement.
        #[arg(long, default_value_t = 500)]
        pairs: usize,
        /// The floors' seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// `sstg serve` under load, on loopback only: the server in a child process, CLIENTS threads at a time for
    /// SECONDS each (a request, a rejected arrival, a read-back, in a loop), with throughput, p50/p99 latency per
    /// route and the server's memory; then a fault run that kills the server with SIGKILL under load, restarts it on
    /// the same journal and counts the acknowledged operations lost (exit 1 unless 0).
    Serve {
        /// A run directory (the full split's: `sstg run pipelines/full.toml`).
        #[arg(long)]
        run: PathBuf,
        /// Seconds a phase.
        #[arg(long, default_value_t = 30.0)]
        seconds: f64,
        /// Concurrent clients, one phase each (the first is the baseline of the p99 ratios).
        #[arg(long, value_delimiter = ',', default_value = "1,8,32")]
        clients: Vec<usize>,
        /// The server's worker threads.
        #[arg(long, default_value_t = 4)]
        workers: usize,
        /// Seconds of the fault run (the kill comes half way).
        #[arg(long, default_value_t = 10.0)]
        fault_seconds: f64,
    },
}

fn fuzz(inputs: u64, only: Option<&str>, seed: u64, crashes: &std::path::Path) -> Result<ExitCode> {
    use sstg_pipeline::fuzz::{self, TARGETS};
    let targets: Vec<&fuzz::Target> = match only {
        None => TARGETS.iter().collect(),
        Some(name) => vec![fuzz::target(name).with_context(|| {
            let names: Vec<&str> = TARGETS.iter().map(|t| t.name).collect();
            format!("no fuzz target {name:?}; the targets are {}", names.join(", "))
        })?],
    };
    println!("{:<16} {:>10} {:>7} {:>12} {:>11}  reads", "target", "inputs", "panics", "slowest (ms)", "inputs/s");
    let mut panics = 0;
    for t in targets {
        let tty = std::io::IsTerminal::is_terminal(&std::io::stderr());
        let out = fuzz::fuzz(t, inputs, seed, |n| {
            if tty {
                eprint!("\r{:<16} {n:>10}", t.name);
            }
        });
        if tty {
            eprint!("\r{:<40}\r", "");
        }
        println!(
            "{:<16} {:>10} {:>7} {:>12.2} {:>11.0}  {}",
            t.name,
            out.inputs,
            out.panics,
            out.slowest_s * 1e3,
            out.inputs as f64 / out.seconds.max(1e-9),
            t.about
        );
        for (i, c) in out.crashes.iter().enumerate() {
            std::fs::create_dir_all(crashes).with_context(|| format!("creating {}", crashes.display()))?;
            let file = crashes.join(format!("{}-{i}.bin", t.name));
            sstg_core::fsx::write_atomic(&file, &c.input).with_context(|| format!("writing {}", file.display()))?;
            println!("  panic: {} (input in {})", c.message, file.display());
        }
        std::fs::create_dir_all(crashes).with_context(|| format!("creating {}", crashes.display()))?;
        let slowest = crashes.join(format!("{}-slowest.bin", t.name));
        sstg_core::fsx::write_atomic(&slowest, &out.slowest)
            .with_context(|| format!("writing {}", slowest.display()))?;
        panics += out.panics;
    }
    Ok(if panics == 0 { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

/// The pipelines `sstg bench perception` runs, embedded so the binary works from any directory.
const MINIVAL_TOML: &str = include_str!("../../../../pipelines/minival.toml");
const FULL_TOML: &str = include_str!("../../../../pipelines/full.toml");

/// Runs the main lane of `preset` with `profile` at `fov`, `settings` on top, into `out`, through `cache`.
fn perception_run(
    preset: &str,
    profile: &str,
    fov: f64,
    settings: &[String],
    name: String,
    out: Option<&std::path::Path>,
    cache: &std::path::Path,
) -> Result<PathBuf> {
    sstg_world::detector::Profile::parse_or_explain(profile, "--profile").map_err(anyhow::Error::msg)?;
    let mut p = sstg_pipeline::spec::Pipeline::parse(if preset == "full" { FULL_TOML } else { MINIVAL_TOML })?;
    p.name = name;
    let mut all = vec![
        format!("detect.profile={profile}"),
        format!("verify.profile={profile}"),
        format!("survey.fov_deg={fov}"),
        "evaluate.studies=false".to_owned(),
    ];
    all.extend(settings.iter().cloned());
    for s in &all {
        p.set(s)?;
    }
    let out = out.map_or_else(|| std::path::Path::new("data/runs").join(&p.name), std::path::Path::to_path_buf);
    let opts = sstg_pipeline::run::Options { cache: cache.to_path_buf(), out, settings: all, progress: true };
    let summary = sstg_pipeline::run::run(&p, &opts)?;
    eprintln!("{} ({:.1} s)", summary.run.display(), summary.seconds);
    Ok(summary.run)
}

/// How the sensitivity study runs.
struct Sensitivity<'a> {
    factors: &'a [f64],
    keep_runs: bool,
}

/// `sstg bench perception --sensitivity`: the baseline, then every free knob times every factor, one at a time.
fn perception_sensitivity(
    preset: &str,
    profile: &str,
    fov: f64,
    settings: &[String],
    out: Option<&std::path::Path>,
    cache: &std::path::Path,
    study: &Sensitivity<'_>,
) -> Result<ExitCode> {
    use sstg_pipeline::perception::{Perception, sensitivity_markdown};
    use sstg_world::detector::Tuning;
    if let Some(bad) = study.factors.iter().find(|f| !(f.is_finite() && **f > 0.0)) {
        anyhow::bail!("--factors: {bad} is not a positive multiplier (1 = the profile's value)");
    }
    let name = format!("sensitivity-{preset}-{profile}-{fov}");
    let root = out.map_or_else(|| std::path::Path::new("data/runs").join(&name), std::path::Path::to_path_buf);
    let measure = |label: &str, extra: &[String]| -> Result<Perception> {
        let dir = root.join(label);
        let mut all = settings.to_vec();
        all.extend(extra.iter().cloned());
        let run = perception_run(preset, profile, fov, &all, format!("{name}-{label}"), Some(&dir), cache)?;
        let measured = Perception::measure(&run).with_context(|| format!("reading {}", run.display()))?;
        if !study.keep_runs {
            std::fs::remove_dir_all(&run).with_context(|| format!("removing {}", run.display()))?;
        }
        Ok(measured)
    };
    let knobs = Tuning::default().values().map(|(name, _)| name);
    let total = 1 + knobs.len() * study.factors.len();
    eprintln!("sensitivity: {total} runs of {preset} ({profile}, {fov}°)");
    let baseline = measure("baseline", &[])?;
    let mut variants = Vec::new();
    for knob in knobs {
        for factor in study.factors {
            eprintln!("sensitivity: {knob} ×{factor} ({} of {total})", variants.len() + 2);
            let set = [format!("detect.tuning.{knob}={factor}"), format!("verify.tuning.{knob}={factor}")];
            variants.push((knob.to_owned(), *factor, measure(&format!("{knob}-x{factor}"), &set)?));
        }
    }
    println!(
        "Sensitivity of the simulated `{profile}` on {preset} at {fov}°: each free knob times {} one at a time \
         (paired runs: the per-instance draws are the same in every run).\n",
        study.factors.iter().map(|f| format!("{f}")).collect::<Vec<_>>().join(" and ")
    );
    print!("{}", sensitivity_markdown(&baseline, &variants));
    Ok(ExitCode::SUCCESS)
}

fn perception(
    preset: &str,
    profile: &str,
    fov: f64,
    settings: &[String],
    out: Option<&std::path::Path>,
    existing: Option<&std::path::Path>,
    cache: &std::path::Path,
) -> Result<ExitCode> {
    use sstg_pipeline::perception::Perception;
    let run_dir = if let Some(dir) = existing {
        dir.to_path_buf()
    } else {
        perception_run(preset, profile, fov, settings, format!("perception-{preset}-{profile}-{fov}"), out, cache)?
    };
    let measured = Perception::measure(&run_dir).with_context(|| format!("reading {}", run_dir.display()))?;
    let paper = Perception::paper_row_of_run(&run_dir);
    if paper.is_none() {
        println!("(the paper has no Table S4 row for this profile, camera and split; ours alone)\n");
    }
    print!("{}", measured.markdown(paper));
    Ok(ExitCode::SUCCESS)
}

/// `sstg bench speed`'s process timings: how many re-fusions and repetitions, and the reference's Python.
struct Processes {
    refusions: usize,
    repeat: usize,
    python: Option<PathBuf>,
}

/// `sstg bench speed`: the figures users wait on, measured now, in one table beside their targets.
///
/// The pipeline of `preset` runs through the cache first (cold when the cache is empty); its stages' build times
/// and peak memory come from their manifests. Then one `fuse.*` parameter is changed to a value never used before
/// and the pipeline runs again (re-fusion: fuse and what depends on it), then once more asking for its tables in
/// Markdown alone (the tables stage with every query's result kept); another new value into a new run directory,
/// with what that directory holds of its own; re-fusions as processes, and fuse, plan and evaluate as processes
/// beside the NumPy/SciPy reference (`bench_processes`); a few scenes are surveyed at the paper's 640×640 into a
/// temporary directory and the time scaled to every scene by node count; and long geodesics are timed on a real
/// SLAM map.
fn speed(
    preset: &str,
    cache: &Path,
    out: Option<&Path>,
    map: &Path,
    (sample, pairs): (usize, usize),
    processes: &Processes,
) -> Result<ExitCode> {
    use sstg_pipeline::run::{Options, Status, run};
    let mut p = sstg_pipeline::spec::Pipeline::parse(if preset == "full" { FULL_TOML } else { MINIVAL_TOML })?;
    p.name = format!("bench-speed-{preset}");
    let out = out.map_or_else(|| Path::new("data/runs").join(&p.name), Path::to_path_buf);
    let opts = Options { cache: cache.to_path_buf(), out: out.clone(), settings: vec![], progress: true };
    eprintln!("1/5 the {preset} pipeline, through the cache {}", cache.display());
    let first = run(&p, &opts)?;
    let built: f64 = first.stages.iter().map(|s| s.built_seconds).sum();
    let peak = first.stages.iter().filter_map(|s| s.built_peak_bytes).max().unwrap_or(0);
    let peak_stage = first.stages.iter().max_by_key(|s| s.built_peak_bytes.unwrap_or(0)).map_or("", |s| s.id.as_str());
    let stage = |id: &str| first.stages.iter().find(|s| s.id == id);
    let survey_s = stage("survey").map_or(f64::NAN, |s| s.built_seconds);
    let nodes_total = stage("topology").and_then(|s| s.report.get("rows.nodes")).and_then(serde_json::Value::as_u64);

    eprintln!("2/5 re-fusion: fuse.cluster_radius_m changed; then its tables in Markdown alone");
    // A radius no run has used (to the microsecond of the clock), so fuse and what depends on it really run.
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.subsec_nanos());
    let radius = format!("fuse.cluster_radius_m={:.6}", 1.5 + f64::from(nanos % 999_983 + 1) * 1e-8);
    let mut changed = p.clone();
    changed.set(&radius)?;
    let second = run(&changed, &Options { settings: vec![radius.clone()], progress: false, ..opts.clone() })?;
    let split = |summary: &sstg_pipeline::run::Summary| -> String {
        let parts: Vec<String> = summary
            .stages
            .iter()
            .filter(|s| s.status == Status::Ran)
            .map(|s| match s.report.get(sstg_stage_api::PHASES).and_then(serde_json::Value::as_str) {
                Some(phases) => format!("{} {:.2} ({phases})", s.id, s.seconds),
                None => format!("{} {:.2}", s.id, s.seconds),
            })
            .chain(summary.phases.iter().map(|ph| format!("{} {:.2}", ph.name, ph.seconds)))
            .collect();
        parts.join(", ")
    };
    let (fresh, own, shared) = refuse_into_new_dir(&p, &out, &opts, nanos)?;
    // The re-fused run's tables in Markdown alone: the tables stage runs (a new key) and, every query's result
    // being kept from the re-fusion, runs no query.
    let mut markdown = changed.clone();
    let only_md = "outputs.tables=[\"md\"]";
    markdown.set(only_md)?;
    let third =
        run(&markdown, &Options { settings: vec![radius.clone(), only_md.to_owned()], progress: false, ..opts })?;
    let tables = third.stages.iter().find(|s| s.id == "tables");
    let queries = |k: &str| tables.and_then(|s| s.report.get(k)).and_then(serde_json::Value::as_u64).unwrap_or(0);
    let formats_s = tables.map_or(f64::NAN, |s| s.seconds);
    let (queries_run, queries_kept) = (queries("queries_run"), queries("queries_kept"));

    eprintln!("3/5 re-fusions and fuse, plan and evaluate as processes, beside the NumPy/SciPy reference");
    let toml = if preset == "full" { FULL_TOML } else { MINIVAL_TOML };
    let refusions = super::bench_processes::refusions(toml, cache, &out, processes.refusions, nanos)?;
    let versus = super::bench_processes::versus(&fresh.run, cache, processes.python.as_deref(), processes.repeat)?;

    eprintln!("4/5 the survey at 640×640 on {sample} scene(s)");
    let world_dir = first.run.join("world");
    let world = sstg_world::world::World::open(&world_dir)?;
    let tmp = tempdir()?;
    let (mut sampled_nodes, mut sampled_s) = (0usize, 0.0);
    for (i, id) in world.manifest.scenes.iter().take(sample.max(1)).enumerate() {
        let house = world.house(id)?;
        let params = sstg_world::survey::SurveyParams {
            hfov_deg: 120.0,
            scale: 1.0,
            depth_32fc1: false,
            scene_index: i as u64,
            depth_model: sstg_world::depth::DepthModel::D435,
            ..Default::default()
        };
        let t = Instant::now();
        let report = sstg_world::survey::survey(&house, &tmp.join(id), &params)?;
        sampled_s += t.elapsed().as_secs_f64();
        sampled_nodes += report.nodes;
        std::fs::remove_dir_all(tmp.join(id)).with_context(|| format!("removing {}", tmp.join(id).display()))?;
    }
    let _ = std::fs::remove_dir_all(&tmp);
    let survey_640 = nodes_total.map_or(f64::NAN, |n| sampled_s * n as f64 / sampled_nodes.max(1) as f64);

    eprintln!("5/5 long geodesics on {}", map.display());
    let geodesic = if map.exists() {
        let (mesh, _) = sstg_nav::build::load(map, &sstg_nav::build::raster::RasterParams::default())?;
        let _ = mesh.corner_graph();
        let pool = mesh.sample(2 * pairs.max(1), 1, true);
        let mut times = Vec::new();
        for w in pool.chunks_exact(2) {
            let t = Instant::now();
            let d = mesh.geodesic_between(&w[0], &w[1]);
            let us = t.elapsed().as_secs_f64() * 1e6;
            if d.is_some_and(|d| d >= 10.0) {
                times.push(us);
            }
        }
        Some((median(times.clone()), times.len()))
    } else {
        None
    };

    let mib = |b: u64| b as f64 / (1024.0 * 1024.0);
    println!("| measure | now | target |");
    println!("|---|---:|---|");
    println!("| {preset}: every stage, built once (sum of build times) | {built:.1} s | – |");
    println!("| {preset}: peak resident memory (stage {peak_stage}) | {:.0} MiB | ≤ 2,048 MiB |", mib(peak));
    println!("| {preset}: survey at the pipeline's resolution | {survey_s:.1} s | ≤ 20 s (full, 160×160) |");
    println!(
        "| {preset}: survey at 640×640 ({} of {} nodes surveyed in {sampled_s:.1} s, scaled by nodes) | {survey_640:.0} s | ≤ 300 s (full) |",
        sampled_nodes,
        nodes_total.unwrap_or(0)
    );
    println!("| {preset}: re-fusion after {radius}, pipeline | {:.2} s | < 2 s (full) |", second.seconds);
    println!("| … of which | {} | – |", split(&second));
    println!("| {preset}: the same into a new run directory, pipeline | {:.2} s | < 2 s (full) |", fresh.seconds);
    println!("| … of which | {} | – |", split(&fresh));
    println!(
        "| … its run directory: files of its own, files shared with other runs | {:.1} MB, {:.1} MB | < 50 MB of its own |",
        own as f64 / 1e6,
        shared as f64 / 1e6
    );
    println!(
        "| {preset}: those tables in Markdown alone (the tables stage; queries run of {}) | {formats_s:.2} s ({queries_run} run) | – |",
        queries_run + queries_kept
    );
    process_rows(preset, &refusions, &versus);
    match geodesic {
        Some((us, n)) => {
            println!("| long geodesic (≥ 10 m, {n} pairs) on {}, median | {us:.1} µs | ≤ 100 µs |", map.display());
        }
        None => println!("| long geodesic | {} not found | ≤ 100 µs |", map.display()),
    }
    println!("| a fresh clone's two README commands | tests/fresh_clone.sh (docs/measurements.md) | ≤ 12 min |");
    Ok(ExitCode::SUCCESS)
}

/// The rows of the process timings: re-fusions as processes, and fuse + plan + evaluate against the reference.
fn process_rows(preset: &str, r: &super::bench_processes::Refusions, v: &super::bench_processes::Versus) {
    let max = |v: &[f64]| v.iter().copied().fold(f64::NAN, f64::max);
    println!(
        "| {preset}: re-fusion into a new run directory, the whole `sstg run` process (new clusters, so every stage after fuse ran; median, max of {}) | {:.2} s, {:.2} s | < 2 s (full) |",
        r.wall.len(),
        median(r.wall.clone()),
        max(&r.wall)
    );
    println!(
        "| … fuse in those re-fusions (median, max of {}) | {:.2} s, {:.2} s | < 0.4 s |",
        r.fuse.len(),
        median(r.fuse.clone()),
        max(&r.fuse)
    );
    let stage = |i: usize| median(v.sstg.iter().map(|t| t[i]).collect());
    let total = median(v.sstg.iter().map(|t| t.iter().sum()).collect());
    println!(
        "| {preset}: fuse + plan + evaluate as processes (`sstg stage`, every variant; median of {}) | {total:.2} s (fuse {:.2}, plan {:.2}, evaluate {:.2}) | – |",
        v.sstg.len(),
        stage(0),
        stage(1),
        stage(2)
    );
    match &v.reference {
        Ok(walls) => {
            let reference = median(walls.clone());
            println!(
                "| … the NumPy/SciPy reference on the same tables (tests/perf/reference.py, 16-connected grid geodesics; median of {}) | {reference:.1} s ({}) | – |",
                walls.len(),
                v.reference_phases
            );
            println!(
                "| … its clusters: sstg's, the reference's, the same members in both | {}, {}, {} | – |",
                v.clusters.0, v.clusters.1, v.clusters.2
            );
            println!("| … sstg's speed-up over the reference | {:.1}× | ≥ 50× |", reference / total);
        }
        Err(why) => println!("| … the NumPy/SciPy reference | not measured: {why} | ≥ 50× |"),
    }
}

/// A re-fusion (a `fuse.cluster_radius_m` never used, from `nanos`) into a new run directory beside `out`: the
/// run, and the bytes of the directory's own files and of those it shares with other runs (the entries' shared
/// run copies).
fn refuse_into_new_dir(
    p: &sstg_pipeline::spec::Pipeline,
    out: &Path,
    opts: &sstg_pipeline::run::Options,
    nanos: u32,
) -> Result<(sstg_pipeline::run::Summary, u64, u64)> {
    let fresh_out = out.with_file_name(format!("{}-new-dir", p.name));
    if fresh_out.join(sstg_pipeline::run::RUN_LOCK).is_file() {
        std::fs::remove_dir_all(&fresh_out).with_context(|| format!("removing {}", fresh_out.display()))?;
    }
    // Anywhere in [1.2, 1.7) m: far enough from every earlier value that the clusters, and so plan, verify and
    // evaluate, change too (a radius a micrometre off gives the same clusters, and the cache serves the rest).
    let radius = format!("fuse.cluster_radius_m={:.6}", 1.2 + f64::from(nanos % 999_983) * 5e-7);
    let mut into_new = p.clone();
    into_new.set(&radius)?;
    let fresh = sstg_pipeline::run::run(
        &into_new,
        &sstg_pipeline::run::Options {
            out: fresh_out.clone(),
            settings: vec![radius],
            progress: false,
            ..opts.clone()
        },
    )?;
    let (own, shared) = disk_use(&fresh_out);
    Ok((fresh, own, shared))
}

/// Bytes of the files under `dir` that no other directory links (one hard link), and of those that are shared.
fn disk_use(dir: &Path) -> (u64, u64) {
    #[cfg(unix)]
    use std::os::unix::fs::MetadataExt as _;
    let (mut own, mut shared) = (0, 0);
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let Ok(meta) = e.metadata() else { continue };
            if meta.is_dir() {
                stack.push(e.path());
                continue;
            }
            #[cfg(unix)]
            let linked = meta.nlink() > 1;
            #[cfg(not(unix))]
            let linked = false;
            if linked { shared += meta.len() } else { own += meta.len() }
        }
    }
    (own, shared)
}

pub fn run(cmd: &BenchCommand) -> Result<ExitCode> {
    match cmd {
        BenchCommand::Mapping { world, capture, repeat, min_support } => mapping(world, capture, *repeat, *min_support),
        BenchCommand::Planning { run, world, repeat } => planning(run, world, *repeat),
        BenchCommand::Perception {
            preset,
            profile,
            fov,
            settings,
            out,
            run,
            cache,
            sensitivity,
            factors,
            keep_runs,
        } => {
            if *sensitivity {
                let study = Sensitivity { factors, keep_runs: *keep_runs };
                perception_sensitivity(preset, profile, *fov, settings, out.as_deref(), cache, &study)
            } else {
                perception(preset, profile, *fov, settings, out.as_deref(), run.as_deref(), cache)
            }
        }
        BenchCommand::Speed { preset, cache, out, map, sample, pairs, refusions, repeat, python } => {
            let python = python.clone().or_else(|| {
                let venv = PathBuf::from("tests/.venv/bin/python");
                venv.is_file().then_some(venv)
            });
            let processes = Processes { refusions: *refusions, repeat: *repeat, python };
            speed(preset, cache, out.as_deref(), map, (*sample, *pairs), &processes)
        }
        BenchCommand::Fuzz { inputs, target, seed, crashes } => fuzz(*inputs, target.as_deref(), *seed, crashes),
        BenchCommand::CaptureMemory { gb, dir } => super::bench_memory::run(*gb, dir),
        BenchCommand::Scale { sizes, pairs, seed } => super::bench_scale::run(sizes, *pairs, *seed),
        BenchCommand::Serve { run, seconds, clients, workers, fault_seconds } => {
            super::bench_serve::run(run, *seconds, clients, *workers, *fault_seconds)
        }
    }
}

/// Runs the registry's stage `name` (its defaults with `settings`) on `given`, writing into `out`, and returns its
/// report and the seconds it took: what a pipeline's runner does for that stage.
fn timed_stage(
    name: &str,
    settings: &[(&str, &str)],
    given: &crate::commands::stage::Given,
    out: &Path,
) -> Result<(sstg_stage_api::Report, f64)> {
    let stage = sstg_pipeline::stages::get(name)?;
    let settings: Vec<(String, String)> = settings.iter().map(|(k, v)| ((*k).to_owned(), (*v).to_owned())).collect();
    let params = stage.configure(None, &settings)?;
    let t = Instant::now();
    let report = crate::commands::stage::execute(stage, &params, given, out, std::collections::BTreeMap::new())
        .with_context(|| format!("stage {name}"))?;
    Ok((report, t.elapsed().as_secs_f64()))
}

/// A stage's report in one line: its summary (which names the stage), then its figures.
fn report_line(r: &sstg_stage_api::Report) -> String {
    let figures: Vec<String> = r.figures.iter().map(|(k, v)| format!("{k} {v}")).collect();
    format!("{}{}{}", r.summary, if figures.is_empty() { "" } else { "; " }, figures.join(", "))
}

fn planning(run: &std::path::Path, world: &std::path::Path, repeat: usize) -> Result<ExitCode> {
    let repeat = repeat.max(1);
    // The stages of the pipeline's planning lane, through the registry, on a scratch directory holding links to the
    // run's tables (each stage then reads what the one before it wrote, as in a pipeline).
    let stages: [(&str, &[(&str, &str)]); 5] =
        [("fuse", &[]), ("plan", &[]), ("verify", &[]), ("evaluate", &[("studies", "false")]), ("studies", &[])];
    let names = ["corner graphs", "fuse", "plan", "verify", "evaluate", "studies"];
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    let mut summary = Vec::new();
    let scratch = tempfile::Builder::new().prefix("sstg-bench-").tempdir().context("creating a scratch directory")?;
    for rep in 0..repeat {
        let dir = scratch.path().join(format!("rep{rep}"));
        for entry in std::fs::read_dir(run).with_context(|| format!("listing {}", run.display()))? {
            let entry = entry?;
            if entry.path().is_dir() && !entry.file_name().to_string_lossy().starts_with('.') {
                sstg_core::fsx::link_tree(&entry.path(), &dir.join(entry.file_name()))?;
            }
        }
        let space = std::sync::Arc::new(NavSpace::new(NavSource::World(world.to_path_buf())));
        let mut meshes = Vec::new();
        for (s, _) in sstg_stages::world_scenes(world)? {
            meshes.push(space.mesh(&s)?);
        }
        let t = Instant::now();
        for m in &meshes {
            m.corner_graph();
        }
        times[0].push(t.elapsed().as_secs_f64());
        let given = crate::commands::stage::Given {
            input: dir.clone(),
            world: Some(world.to_path_buf()),
            space: Some(space.clone()),
            ..Default::default()
        };
        let mut lines = vec![format!(
            "corner graphs: {} nodes, {} edges over {} scenes",
            meshes.iter().filter_map(|m| m.corner_graph()).map(sstg_nav::CornerGraph::nodes).sum::<usize>(),
            meshes.iter().filter_map(|m| m.corner_graph()).map(sstg_nav::CornerGraph::edges).sum::<usize>(),
            meshes.len()
        )];
        for (i, (name, settings)) in stages.iter().enumerate() {
            let (report, seconds) = timed_stage(name, settings, &given, &dir)?;
            times[i + 1].push(seconds);
            lines.push(report_line(&report));
        }
        std::fs::remove_dir_all(&dir).ok();
        eprintln!("repetition {}/{repeat} done", rep + 1);
        if rep == 0 {
            summary = lines;
        }
    }
    for line in &summary {
        println!("{line}");
    }
    println!("stage          median s   (of {repeat}, {} threads)", rayon::current_num_threads());
    for (name, t) in names.iter().zip(times) {
        println!("{name:<14} {:>8.3}", median(t));
    }
    Ok(ExitCode::SUCCESS)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn mapping(world: &std::path::Path, capture: &std::path::Path, repeat: usize, min_support: u32) -> Result<ExitCode> {
    let repeat = repeat.max(1);
    let scenes = sstg_stages::world_scenes(world)?;
    for (s, _) in &scenes {
        let p = capture.join(s);
        if !p.exists() {
            anyhow::bail!(
                "{} is missing: survey the world first (sstg world survey --world {} --out {})",
                p.display(),
                world.display(),
                capture.display()
            );
        }
    }
    // The pipeline's mapping lane, stage by stage through the registry (each reads the tables of the ones before
    // it and writes its own, as in a pipeline), sharing one navigable space as the pipeline's runner does.
    let min_support = min_support.to_string();
    let stages: [(&str, Vec<(&str, &str)>); 5] = [
        ("topology", vec![]),
        ("ingest", vec![]),
        ("detect", vec![]),
        ("ground", vec![]),
        ("fuse", vec![("min_support", min_support.as_str())]),
    ];
    let names = ["navmesh", "topology", "ingest", "detect", "ground", "fuse"];
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    let mut summary = Vec::new();
    let scratch = tempfile::Builder::new().prefix("sstg-bench-").tempdir().context("creating a scratch directory")?;
    for rep in 0..repeat {
        let t = Instant::now();
        let space = std::sync::Arc::new(NavSpace::new(NavSource::World(world.to_path_buf())));
        for (s, _) in &scenes {
            space.mesh(s)?;
        }
        times[0].push(t.elapsed().as_secs_f64());
        let dir = scratch.path().join(format!("rep{rep}"));
        let given = crate::commands::stage::Given {
            input: dir.clone(),
            world: Some(world.to_path_buf()),
            capture: Some(capture.to_path_buf()),
            space: Some(space.clone()),
            ..Default::default()
        };
        let mut lines = vec![format!("scenes {}", scenes.len())];
        for (i, (name, settings)) in stages.iter().enumerate() {
            let (report, seconds) = timed_stage(name, settings, &given, &dir)?;
            times[i + 1].push(seconds);
            lines.push(report_line(&report));
        }
        std::fs::remove_dir_all(&dir).ok();
        eprintln!("repetition {}/{repeat} done", rep + 1);
        if rep == 0 {
            summary = lines;
        }
    }
    for line in &summary {
        println!("{line}");
    }
    println!("stage          median s   (of {repeat}, {} threads)", rayon::current_num_threads());
    let mut total = 0.0;
    for (name, t) in names.iter().zip(times) {
        let m = median(t);
        total += m;
        println!("{name:<14} {m:>8.3}");
    }
    println!("{:<14} {total:>8.3}", "total");
    Ok(ExitCode::SUCCESS)
}

fn tempdir() -> Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("sstg-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}
