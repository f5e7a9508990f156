//! `sstg bench`: timings of the method's stages, as medians over repetitions.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Subcommand;
use sstg_stages::detect::sim::SimDetector;
use sstg_stages::navspace::{NavSource, NavSpace};
use sstg_stages::{detect, fuse, ground, ingest, topology};

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Every mapping stage on the embedded world (navmesh, topology, ingest, detect with the sim backend,
    /// ground, fuse, and writing the tables), run REPEAT times in process; prints the median of each and
    /// what it produced, including the geodesic queries fuse made.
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
}

pub fn run(cmd: &BenchCommand) -> Result<ExitCode> {
    match cmd {
        BenchCommand::Mapping { world, capture, repeat, min_support } => mapping(world, capture, *repeat, *min_support),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn mapping(world: &std::path::Path, capture: &std::path::Path, repeat: usize, min_support: u32) -> Result<ExitCode> {
    let repeat = repeat.max(1);
    let scenes = sstg_stages::world_scenes(world)?;
    let paths: Vec<PathBuf> = scenes.iter().map(|(s, _)| capture.join(s)).collect();
    for p in &paths {
        if !p.exists() {
            anyhow::bail!(
                "{} is missing: survey the world first (sstg world survey --world {} --out {})",
                p.display(),
                world.display(),
                capture.display()
            );
        }
    }
    let names = ["navmesh", "topology", "ingest", "detect", "ground", "fuse", "write tables"];
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    let mut summary = Vec::new();
    let out = tempdir()?;
    for rep in 0..repeat {
        let mut lap = {
            let mut t = Instant::now();
            move || {
                let s = t.elapsed().as_secs_f64();
                t = Instant::now();
                s
            }
        };
        let space = NavSpace::new(NavSource::World(world.to_path_buf()));
        for (s, _) in &scenes {
            space.mesh(s)?;
        }
        times[0].push(lap());
        let topo = topology::run(&scenes, &space, &topology::Params::default())?;
        times[1].push(lap());
        let caps: Vec<ingest::Capture<'_>> = scenes
            .iter()
            .zip(&paths)
            .map(|((s, i), p)| ingest::Capture { scene_id: s, scene_index: *i, path: p })
            .collect();
        let ing = ingest::run(&caps, &space, &ingest::Params::default())?;
        times[2].push(lap());
        let dp = detect::Params::default();
        let sim = SimDetector::new(&dp.profile, dp.seed, world, capture)?;
        let det = detect::run(&ing.views, &sim, &dp)?;
        times[3].push(lap());
        let inputs =
            ground::Inputs { nodes: &ing.nodes, views: &ing.views, frames: &ing.frames, detections: &det.detections };
        let gr = ground::run(&inputs, &space, &ground::Params::default())?;
        times[4].push(lap());
        let fu = fuse::run(&gr.candidates, &space, &fuse::Params { min_support, ..fuse::Params::default() })?;
        times[5].push(lap());
        let dir = out.join(format!("rep{rep}"));
        sstg_tables::io::write_table(&dir, &topo.edges)?;
        sstg_tables::io::write_table(&dir, &ing.scenes)?;
        sstg_tables::io::write_table(&dir, &ing.nodes)?;
        sstg_tables::io::write_table(&dir, &ing.views)?;
        sstg_tables::io::write_table(&dir, &ing.frames)?;
        sstg_tables::io::write_table(&dir, &det.responses)?;
        sstg_tables::io::write_table(&dir, &det.detections)?;
        sstg_tables::io::write_table(&dir, &gr.candidates)?;
        sstg_tables::io::write_table(&dir, &fu.clusters)?;
        sstg_tables::io::write_table(&dir, &fu.members)?;
        times[6].push(lap());
        std::fs::remove_dir_all(&dir).ok();
        eprintln!("repetition {}/{repeat} done", rep + 1);
        if rep == 0 {
            let kept = det.statuses.get("ok").copied().unwrap_or(0);
            let items: usize = det.statuses.values().sum();
            let completed = det.response_statuses.get("ok").copied().unwrap_or(0);
            let valid = gr.statuses.get("ok").copied().unwrap_or(0);
            let retained = fu.clusters.iter().filter(|c| c.retained).count();
            summary = vec![
                format!(
                    "scenes {}, nodes {}, edges {}, views {}",
                    scenes.len(),
                    ing.nodes.len(),
                    topo.edges.len(),
                    ing.views.len()
                ),
                format!(
                    "requests {}, completed {completed} (responses: {})",
                    det.responses.len(),
                    fmt_counts(&det.response_statuses)
                ),
                format!("raw detection items {items}, parsed detections {kept} (items: {})", fmt_counts(&det.statuses)),
                format!("valid depth candidates {valid} (candidates: {})", fmt_counts(&gr.statuses)),
                format!(
                    "fused candidates {retained} retained of {} clusters (min_support {min_support})",
                    fu.clusters.len()
                ),
                format!("fuse: {} close pairs, {} geodesic queries", fu.close_pairs, fu.geodesic_calls),
            ];
        }
    }
    std::fs::remove_dir_all(&out).ok();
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

fn fmt_counts(m: &std::collections::BTreeMap<String, usize>) -> String {
    m.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ")
}

fn tempdir() -> Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("sstg-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}
