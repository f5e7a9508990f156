//! `sstg nav`, `sstg execute`, `sstg export route-graph`: requests answered from a run, as ranked visits and
//! Nav2 bags.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use nalgebra::Point3;
use sstg_stages::execute::{self, Episode};
use sstg_stages::navspace::{NavSource, NavSpace};
use sstg_stages::plan;
use sstg_stages::request::{self, Request, Synonyms};
use sstg_tables::candidates::CandidateRow;
use sstg_tables::clusters::ClusterRow;
use sstg_tables::episodes::EpisodeRow;
use sstg_tables::io::read_table;
use sstg_tables::variants::Representation;
use sstg_tables::visits::VisitRow;

/// Which map answers the request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PolicyName {
    /// Visit 1 from the fused hypotheses by (−Q, d), then residual standoffs ≥ 2 m from earlier visits.
    FusionAware,
    /// Fused hypotheses only, by (−Q, d).
    Fused,
    /// Residual (per-detection) standoffs only, by (−confidence, d).
    Raw,
    /// The topology nodes themselves, by their best detection (no depth).
    CameraNode,
}

#[derive(Debug, Args)]
pub struct NavArgs {
    /// A run directory with candidates, clusters, nodes and detections (and navspace.json, or give --nav).
    #[arg(long)]
    pub run: PathBuf,
    /// Scene id.
    #[arg(long)]
    pub scene: String,
    /// Start pose X,Y[,Z[,YAW]] in the map frame (metres, radians).
    #[arg(long, allow_hyphen_values = true)]
    pub start: String,
    /// The request, e.g. "find the sofa", "where's the TV", "toilets".
    pub request: String,
    /// Ranking policy.
    #[arg(long, value_enum, default_value = "fusion-aware")]
    pub policy: PolicyName,
    /// Visits to plan.
    #[arg(long, default_value_t = 3)]
    pub k: u32,
    /// Smallest distance between two visits' STOP poses, metres.
    #[arg(long, default_value_t = 2.0)]
    pub separation: f64,
    /// Write the plan as a rosbag2 directory (must not exist).
    #[arg(long)]
    pub bag: Option<PathBuf>,
    /// Draw the candidates and paths top-down over the navmesh into this PNG.
    #[arg(long)]
    pub render: Option<PathBuf>,
    /// Navigable space (default: what the run recorded).
    #[arg(long)]
    pub nav: Option<String>,
    /// More phrases (phrase,category rows, e.g. `teddy,toy`) on top of schemas/synonyms.csv; a phrase in both
    /// takes this file's category.
    #[arg(long)]
    pub synonyms: Option<PathBuf>,
    /// Print the answer as JSON (`{"category", "start", "goals"}`), the goals exactly as `sstg serve` answers.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct ExecuteArgs {
    /// A run directory with visits, episodes, candidates and clusters.
    #[arg(long)]
    pub run: PathBuf,
    /// The variant whose visits to execute (a `<variant>+verify:<rule>` name uses its recorded verdicts).
    #[arg(long)]
    pub variant: String,
    /// Output rosbag2 directory (must not exist).
    #[arg(long)]
    pub bag: PathBuf,
    /// Only this scene.
    #[arg(long)]
    pub scene: Option<String>,
    /// Navigable space (default: what the run recorded).
    #[arg(long)]
    pub nav: Option<String>,
}

#[derive(Debug, Subcommand)]
pub enum ExportCommand {
    /// The survey topology as a Nav2 Route Server GeoJSON graph.
    RouteGraph {
        /// A run directory with nodes and edges.
        #[arg(long)]
        run: PathBuf,
        /// Scene id.
        #[arg(long)]
        scene: String,
        /// Output .geojson.
        #[arg(short = 'o', long)]
        out: PathBuf,
    },
    /// The run's navigable space as occupancy grids, for grid-based tools (tests/perf/reference.py): per scene
    /// OUT/<scene>/layer<i>.pgm and .yaml (ROS map_server's format; a cell is free when its centre lies on the
    /// navmesh) and OUT/<scene>/navgrid.json, which lists the layers (floor, height, grid size and origin) and the
    /// stairs joining them (their ends and walking length). sstg's own geodesics never use these grids.
    Navgrid {
        /// A run directory (its navspace.json names the navigable space).
        #[arg(long)]
        run: PathBuf,
        /// Navigable space (default: what the run recorded).
        #[arg(long)]
        nav: Option<String>,
        /// Cell size, metres.
        #[arg(long, default_value_t = 0.05)]
        resolution: f64,
        /// Output directory (one directory per scene).
        #[arg(short = 'o', long)]
        out: PathBuf,
    },
}

fn space(run: &Path, nav: Option<&String>) -> Result<NavSpace> {
    let source = NavSource::given_or_recorded(nav.map(String::as_str), run)?.with_context(|| {
        format!(
            "{} records no navigable space (navspace.json); give --nav world:DIR|map:FILE|capture:PATH",
            run.display()
        )
    })?;
    Ok(NavSpace::new(source))
}

/// The embedded phrase table, extended by `file`'s rows.
pub fn synonyms(file: Option<&PathBuf>) -> Result<Synonyms> {
    Ok(match file {
        Some(p) => Synonyms::builtin().extended(&Synonyms::parse(
            &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
            &p.display().to_string(),
        )?),
        None => Synonyms::builtin(),
    })
}

fn parse_start(text: &str) -> Result<(Point3<f64>, f64)> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--start {text:?}: expected X,Y[,Z[,YAW]] in metres and radians"))?;
    if v.iter().any(|x| !x.is_finite()) {
        bail!("--start {text:?}: every number must be finite");
    }
    match v.as_slice() {
        [x, y] => Ok((Point3::new(*x, *y, 0.0), 0.0)),
        [x, y, z] => Ok((Point3::new(*x, *y, *z), 0.0)),
        [x, y, z, yaw] => Ok((Point3::new(*x, *y, *z), *yaw)),
        _ => bail!("--start {text:?}: expected X,Y[,Z[,YAW]] (2 to 4 numbers)"),
    }
}

fn check_new(bag: Option<&PathBuf>) -> Result<()> {
    if let Some(b) = bag
        && b.exists()
    {
        bail!("{} already exists; choose a new directory for the bag (nothing was written)", b.display());
    }
    Ok(())
}

/// The plan's visits for one request, as a table for people.
fn print_visits(visits: &[VisitRow]) {
    println!("rank  layer  category    score  support  leg m  total m  STOP x, y, z (yaw°)");
    for v in visits {
        println!(
            "{:>4}  {:<5}  {:<10}  {:>5.3}  {:>7}  {:>5}  {:>7}  {:.2}, {:.2}, {:.2} ({:.0})",
            v.rank,
            v.layer,
            v.category,
            v.score,
            v.support,
            v.leg_m.map_or("-".into(), |l| format!("{l:.2}")),
            v.cumulative_m.map_or("-".into(), |l| format!("{l:.2}")),
            v.stop_x_m,
            v.stop_y_m,
            v.stop_z_m,
            v.stop_yaw_rad.to_degrees()
        );
    }
}

impl PolicyName {
    fn representation(self) -> Representation {
        match self {
            Self::FusionAware => Representation::FusionAware,
            Self::Fused => Representation::Fused,
            Self::Raw => Representation::Raw,
            Self::CameraNode => Representation::CameraNode,
        }
    }
}

pub fn nav(args: &NavArgs) -> Result<ExitCode> {
    check_new(args.bag.as_ref())?;
    let run = &args.run;
    let map = plan::Map::read(run, &args.scene)?;
    let synonyms = synonyms(args.synonyms.as_ref())?;
    let space = space(run, args.nav.as_ref())?;
    let representation = args.policy.representation();
    let request = Request {
        scene: &args.scene,
        start: parse_start(&args.start)?,
        text: &args.request,
        representation,
        k: args.k,
        separation_m: args.separation,
        synonyms: &synonyms,
    };
    let answer = request::answer(&map, &space, &request)?;
    if args.json {
        let goals: Vec<_> = answer.visits.iter().map(sstg_serve::api::goal_of).collect();
        let doc = serde_json::json!({
            "scene_id": args.scene, "category": answer.category,
            "start": {"x": answer.start.x, "y": answer.start.y, "z": answer.start.z},
            "goals": goals,
        });
        println!("{}", serde_json::to_string(&doc)?);
    } else {
        println!(
            "\"{}\" -> {} in {} from ({:.2}, {:.2}), {representation}, K = {}",
            args.request, answer.category, args.scene, answer.start.x, answer.start.y, args.k
        );
        print_visits(&answer.visits);
    }
    if let Some(png) = &args.render {
        let fig = sstg_figures::maps::request(&answer.mesh, &answer.episode, representation.as_str(), 40.0);
        let (w, h) = fig.size();
        fig.save(&png.with_extension(""))?;
        println!("wrote {} and its .svg ({w}x{h} px)", png.with_extension("png").display());
    }
    if let Some(bag) = &args.bag {
        let s = execute::write_bag_on(
            bag,
            std::slice::from_ref(&answer.episode),
            Some(&answer.mesh),
            &execute::Params::default(),
        )?;
        println!(
            "wrote {}: {} goals, {} messages over {:.1} s",
            bag.display(),
            s.goals,
            s.messages,
            s.duration_ns as f64 / 1e9
        );
    }
    Ok(ExitCode::SUCCESS)
}

pub fn execute(args: &ExecuteArgs) -> Result<ExitCode> {
    check_new(Some(&args.bag))?;
    let run = &args.run;
    let scene = args.scene.as_deref();
    let (base, verified) = match sstg_stages::verify::split_verified(&args.variant) {
        Some((b, _)) => (b.to_owned(), true),
        None => (args.variant.clone(), false),
    };
    let visits: Vec<VisitRow> = read_table::<VisitRow>(run, scene)?.into_iter().filter(|v| v.variant == base).collect();
    if visits.is_empty() {
        let all: Vec<VisitRow> = read_table(run, scene)?;
        let mut names: Vec<&str> = all.iter().map(|v| v.variant.as_str()).collect();
        names.sort_unstable();
        names.dedup();
        bail!("no visits of variant {base:?} in {}; its variants are {}", run.display(), names.join(", "));
    }
    let verdicts: Vec<sstg_tables::verdicts::VerdictRow> = if verified {
        read_table::<sstg_tables::verdicts::VerdictRow>(run, scene)?
            .into_iter()
            .filter(|v| v.variant == args.variant)
            .collect()
    } else {
        Vec::new()
    };
    let episodes: Vec<EpisodeRow> = read_table(run, scene)?;
    let candidates: Vec<CandidateRow> = read_table(run, scene)?;
    let clusters: Vec<ClusterRow> = read_table(run, scene)?;
    let space = space(run, args.nav.as_ref())?;
    let mut eps = Vec::new();
    for e in &episodes {
        let mine: Vec<&VisitRow> = visits.iter().filter(|v| v.episode_key == e.episode_key).collect();
        if mine.is_empty() {
            continue;
        }
        let mesh = space.mesh(&e.scene_id)?;
        let start = Point3::new(e.start_x_m, e.start_y_m, e.start_z_m);
        let decided: Vec<(u32, bool)> =
            verdicts.iter().filter(|v| v.episode_key == e.episode_key).map(|v| (v.rank, v.accept)).collect();
        let legs = execute::legs(&mine, &candidates, &clusters, &decided, &mesh, &start);
        eps.push(Episode {
            key: e.episode_key.clone(),
            request: format!("find the {}", e.category.replace('_', " ")),
            category: e.category.clone(),
            start,
            legs,
        });
    }
    // One scene's episodes carry its navigable space as /map; a bag over several scenes has none to show.
    let mut scenes: Vec<&str> = episodes.iter().map(|e| e.scene_id.as_str()).collect();
    scenes.dedup();
    let mesh = match scenes.as_slice() {
        [one] => Some(space.mesh(one)?),
        _ => None,
    };
    let s = execute::write_bag_on(&args.bag, &eps, mesh.as_deref(), &execute::Params::default())?;
    println!(
        "wrote {}: {} episodes of {}, {} goals, {} messages over {:.1} s",
        args.bag.display(),
        eps.len(),
        args.variant,
        s.goals,
        s.messages,
        s.duration_ns as f64 / 1e9
    );
    Ok(ExitCode::SUCCESS)
}

pub fn export(cmd: &ExportCommand) -> Result<ExitCode> {
    match cmd {
        ExportCommand::Navgrid { run, nav, resolution, out } => navgrid(run, nav.as_ref(), *resolution, out),
        ExportCommand::RouteGraph { run, scene, out } => {
            let nodes: Vec<sstg_tables::nodes::NodeRow> = read_table(run, None)?;
            let has_edges = run.join("edges").is_dir();
            let mut edges: Vec<sstg_tables::edges::EdgeRow> =
                if has_edges { read_table(run, None)? } else { Vec::new() };
            if !edges.iter().any(|e| &e.scene_id == scene) {
                // A robot's own nodes (ingest) with no topology run over them: join them by the topology's edge
                // rule on the run's navigable space.
                let mesh = space(run, None)?.mesh(scene)?;
                let params = sstg_stages::topology::Params::default();
                edges = sstg_stages::topology::edges_over(scene, &nodes, &mesh, &params);
                println!(
                    "{} has no edges for {scene}: {} joined by the topology's rule ({} nearest, ≤ {} m straight, ≤ {} m \
                     geodesic)",
                    run.display(),
                    edges.len(),
                    params.neighbors,
                    params.max_edge_m,
                    params.max_edge_geodesic_m
                );
            }
            let text = sstg_stages::route_graph::geojson(scene, &nodes, &edges)?;
            sstg_core::fsx::write_atomic(out, text.as_bytes()).with_context(|| format!("writing {}", out.display()))?;
            println!("wrote {} ({} bytes)", out.display(), text.len());
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// `sstg export navgrid`: every scene's navmesh layers as map_server grids, with the stairs between them.
fn navgrid(run: &Path, nav: Option<&String>, resolution: f64, out: &Path) -> Result<ExitCode> {
    if !(resolution.is_finite() && (0.01..=1.0).contains(&resolution)) {
        anyhow::bail!("--resolution {resolution}: expected a cell size in [0.01, 1] m");
    }
    let space = space(run, nav)?;
    let scenes = space.scenes(None)?;
    let mut cells = 0usize;
    for (scene, _) in &scenes {
        let mesh = space.mesh(scene)?;
        let dir = out.join(scene);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let mut layers = Vec::new();
        for (i, (layer, mask)) in mesh.layers().iter().zip(sstg_nav::grid::layer_masks(&mesh, resolution)).enumerate() {
            let stem = format!("layer{i}");
            // map_server's image: the first row is the top (largest y); free 254, occupied 0.
            let mut pgm =
                format!("P5\n# sstg export navgrid: scene {scene} layer {i}\n{} {}\n255\n", mask.width, mask.height)
                    .into_bytes();
            for y in (0..mask.height).rev() {
                pgm.extend(mask.free[y * mask.width..(y + 1) * mask.width].iter().map(|&f| if f { 254u8 } else { 0 }));
            }
            let pgm_path = dir.join(format!("{stem}.pgm"));
            sstg_core::fsx::write_atomic(&pgm_path, &pgm).with_context(|| format!("writing {}", pgm_path.display()))?;
            let yaml = format!(
                "image: {stem}.pgm\nmode: trinary\nresolution: {resolution}\norigin: [{}, {}, 0.0]\nnegate: 0\n\
                 occupied_thresh: 0.65\nfree_thresh: 0.25\n",
                mask.origin[0], mask.origin[1]
            );
            let yaml_path = dir.join(format!("{stem}.yaml"));
            sstg_core::fsx::write_atomic(&yaml_path, yaml.as_bytes())
                .with_context(|| format!("writing {}", yaml_path.display()))?;
            cells += mask.free.iter().filter(|f| **f).count();
            layers.push(serde_json::json!({
                "layer": i, "floor": layer.floor, "z_m": layer.z_m, "map": format!("{stem}.yaml"),
                "image": format!("{stem}.pgm"), "width": mask.width, "height": mask.height, "origin": mask.origin,
            }));
        }
        let connectors: Vec<serde_json::Value> = mesh
            .connectors()
            .iter()
            .map(|c| {
                serde_json::json!({
                    "kind": c.kind, "layer_a": c.layer_a, "a": [c.a.x, c.a.y, c.a.z],
                    "layer_b": c.layer_b, "b": [c.b.x, c.b.y, c.b.z], "length_m": c.length_m,
                })
            })
            .collect();
        let doc = serde_json::json!({
            "scene_id": scene, "resolution_m": resolution, "layers": layers, "connectors": connectors,
            "rule": "a cell is free when its centre lies on the navmesh layer",
        });
        let path = dir.join("navgrid.json");
        let text = serde_json::to_string_pretty(&doc)? + "\n";
        sstg_core::fsx::write_atomic(&path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
    }
    println!("wrote {} scenes ({cells} free cells at {resolution} m) to {}", scenes.len(), out.display());
    Ok(ExitCode::SUCCESS)
}
