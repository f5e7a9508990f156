//! `sstg stage NAME`: one mapping stage alone, reading and writing the tables of DESIGN.md.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use sstg_stages::navspace::{NavSource, NavSpace};
use sstg_stages::{detect, fuse, ground, ingest, params, plan, topology, verify};
use sstg_tables::io::{read_table, write_table};

/// The stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum StageName {
    /// Navmesh → nodes, edges (farthest-point cover, r = 0.8 m, 8 neighbours, 2.4 m / 3.84 m).
    Topology,
    /// Survey capture → scenes, nodes, views, frames.
    Ingest,
    /// Views → responses, detections (backend sim or replay; parser bbox-norm-or-1000-v2).
    Detect,
    /// Detections → candidates (H^R): depth, back-projection, standoff 0.8 m, snap, reachability.
    Ground,
    /// Candidates → clusters, cluster_members (H^F): r_o 1.2 m, r_h 1.0 m, r_g 3.0 m, support 2 or 0.92.
    Fuse,
    /// Evaluator lane: a world's ObjectNav content → episodes (start, category, ℓ) and goals.
    Episodes,
    /// Episodes + maps → visits, variants: every policy of the paper (camera-node, raw, fused, Top-K, fusion-aware).
    Plan,
    /// Visits → verdicts: arrival verification (sim or replay) under strict_dual_geometry, rgbd_only, visible_depth.
    Verify,
    /// Evaluator lane: visits, verdicts, goals → outcomes (SR, SPL, DTG per k; both protocols) and the studies.
    Evaluate,
}

#[derive(Debug, Args)]
pub struct StageArgs {
    /// The stage to run.
    #[arg(value_enum)]
    pub name: StageName,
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
    /// topic). Default: --world, else what an earlier stage recorded in --in, else the capture's /map.
    #[arg(long)]
    pub nav: Option<String>,
    /// Recorded detector answers for the replay backend (JSON Lines; sets backend=replay).
    #[arg(long)]
    pub responses: Option<PathBuf>,
    /// Scene id when the input is a single map or recording (default: the file or directory name).
    #[arg(long)]
    pub scene: Option<String>,
}

fn settings(args: &StageArgs) -> Result<Vec<(String, String)>> {
    args.settings.iter().map(|s| params::parse_setting(s).map_err(Into::into)).collect()
}

fn resolve<P: serde::Serialize + serde::de::DeserializeOwned>(
    args: &StageArgs,
    stage: &str,
    defaults: &P,
) -> Result<Option<P>> {
    let p = params::apply(stage, defaults, &settings(args)?)?;
    if args.show_params {
        for (k, v) in params::listing(&p) {
            println!("{stage}.{k} = {v}");
        }
        return Ok(None);
    }
    Ok(Some(p))
}

fn nav_source(args: &StageArgs, input: Option<&Path>) -> Result<Option<NavSource>> {
    if let Some(spec) = &args.nav {
        return Ok(Some(NavSource::parse(spec)?));
    }
    if let Some(w) = &args.world {
        return Ok(Some(NavSource::World(w.clone())));
    }
    if let Some(dir) = input
        && let Some(recorded) = NavSource::recorded(dir)?
    {
        return Ok(Some(recorded));
    }
    Ok(None)
}

fn need_nav(args: &StageArgs, input: Option<&Path>) -> Result<NavSource> {
    nav_source(args, input)?.context(
        "this stage needs the navigable space: give --world DIR or --nav world:DIR|map:FILE|capture:PATH \
         (or run ingest or topology into the same directory first, which records it)",
    )
}

fn dirs(args: &StageArgs) -> Result<(PathBuf, PathBuf)> {
    let out = args.out.clone().or_else(|| args.input.clone()).context("give --out DIR (and --in DIR for inputs)")?;
    let input = args.input.clone().unwrap_or_else(|| out.clone());
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    Ok((input, out))
}

fn counts(map: &std::collections::BTreeMap<String, usize>) -> String {
    map.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ")
}

pub fn run(args: &StageArgs) -> Result<ExitCode> {
    let started = Instant::now();
    let code = match args.name {
        StageName::Topology => run_topology(args)?,
        StageName::Ingest => run_ingest(args)?,
        StageName::Detect => run_detect(args)?,
        StageName::Ground => run_ground(args)?,
        StageName::Fuse => run_fuse(args)?,
        StageName::Episodes => run_episodes(args)?,
        StageName::Plan => run_plan(args)?,
        StageName::Verify => run_verify(args)?,
        StageName::Evaluate => run_evaluate(args)?,
    };
    if !args.show_params {
        eprintln!("{:?} took {:.2} s", args.name, started.elapsed().as_secs_f64());
    }
    Ok(code)
}

fn run_topology(args: &StageArgs) -> Result<ExitCode> {
    let Some(p) = resolve(args, topology::NAME, &topology::Params::default())? else { return Ok(ExitCode::SUCCESS) };
    let (input, out) = dirs(args)?;
    let source = need_nav(args, Some(&input))?;
    let scenes = match &source {
        NavSource::World(w) => sstg_stages::world_scenes(w)?,
        NavSource::Capture(c) => {
            sstg_stages::capture_scenes(c)?.into_iter().enumerate().map(|(i, (s, _))| (s, i as u32)).collect()
        }
        NavSource::Map(m) => {
            let name = args.scene.clone().unwrap_or_else(|| stem(m));
            vec![(name, 0)]
        }
    };
    let space = NavSpace::new(source.clone());
    let o = topology::run(&scenes, &space, &p)?;
    write_table(&out, &o.nodes)?;
    write_table(&out, &o.edges)?;
    source.record(&out)?;
    for r in &o.report {
        eprintln!(
            "{}: pool {}, {} nodes (cover radius {:.4} m), {} edges from {} geodesic queries, {:.2} s",
            r.scene_id, r.pool, r.nodes, r.cover_radius_m, r.edges, r.geodesic_calls, r.seconds
        );
    }
    println!(
        "topology: {} nodes, {} edges in {} scenes -> {}",
        o.nodes.len(),
        o.edges.len(),
        scenes.len(),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn stem(p: &Path) -> String {
    p.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_owned()
}

fn run_ingest(args: &StageArgs) -> Result<ExitCode> {
    let Some(p) = resolve(args, ingest::NAME, &ingest::Params::default())? else { return Ok(ExitCode::SUCCESS) };
    let capture = args.capture.as_ref().context("ingest reads a survey capture: give --capture PATH")?;
    let (_, out) = dirs(args)?;
    let mut recordings = sstg_stages::capture_scenes(capture)?;
    if let (Some(name), [only]) = (&args.scene, recordings.as_mut_slice()) {
        only.0.clone_from(name);
    }
    let source = nav_source(args, None)?.unwrap_or_else(|| NavSource::Capture(capture.clone()));
    let index_of = |scene: &str, i: usize| -> Result<u32> {
        Ok(match &args.world {
            Some(w) => sstg_world::world::World::open(w)?.scene_index(scene)? as u32,
            None => i as u32,
        })
    };
    let mut captures = Vec::new();
    for (i, (scene, path)) in recordings.iter().enumerate() {
        captures.push(ingest::Capture { scene_id: scene, scene_index: index_of(scene, i)?, path });
    }
    let space = NavSpace::new(source.clone());
    let o = ingest::run(&captures, &space, &p)?;
    write_table(&out, &o.scenes)?;
    write_table(&out, &o.nodes)?;
    write_table(&out, &o.views)?;
    write_table(&out, &o.frames)?;
    source.record(&out)?;
    for r in &o.reports {
        eprintln!(
            "{}: {} messages, {} nodes, {} colour images -> {} views{}",
            r.scene_id,
            r.messages,
            r.nodes,
            r.images,
            r.views,
            if r.dropped.is_empty() { String::new() } else { format!("; dropped: {}", counts(&r.dropped)) }
        );
        for problem in r.problems.iter().take(20) {
            eprintln!("  error: {problem}");
        }
        if r.problems.len() > 20 {
            eprintln!("  ... and {} more problems", r.problems.len() - 20);
        }
    }
    println!(
        "ingest: {} scenes, {} nodes, {} views -> {}",
        o.scenes.len(),
        o.nodes.len(),
        o.views.len(),
        out.display()
    );
    if o.problem_count() > 0 {
        eprintln!(
            "ingest found {} problems (listed above); everything readable was ingested and the tables were written",
            o.problem_count()
        );
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}

fn run_detect(args: &StageArgs) -> Result<ExitCode> {
    let mut defaults = detect::Params::default();
    if args.responses.is_some() {
        defaults.backend = "replay".into();
    }
    let Some(p) = resolve(args, detect::NAME, &defaults)? else { return Ok(ExitCode::SUCCESS) };
    let (input, out) = dirs(args)?;
    let views = read_table::<sstg_tables::views::ViewRow>(&input, None)?;
    let detector: Box<dyn detect::Detector> = match p.backend.as_str() {
        "sim" => {
            let (Some(world), Some(capture)) = (&args.world, &args.capture) else {
                bail!(
                    "the sim backend needs the world (--world DIR, for its objects) and the captures (--capture \
                     PATH, for the simulation's semantic images)"
                );
            };
            Box::new(detect::sim::SimDetector::new(&p.profile, p.seed, world, capture)?)
        }
        "replay" => {
            let file = args.responses.as_ref().context("the replay backend reads --responses FILE.jsonl")?;
            Box::new(detect::replay::ReplayDetector::open(file)?)
        }
        other => bail!("detect.backend {other:?}: the backends are sim and replay"),
    };
    let o = detect::run(&views, detector.as_ref(), &p)?;
    write_table(&out, &o.responses)?;
    write_table(&out, &o.detections)?;
    for n in &o.notes {
        eprintln!("note: {n}");
    }
    eprintln!("responses: {}", counts(&o.response_statuses));
    eprintln!("detections: {}", counts(&o.statuses));
    println!(
        "detect ({}): {} responses, {} detections ({} kept) -> {}",
        p.backend_label(),
        o.responses.len(),
        o.detections.len(),
        o.statuses.get("ok").copied().unwrap_or(0),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn run_ground(args: &StageArgs) -> Result<ExitCode> {
    let Some(p) = resolve(args, ground::NAME, &ground::Params::default())? else { return Ok(ExitCode::SUCCESS) };
    let (input, out) = dirs(args)?;
    let source = need_nav(args, Some(&input))?;
    let nodes = read_table(&input, None)?;
    let views = read_table(&input, None)?;
    let frames = read_table(&input, None)?;
    let detections = read_table(&input, None)?;
    let inputs = ground::Inputs { nodes: &nodes, views: &views, frames: &frames, detections: &detections };
    let o = ground::run(&inputs, &NavSpace::new(source.clone()), &p)?;
    write_table(&out, &o.candidates)?;
    source.record(&out)?;
    eprintln!("candidates: {}", counts(&o.statuses));
    println!(
        "ground: {} candidates ({} ok) -> {}",
        o.candidates.len(),
        o.statuses.get("ok").copied().unwrap_or(0),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn run_fuse(args: &StageArgs) -> Result<ExitCode> {
    let Some(p) = resolve(args, fuse::NAME, &fuse::Params::default())? else { return Ok(ExitCode::SUCCESS) };
    let (input, out) = dirs(args)?;
    let source = need_nav(args, Some(&input))?;
    let candidates = read_table(&input, None)?;
    let o = fuse::run(&candidates, &NavSpace::new(source.clone()), &p)?;
    write_table(&out, &o.clusters)?;
    write_table(&out, &o.members)?;
    source.record(&out)?;
    let retained = o.clusters.iter().filter(|c| c.retained).count();
    println!(
        "fuse: {} clusters ({retained} retained) from {} members; {} close pairs, {} geodesic queries -> {}",
        o.clusters.len(),
        o.members.len(),
        o.close_pairs,
        o.geodesic_calls,
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn run_episodes(args: &StageArgs) -> Result<ExitCode> {
    if args.show_params {
        println!("episodes has no parameters: it reads the world's content/ files");
        return Ok(ExitCode::SUCCESS);
    }
    let world = args.world.as_ref().context("episodes reads a world's ObjectNav content: give --world DIR")?;
    let (_, out) = dirs(args)?;
    let o = sstg_eval::episodes::from_world(world)?;
    write_table(&out, &o.episodes)?;
    write_table(&out, &o.goals)?;
    println!("episodes: {} episodes, {} goal viewpoint rows -> {}", o.episodes.len(), o.goals.len(), out.display());
    Ok(ExitCode::SUCCESS)
}

fn run_plan(args: &StageArgs) -> Result<ExitCode> {
    let Some(p) = resolve(args, plan::NAME, &plan::Params::default())? else { return Ok(ExitCode::SUCCESS) };
    let (input, out) = dirs(args)?;
    let source = need_nav(args, Some(&input))?;
    let episodes = read_table(&input, None)?;
    let nodes = read_table(&input, None)?;
    let edges = read_table(&input, None)?;
    let detections = read_table(&input, None)?;
    let candidates = read_table(&input, None)?;
    let clusters = read_table(&input, None)?;
    let views: Vec<sstg_tables::views::ViewRow> = read_table(&input, None)?;
    let fov_deg = plan::fov_of(&views);
    let inputs = plan::Inputs {
        episodes: &episodes,
        nodes: &nodes,
        edges: &edges,
        detections: &detections,
        candidates: &candidates,
        clusters: &clusters,
        fov_deg,
    };
    let o = plan::run(&inputs, &NavSpace::new(source.clone()), &p)?;
    write_table(&out, &o.visits)?;
    write_table(&out, &o.variants)?;
    source.record(&out)?;
    println!(
        "plan: {} variants, {} visits over {} episodes, {} geodesic queries -> {}",
        o.variants.len(),
        o.visits.len(),
        episodes.len(),
        o.geodesic_calls,
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn run_verify(args: &StageArgs) -> Result<ExitCode> {
    let mut defaults = verify::Params::default();
    if args.responses.is_some() {
        defaults.backend = "replay".into();
    }
    let Some(p) = resolve(args, verify::NAME, &defaults)? else { return Ok(ExitCode::SUCCESS) };
    let (input, out) = dirs(args)?;
    let visits = read_table(&input, None)?;
    let candidates = read_table(&input, None)?;
    let verifier: Box<dyn verify::Verifier> = match p.backend.as_str() {
        "sim" => {
            let world = args.world.as_ref().context("the sim verifier renders the arrival views: give --world DIR")?;
            Box::new(verify::SimVerifier::new(&p.profile, p.seed, p.scale, world)?)
        }
        "replay" => {
            let file = args.responses.as_ref().context("the replay verifier reads --responses FILE.jsonl")?;
            Box::new(verify::ReplayVerifier::open(file)?)
        }
        other => bail!("verify.backend {other:?}: the backends are sim and replay"),
    };
    let o = verify::run(&visits, &candidates, verifier.as_ref(), &p)?;
    write_table(&out, &o.verdicts)?;
    let accepted = o.verdicts.iter().filter(|v| v.accept).count();
    println!(
        "verify ({}): {} verdicts ({accepted} accepted) from {} candidates verified once each ({} visits reused an answer) -> {}",
        verifier.name(),
        o.verdicts.len(),
        o.requests,
        o.reused,
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

use sstg_pipeline::spec::EvaluateParams;

fn run_evaluate(args: &StageArgs) -> Result<ExitCode> {
    let Some(p) = resolve(args, sstg_eval::evaluate::NAME, &EvaluateParams::default())? else {
        return Ok(ExitCode::SUCCESS);
    };
    let (input, out) = dirs(args)?;
    let source = need_nav(args, Some(&input))?;
    let space = NavSpace::new(source);
    let episodes: Vec<sstg_tables::episodes::EpisodeRow> = read_table(&input, None)?;
    let goal_rows: Vec<sstg_tables::goals::GoalRow> = read_table(&input, None)?;
    let visits: Vec<sstg_tables::visits::VisitRow> = read_table(&input, None)?;
    let verdicts: Vec<sstg_tables::verdicts::VerdictRow> = match read_table(&input, None) {
        Ok(v) => v,
        Err(sstg_tables::Error::Missing { .. }) => {
            eprintln!("note: no verdicts table (the verify stage makes it): scoring with oracle feedback only");
            Vec::new()
        }
        Err(e) => return Err(e.into()),
    };
    let plan_variants: Vec<sstg_tables::variants::VariantRow> =
        read_table::<sstg_tables::variants::VariantRow>(&input, None)?
            .into_iter()
            .filter(|v| v.protocol == "paper" && matches!(v.study.as_str(), "single" | "topk"))
            .collect();
    let goals = sstg_eval::metrics::Goals::new(&goal_rows, |s| space.mesh(s).ok());
    let mut o = sstg_eval::evaluate::run(&episodes, &goals, &visits, &verdicts, &plan_variants, &space)?;
    if p.studies {
        let nodes: Vec<sstg_tables::nodes::NodeRow> = read_table(&input, None)?;
        let s = sstg_eval::studies::run(&episodes, &goal_rows, &goals, &nodes, &space, &p.study)?;
        o.outcomes.extend(s.outcomes);
        o.variants.extend(s.variants);
    }
    write_table(&out, &o.outcomes)?;
    write_table(&out, &o.variants)?;
    println!(
        "evaluate: {} outcome rows for {} variants over {} episodes ({} goal-distance queries) -> {}",
        o.outcomes.len(),
        o.variants.len(),
        episodes.len(),
        goals.queries(),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}
