//! `sstg world`: generate, survey and draw the embedded world.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Subcommand;
use sstg_nav::topology::{TopologyParams, build_topology};
use sstg_stage_api::paths;
use sstg_world::world::{Preset, World};

#[derive(Debug, Subcommand)]
pub enum WorldCommand {
    /// Generate procedural houses with ObjectNav episodes and goals (Habitat's format, evaluator lane).
    Generate {
        /// minival (2 scenes, 30 episodes), full (36 scenes, 1000 episodes) or campus (one building of about
        /// 15,000 m² with a few hundred rooms, 200 episodes).
        #[arg(long, default_value = "minival")]
        preset: String,
        /// Override the number of scenes.
        #[arg(long)]
        scenes: Option<usize>,
        /// The campus building's footprint as WIDTHxDEPTH in metres (--preset campus; default 150x100).
        #[arg(long, value_name = "WxD")]
        campus_size: Option<String>,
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
    /// One scene's floor as a map_server map (PGM + YAML), for the `sstg map` commands: free where the robot
    /// can stand (the navmesh's floor plan: walls and furniture footprints are occupied).
    Map {
        /// The world.
        #[arg(long)]
        world: PathBuf,
        /// Scene id (see world.json).
        #[arg(long)]
        scene: String,
        /// Directory to write <scene>.pgm and <scene>.yaml into.
        #[arg(long)]
        out: PathBuf,
        /// Floor to write.
        #[arg(long, default_value_t = 0)]
        floor: usize,
        /// Cell size, metres.
        #[arg(long, default_value_t = 0.05)]
        resolution: f64,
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
        WorldCommand::Generate { preset, scenes, campus_size, seed, out } => {
            generate(preset, *scenes, campus_size.as_deref(), *seed, out)
        }
        WorldCommand::Survey { world, out, fov, scale, depth, depth_model, scene, nodes, epoch } => {
            survey_world(world, out, (*fov, *scale), (depth, depth_model), scene.as_deref(), (nodes, *epoch))
        }
        WorldCommand::Info { world } => info(world),
        WorldCommand::Rearrange { world, seed, moved, removed, added, out } => {
            rearrange(world, *seed, (*moved, *removed, *added), out)
        }
        WorldCommand::Render { world, scene, out, floor, px_per_m } => render(world, scene, out, *floor, *px_per_m),
        WorldCommand::Map { world, scene, out, floor, resolution } => map(world, scene, out, *floor, *resolution),
    }
}

fn generate(preset: &str, scenes: Option<usize>, campus_size: Option<&str>, seed: u64, out: &Path) -> Result<ExitCode> {
    Preset::parse(preset)?;
    let started = Instant::now();
    let mut set = vec![("preset", preset.into()), ("scenes", scenes.into()), ("seed", seed.into())];
    if let Some(size) = campus_size {
        if preset != "campus" {
            bail!("--campus-size {size}: only with --preset campus");
        }
        let bad = || anyhow::anyhow!("--campus-size {size:?}: expected WIDTHxDEPTH in metres, e.g. 60x40");
        let (w, d) = size.split_once('x').ok_or_else(bad)?;
        let (w, d): (f64, f64) = (w.trim().parse().map_err(|_| bad())?, d.trim().parse().map_err(|_| bad())?);
        set.push(("campus", serde_json::json!({ "width_m": w, "depth_m": d })));
    }
    let report =
        crate::commands::stage::run_into("world", &set, &crate::commands::stage::Given::default(), (paths::WORLD, out))
            .with_context(|| format!("generating a world in {}", out.display()))?;
    println!(
        "wrote {} scenes and {} episodes to {} in {:.1} s",
        report.figures.get("scenes").cloned().unwrap_or_default(),
        report.figures.get("episodes").cloned().unwrap_or_default(),
        out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}

fn rearrange(world: &Path, seed: u64, (moved, removed, added): (f64, f64, f64), out: &Path) -> Result<ExitCode> {
    let given = crate::commands::stage::Given { world: Some(world.to_path_buf()), ..Default::default() };
    let set = [("seed", seed.into()), ("moved", moved.into()), ("removed", removed.into()), ("added", added.into())];
    let report = crate::commands::stage::run_into("rearrange", &set, &given, (paths::WORLD, out))?;
    let w2 = World::open(out)?;
    let figure = |k: &str| report.figures.get(k).cloned().unwrap_or_default();
    println!(
        "{}: {} scenes, {} episodes; {} objects moved, {} removed, {} added (content/changes/ names them)",
        out.display(),
        w2.manifest.scenes.len(),
        w2.manifest.episodes,
        figure("moved"),
        figure("removed"),
        figure("added")
    );
    Ok(ExitCode::SUCCESS)
}

/// `sstg world survey`: every scene (or `scene`) of `world` into one rosbag2 directory each under `out`, by the
/// pipeline's `survey` stage.
fn survey_world(
    world: &Path,
    out: &Path,
    (fov, scale): (f64, f64),
    (depth, depth_model): (&str, &str),
    scene: Option<&str>,
    (nodes, epoch): (&str, Option<u32>),
) -> Result<ExitCode> {
    let Some(depth_model) = sstg_world::depth::DepthModel::parse(depth_model) else {
        bail!("--depth-model {depth_model}: expected d435 or ideal");
    };
    let depth = depth.to_ascii_uppercase();
    // The stage's epoch 0 means the world's own; a user who asks for epoch 0 is told epochs count from 1.
    if epoch == Some(0) {
        bail!("--epoch 0: epochs count from 1 (the first survey)");
    }
    let set = [
        ("fov_deg", fov.into()),
        ("scale", scale.into()),
        ("depth", depth.into()),
        ("depth_model", serde_json::to_value(depth_model)?),
        ("nodes", nodes.into()),
        ("epoch", epoch.unwrap_or(0).into()),
    ];
    let given = crate::commands::stage::Given {
        world: Some(world.to_path_buf()),
        scene: scene.map(str::to_owned),
        ..Default::default()
    };
    // A survey that fails removes the directory it created (a scene half-surveyed is no capture).
    let created = sstg_core::fsx::OutputDir::create(out).with_context(|| format!("creating {}", out.display()))?;
    let started = Instant::now();
    // The stage names its parameters as a pipeline file does; here they are this command's flags.
    let flags = [
        ("survey.fov_deg =", "--fov"),
        ("survey.scale =", "--scale"),
        ("survey.depth =", "--depth"),
        ("survey.nodes", "--nodes"),
        ("survey.epoch", "--epoch"),
    ];
    let report = crate::commands::stage::run_into("survey", &set, &given, (paths::CAPTURES, out)).map_err(|e| {
        let text = flags.iter().fold(format!("{e:#}"), |text, (key, flag)| text.replace(key, flag));
        anyhow::anyhow!(text)
    })?;
    for n in &report.notes {
        eprintln!("{n}");
    }
    for line in &report.details {
        eprintln!("{line}");
    }
    created.keep();
    let secs = started.elapsed().as_secs_f64();
    let views = report.figures.get("views").and_then(serde_json::Value::as_u64).unwrap_or(0);
    let nodes = report.figures.get("nodes").and_then(serde_json::Value::as_u64).unwrap_or(0);
    let camera = sstg_world::survey::camera_for(fov, scale)?;
    let rays = views as f64 * f64::from(camera.width * camera.height);
    let surveyed = report.details.len(); // one line a scene
    let bytes: u64 = std::fs::read_dir(out)?
        .filter_map(std::result::Result::ok)
        .map(|e| sstg_world::survey::recording_bytes(&e.path()))
        .sum();
    println!(
        "surveyed {surveyed} scenes: {nodes} nodes, {views} views of {}x{}, {:.1} MB in {:.1} s ({:.2} M pixels/s with \
         {} threads)",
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
                    sstg_episodes::content::read_content(&world.dir.join("content").join(format!("{id}.json.gz")))?;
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
fn map(world: &Path, scene: &str, out: &Path, floor: usize, resolution: f64) -> Result<ExitCode> {
    if !(resolution.is_finite() && (0.01..=1.0).contains(&resolution)) {
        bail!("--resolution {resolution}: expected a cell size in [0.01, 1] m");
    }
    let world = World::open(world)?;
    let house = world.house(scene)?;
    let plan = house.floor_plan();
    if floor >= plan.floors.len() {
        bail!("--floor {floor}: scene {scene} has {} floor(s), numbered from 0", plan.floors.len());
    }
    let mask = plan.floor_mask(floor, resolution)?;
    let grid = sstg_nav::build::occupancy::OccupancyGrid {
        width: mask.width,
        height: mask.height,
        resolution_m: mask.resolution_m,
        origin: [mask.origin[0], mask.origin[1], 0.0],
        data: mask.free.iter().map(|&f| if f { 0 } else { 100 }).collect(),
    };
    let yaml = sstg_nav::build::office::write_map_server(&grid, out, scene)?;
    let free = mask.free.iter().filter(|f| **f).count() as f64 * resolution * resolution;
    println!(
        "wrote {} ({} × {} cells at {resolution} m, {free:.0} m² free); `sstg map info {}` reads it",
        yaml.display(),
        mask.width,
        mask.height,
        yaml.display()
    );
    Ok(ExitCode::SUCCESS)
}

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
