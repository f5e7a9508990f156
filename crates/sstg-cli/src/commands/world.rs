//! `sstg world`: generate, survey and draw the embedded world.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Subcommand;
use sstg_nav::topology::{TopologyParams, build_topology};
use sstg_world::survey::SurveyParams;
use sstg_world::world::{Preset, World, generate_world};

#[derive(Debug, Subcommand)]
pub enum WorldCommand {
    /// Generate procedural houses with ObjectNav episodes and goals (Habitat's format, evaluator lane).
    Generate {
        /// minival (2 scenes, 30 episodes) or full (36 scenes, 1000 episodes).
        #[arg(long, default_value = "minival")]
        preset: String,
        /// Override the number of scenes.
        #[arg(long)]
        scenes: Option<usize>,
        /// Seed: the same seed gives byte-identical worlds.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output directory (replaced if it is a world; an error if it is anything else).
        #[arg(long)]
        out: PathBuf,
    },
    /// Survey every scene (or one) into ROS 2 bags following schemas/capture.md, one bag directory per scene.
    Survey {
        /// A world made by `sstg world generate`.
        #[arg(long)]
        world: PathBuf,
        /// Directory for the captures: CAPTURE_DIR/<scene>/ (metadata.yaml + <scene>_0.mcap).
        #[arg(long)]
        out: PathBuf,
        /// Camera: 90 (640×360) or 120 (640×640) degrees horizontal FoV.
        #[arg(long, default_value_t = 120.0)]
        fov: f64,
        /// Resolution scale of the 640-pixel presets.
        #[arg(long, default_value_t = 0.25)]
        scale: f64,
        /// Depth encoding: 16UC1 (millimetres) or 32FC1 (metres).
        #[arg(long, default_value = "16UC1")]
        depth: String,
        /// Depth camera: d435 (RealSense D435-like noise, dropouts, occlusion bands, flying pixels) or ideal
        /// (exact z-depth).
        #[arg(long, default_value = "d435")]
        depth_model: String,
        /// Which survey positions to visit: all (a first survey), a fraction such as 0.25 (drawn with the scene's
        /// seed and the epoch), or rooms:ID,ID,... (the positions inside those rooms; `sstg world info` lists them).
        #[arg(long, default_value = "all")]
        nodes: String,
        /// The survey's epoch: 1 for the first; epoch e's clock starts (e − 1) × 30 days later. A changed world
        /// (`sstg world rearrange`) is surveyed where the first survey stood, at its own epoch or later
        /// [default: the world's epoch, 1 for a generated world, 2 once rearranged].
        #[arg(long)]
        epoch: Option<u32>,
        /// Only this scene.
        #[arg(long)]
        scene: Option<String>,
    },
    /// A changed copy of a world, as a building is found on a later visit: the same houses and scene ids with a
    /// fraction of the benchmark objects moved (within their room), removed and added (copies of the house's
    /// own objects in rooms of the same kind), fresh episodes and goals, and content/changes/<scene>.json
    /// naming what changed (evaluator lane only; sstg_world::rearrange has the rule).
    Rearrange {
        /// The world to change.
        #[arg(long)]
        world: PathBuf,
        /// The draws' seed (the same seed gives the same changed world).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Fraction of benchmark objects moved.
        #[arg(long, default_value_t = 0.2)]
        moved: f64,
        /// Fraction removed.
        #[arg(long, default_value_t = 0.1)]
        removed: f64,
        /// Fraction added (of the original count).
        #[arg(long, default_value_t = 0.1)]
        added: f64,
        /// The changed world's directory (must not exist).
        #[arg(long)]
        out: PathBuf,
    },
    /// Per scene: floors, rooms, goal objects by category, navigable area, topology nodes and episodes.
    Info {
        /// The world.
        #[arg(long)]
        world: PathBuf,
    },
    /// A top-down picture of one scene: rooms, walls, objects by category, navmesh, survey nodes.
    Render {
        /// The world.
        #[arg(long)]
        world: PathBuf,
        /// Scene id (see world.json).
        #[arg(long)]
        scene: String,
        /// Output PNG.
        #[arg(short = 'o', long)]
        out: PathBuf,
        /// Floor to draw.
        #[arg(long, default_value_t = 0)]
        floor: usize,
        /// Pixels per metre.
        #[arg(long, default_value_t = 40.0)]
        px_per_m: f64,
    },
}

/// One line of `sstg world info`: id, floors, rooms, objects, area, nodes, episodes, goal objects.
type SceneSummary = (String, usize, usize, usize, f64, usize, usize, String);

pub fn run(cmd: &WorldCommand) -> Result<ExitCode> {
    match cmd {
        WorldCommand::Generate { preset, scenes, seed, out } => generate(preset, *scenes, *seed, out),
        WorldCommand::Survey { world, out, fov, scale, depth, depth_model, scene, nodes, epoch } => {
            survey_world(world, out, (*fov, *scale), (depth, depth_model), scene.as_deref(), (nodes, *epoch))
        }
        WorldCommand::Info { world } => info(world),
        WorldCommand::Rearrange { world, seed, moved, removed, added, out } => {
            let w = sstg_world::world::World::open(world)?;
            let p =
                sstg_world::rearrange::RearrangeParams { seed: *seed, moved: *moved, removed: *removed, added: *added };
            let (w2, changes) = sstg_world::rearrange::rearrange_world(&w, &p, out)?;
            let sum = |f: fn(&sstg_world::rearrange::Changes) -> usize| changes.iter().map(f).sum::<usize>();
            println!(
                "{}: {} scenes, {} episodes; {} objects moved, {} removed, {} added (content/changes/ names them)",
                out.display(),
                w2.manifest.scenes.len(),
                w2.manifest.episodes,
                sum(|c| c.moved.len()),
                sum(|c| c.removed.len()),
                sum(|c| c.added.len())
            );
            Ok(ExitCode::SUCCESS)
        }
        WorldCommand::Render { world, scene, out, floor, px_per_m } => render(world, scene, out, *floor, *px_per_m),
    }
}

fn generate(preset: &str, scenes: Option<usize>, seed: u64, out: &Path) -> Result<ExitCode> {
    let preset = Preset::parse(preset)?;
    let started = Instant::now();
    let world = generate_world(preset, scenes, seed, out)
        .with_context(|| format!("generating a world in {}", out.display()))?;
    println!(
        "wrote {} scenes and {} episodes to {} in {:.1} s",
        world.manifest.scenes.len(),
        world.manifest.episodes,
        out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}

/// `sstg world survey`: every scene (or `scene`) of `world` into one rosbag2 directory each under `out`.
fn survey_world(
    world: &Path,
    out: &Path,
    (fov, scale): (f64, f64),
    (depth, depth_model): (&str, &str),
    scene: Option<&str>,
    (nodes, epoch): (&str, Option<u32>),
) -> Result<ExitCode> {
    let world = World::open(world)?;
    let subset = sstg_world::survey::NodeSubset::parse(nodes).map_err(|e| anyhow::anyhow!("--nodes {e}"))?;
    let epoch = epoch.unwrap_or(world.manifest.epoch);
    world.check_survey_epoch(epoch).map_err(|e| anyhow::anyhow!("--epoch {e}"))?;
    let depth_32fc1 = match depth.to_ascii_uppercase().as_str() {
        "16UC1" => false,
        "32FC1" => true,
        other => bail!("--depth {other}: expected 16UC1 or 32FC1"),
    };
    let Some(depth_model) = sstg_world::depth::DepthModel::parse(depth_model) else {
        bail!("--depth-model {depth_model}: expected d435 or ideal");
    };
    if !(fov == 90.0 || fov == 120.0) {
        bail!("--fov {fov}: the paper's cameras are 90 (640×360) and 120 (640×640)");
    }
    if !(scale > 0.0 && scale <= 1.0) {
        bail!("--scale {scale}: expected a value in (0, 1]");
    }
    let scenes: Vec<String> = match scene {
        Some(s) => {
            world.scene_index(s)?;
            vec![s.to_owned()]
        }
        None => world.manifest.scenes.clone(),
    };
    // A survey that fails removes the directory it created (a scene half-surveyed is no capture).
    let created = sstg_core::fsx::OutputDir::create(out).with_context(|| format!("creating {}", out.display()))?;
    let started = Instant::now();
    let (mut nodes, mut views, mut bytes) = (0, 0, 0u64);
    for (i, id) in scenes.iter().enumerate() {
        let house = world.house(id)?;
        let params = SurveyParams {
            hfov_deg: fov,
            scale,
            depth_32fc1,
            scene_index: world.scene_index(id)? as u64,
            depth_model,
            epoch,
            nodes: subset,
        };
        let dir = out.join(id);
        let t = Instant::now();
        let positions = world.survey_positions(id)?;
        let report = sstg_world::survey::survey_at(&house, &dir, &params, positions.as_deref())
            .with_context(|| format!("surveying {id}"))?;
        if report.unreachable > 0 {
            eprintln!(
                "{id}: {} of the first survey's positions are no longer navigable (furniture moved there) and are left out",
                report.unreachable
            );
        }
        let size: u64 = std::fs::read_dir(&dir)?.filter_map(|e| e.ok()?.metadata().ok()).map(|m| m.len()).sum();
        eprintln!(
            "[{}/{}] {id}: {} nodes, {} views, {} messages, {:.1} MB, {:.1} s",
            i + 1,
            scenes.len(),
            report.nodes,
            report.views,
            report.messages,
            size as f64 / 1e6,
            t.elapsed().as_secs_f64()
        );
        nodes += report.nodes;
        views += report.views;
        bytes += size;
    }
    created.keep();
    let secs = started.elapsed().as_secs_f64();
    let camera = sstg_world::survey::camera_for(fov, scale)?;
    let rays = views as f64 * f64::from(camera.width * camera.height);
    println!(
        "surveyed {} scenes: {nodes} nodes, {views} views of {}x{}, {:.1} MB in {:.1} s ({:.2} M pixels/s with {} threads)",
        scenes.len(),
        camera.width,
        camera.height,
        bytes as f64 / 1e6,
        secs,
        rays / secs / 1e6,
        rayon::current_num_threads()
    );
    Ok(ExitCode::SUCCESS)
}

/// `sstg world info`: one line per scene.
fn info(world: &Path) -> Result<ExitCode> {
    let world = World::open(world)?;
    println!(
        "{} ({:?}, seed {}): {} scenes, {} episodes",
        world.dir.display(),
        world.manifest.preset,
        world.manifest.seed,
        world.manifest.scenes.len(),
        world.manifest.episodes
    );
    println!(
        "{:<18} {:>6} {:>5} {:>7} {:>9} {:>6} {:>8}  goal objects",
        "scene", "floors", "rooms", "objects", "area_m2", "nodes", "episodes"
    );
    let rows: Vec<Result<SceneSummary>> = {
        use rayon::prelude::*;
        world
            .manifest
            .scenes
            .par_iter()
            .enumerate()
            .map(|(i, id)| {
                let house = world.house(id)?;
                let mesh = house.floor_plan().build(&sstg_nav::build::floorplan::FloorPlanParams::default())?;
                let topo = build_topology(&mesh, &TopologyParams { seed: 20_260_719 + i as u64, ..Default::default() });
                let content =
                    sstg_world::episodes::read_content(&world.dir.join("content").join(format!("{id}.json.gz")))?;
                let mut by_cat = std::collections::BTreeMap::<&str, usize>::new();
                for o in house.goal_objects() {
                    *by_cat.entry(o.category.as_str()).or_default() += 1;
                }
                let cats = by_cat.iter().map(|(c, n)| format!("{c} {n}")).collect::<Vec<_>>().join(", ");
                Ok((
                    id.clone(),
                    house.floors.len(),
                    house.rooms.len(),
                    house.objects.len(),
                    mesh.area_m2(),
                    topo.nodes.len(),
                    content.episodes.len(),
                    cats,
                ))
            })
            .collect()
    };
    let mut nodes = Vec::new();
    for r in rows {
        let (id, floors, rooms, objects, area, n, episodes, cats) = r?;
        println!("{id:<18} {floors:>6} {rooms:>5} {objects:>7} {area:>9.1} {n:>6} {episodes:>8}  {cats}");
        nodes.push(n);
    }
    let mean = nodes.iter().sum::<usize>() as f64 / nodes.len().max(1) as f64;
    println!(
        "topology nodes per scene: min {}, mean {mean:.1}, max {} (the paper's HM3D split: 74, 184, 399)",
        nodes.iter().min().unwrap_or(&0),
        nodes.iter().max().unwrap_or(&0)
    );
    Ok(ExitCode::SUCCESS)
}

/// `sstg world render`: a top-down picture of one floor.
fn render(world: &Path, scene: &str, out: &Path, floor: usize, px_per_m: f64) -> Result<ExitCode> {
    let world = World::open(world)?;
    let house = world.house(scene)?;
    let mesh = house.floor_plan().build(&sstg_nav::build::floorplan::FloorPlanParams::default())?;
    let index = world.scene_index(scene)? as u64;
    let topo = build_topology(&mesh, &TopologyParams { seed: 20_260_719 + index, ..Default::default() });
    let nodes: Vec<_> = topo.nodes.iter().map(|n| n.point).collect();
    let (w, h) = sstg_world::topdown::render_house(&house, &mesh, &nodes, floor, px_per_m, out)?;
    println!(
        "wrote {} ({w}x{h} px): {} rooms, {} objects, {} survey nodes",
        out.display(),
        house.rooms.len(),
        house.objects.len(),
        nodes.len()
    );
    Ok(ExitCode::SUCCESS)
}
