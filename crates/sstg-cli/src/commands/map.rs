//! `sstg map`: build and query navigable space.

use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use nalgebra::Point3;
use sstg_nav::NavMesh;
use sstg_nav::build::raster::RasterParams;
use sstg_nav::build::{Source, load};
use sstg_nav::topology::{Count, TopologyParams, build_topology};

#[derive(Debug, Args)]
pub struct MeshArgs {
    /// A ROS map_server YAML (with its PGM/PNG), a Habitat .navmesh, or builtin:apartment / builtin:apartment2.
    map: PathBuf,
    /// Agent radius for occupancy maps: free space closer than this to an obstacle is removed, metres.
    #[arg(long, default_value_t = RasterParams::default().agent_radius_m)]
    agent_radius: f64,
    /// Free regions smaller than this are dropped (laser specks), m².
    #[arg(long, default_value_t = RasterParams::default().min_region_area_m2)]
    min_region_area: f64,
}

impl MeshArgs {
    fn load(&self) -> Result<(NavMesh, Source, f64)> {
        let params = RasterParams {
            agent_radius_m: self.agent_radius,
            min_region_area_m2: self.min_region_area,
            ..Default::default()
        };
        let started = Instant::now();
        let (mesh, source) =
            load(&self.map, &params).with_context(|| format!("building a navmesh from {}", self.map.display()))?;
        Ok((mesh, source, started.elapsed().as_secs_f64()))
    }
}

#[derive(Debug, Subcommand)]
pub enum MapCommand {
    /// Floors, polygons, navigable area, islands and build time.
    Info(MeshArgs),
    /// Generate a procedural office floor at building scale as a map_server map (PGM + YAML).
    ///
    /// Corridors between blocks of rooms with doors (a few closed: islands of their own), desks and cabinets,
    /// open-plan halls with pillars, and a laser map's ragged walls. The default is 150 × 110 m, over 10,000 m²
    /// navigable: a test bed for the `sstg map` commands at the scale of a robot's building.
    Generate {
        /// Directory to write office.pgm and office.yaml into.
        #[arg(long)]
        out: PathBuf,
        /// Footprint along x, metres.
        #[arg(long, default_value_t = sstg_nav::build::office::OfficeParams::default().width_m)]
        width: f64,
        /// Footprint along y, metres.
        #[arg(long, default_value_t = sstg_nav::build::office::OfficeParams::default().depth_m)]
        depth: f64,
        /// Cell size, metres.
        #[arg(long, default_value_t = sstg_nav::build::office::OfficeParams::default().resolution_m)]
        resolution: f64,
        /// Seed of every draw.
        #[arg(long, default_value_t = sstg_nav::build::office::OfficeParams::default().seed)]
        seed: u64,
        /// Probability that a free cell beside a wall is occupied (ragged laser-map edges; 0: clean walls).
        #[arg(long, default_value_t = sstg_nav::build::office::OfficeParams::default().ragged)]
        ragged: f64,
    },
    /// Geodesic distances for pairs of points read from a CSV with columns ax,ay,az,bx,by,bz.
    ///
    /// Writes the same columns plus geodesic_m (empty when unreachable). A point off the navmesh is an error
    /// naming its row, unless --snap is given.
    Geodesic {
        #[command(flatten)]
        mesh: MeshArgs,
        /// Input CSV.
        #[arg(long)]
        pairs: PathBuf,
        /// Output CSV (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Snap points within this distance onto the navmesh first, metres.
        #[arg(long)]
        snap: Option<f64>,
    },
    /// Seeded, area-weighted random navigable points as CSV x,y,z.
    Sample {
        #[command(flatten)]
        mesh: MeshArgs,
        /// Number of points.
        #[arg(short = 'n', long, default_value_t = 10)]
        count: usize,
        /// Seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Only from the largest island.
        #[arg(long)]
        largest_island: bool,
    },
    /// The goal-independent topology (pool, farthest-point cover, edges) written as nodes and edges tables.
    Topology {
        #[command(flatten)]
        mesh: MeshArgs,
        /// Directory to write nodes/ and edges/ into.
        #[arg(long)]
        out: PathBuf,
        /// Scene id for the tables (default: the map's file name).
        #[arg(long)]
        scene: Option<String>,
        /// Pool seed (the paper: 20260719 + scene index).
        #[arg(long, default_value_t = TopologyParams::default().seed)]
        seed: u64,
        /// Cover radius r, metres.
        #[arg(long, default_value_t = TopologyParams::default().cover_radius_m)]
        cover_radius: f64,
        /// Pool points drawn by area; auto: the paper's 12,000 up to 1,000 m² of navigable space, then 12 per m².
        #[arg(long, default_value = "auto")]
        pool_size: Count,
        /// Node cap; auto: the paper's 2,500, or the packing bound of the area at r when larger (never binding).
        #[arg(long, default_value = "auto")]
        max_nodes: Count,
        /// Use the authors' asymmetric neighbour test instead of the paper's symmetric one.
        #[arg(long)]
        asymmetric: bool,
    },
    /// A top-down PNG: navigable space coloured by island, optionally the topology.
    Render {
        #[command(flatten)]
        mesh: MeshArgs,
        /// Output PNG.
        #[arg(short = 'o', long)]
        out: PathBuf,
        /// Draw the topology nodes and edges.
        #[arg(long)]
        topology: bool,
        /// Pixels per metre.
        #[arg(long, default_value_t = 20.0)]
        px_per_m: f64,
    },
    /// Query speed and accuracy figures: short and long geodesics, and a 16-connected grid comparison.
    Bench {
        #[command(flatten)]
        mesh: MeshArgs,
        /// Random pairs per measurement.
        #[arg(long, default_value_t = 1000)]
        pairs: usize,
        /// Also compare with a 16-connected grid Dijkstra on the same free cells (map_server maps only).
        #[arg(long)]
        grid: bool,
    },
}

pub fn run(cmd: &MapCommand) -> Result<ExitCode> {
    match cmd {
        MapCommand::Info(args) => info(args),
        MapCommand::Generate { out, width, depth, resolution, seed, ragged } => {
            use sstg_nav::build::office::{OfficeParams, office_floor, write_map_server};
            let params = OfficeParams {
                width_m: *width,
                depth_m: *depth,
                resolution_m: *resolution,
                seed: *seed,
                ragged: *ragged,
            };
            let (grid, report) = office_floor(&params)?;
            let yaml = write_map_server(&grid, out, "office")?;
            println!(
                "office floor {width} × {depth} m at {resolution} m ({} × {} cells): {} rooms with a door, {} closed, \
                 {} open-plan halls, {} desks and cabinets",
                grid.width, grid.height, report.rooms, report.closed_rooms, report.halls, report.furniture
            );
            println!("wrote {} (read it with sstg map info {})", yaml.display(), yaml.display());
            Ok(ExitCode::SUCCESS)
        }
        MapCommand::Geodesic { mesh, pairs, out, snap } => geodesic(mesh, pairs, out.as_deref(), *snap),
        MapCommand::Sample { mesh, count, seed, largest_island } => {
            let (mesh, _, _) = mesh.load()?;
            let stdout = std::io::stdout();
            let mut w = stdout.lock();
            writeln!(w, "x,y,z")?;
            for loc in mesh.sample(*count, *seed, *largest_island) {
                writeln!(w, "{},{},{}", loc.point.x, loc.point.y, loc.point.z)?;
            }
            Ok(ExitCode::SUCCESS)
        }
        MapCommand::Topology { mesh: args, out, scene, seed, cover_radius, pool_size, max_nodes, asymmetric } => {
            let (mesh, _, _) = args.load()?;
            let params = TopologyParams {
                seed: *seed,
                cover_radius_m: *cover_radius,
                pool_size: *pool_size,
                max_nodes: *max_nodes,
                asymmetric_neighbors: *asymmetric,
                ..Default::default()
            };
            let started = Instant::now();
            let topo = build_topology(&mesh, &params);
            let secs = started.elapsed().as_secs_f64();
            let scene_id = scene.clone().unwrap_or_else(|| scene_from_path(&args.map));
            write_topology(out, &scene_id, &mesh, &topo, &params)?;
            println!(
                "{scene_id}: {} nodes of at most {}, {} edges ({} geodesic queries), empirical cover radius {:.4} m, \
                 pool {} over {:.0} m²; {:.2} s",
                topo.nodes.len(),
                topo.max_nodes,
                topo.edges.len(),
                topo.geodesic_calls,
                topo.cover_radius_m,
                topo.pool.len(),
                topo.area_m2,
                secs
            );
            for w in topo.warnings() {
                eprintln!("{}{scene_id}: {w}", sstg_stage_api::WARNING);
            }
            println!("wrote {}/nodes and {}/edges", out.display(), out.display());
            Ok(ExitCode::SUCCESS)
        }
        MapCommand::Render { mesh: args, out, topology, px_per_m } => {
            let (mesh, _, _) = args.load()?;
            let mut overlay = sstg_nav::render::Overlay::default();
            if *topology {
                let topo = build_topology(&mesh, &TopologyParams::default());
                overlay.nodes = topo.nodes.iter().map(|n| n.point).collect();
                overlay.edges =
                    topo.edges.iter().map(|e| (topo.nodes[e.source].point, topo.nodes[e.target].point)).collect();
            }
            let (w, h) = sstg_nav::render::render_png(&mesh, &overlay, *px_per_m, out)?;
            println!("wrote {} ({w}x{h} px)", out.display());
            Ok(ExitCode::SUCCESS)
        }
        MapCommand::Bench { mesh, pairs, grid } => bench(mesh, *pairs, *grid),
    }
}

fn scene_from_path(path: &Path) -> String {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("map");
    stem.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' { c } else { '_' }).collect()
}

fn info(args: &MeshArgs) -> Result<ExitCode> {
    let (mesh, source, secs) = args.load()?;
    println!("map: {}", args.map.display());
    match &source {
        Source::MapServer(r) => println!(
            "source: map_server occupancy map; free cells {} -> {} after specks ({} dropped) and a {} m agent radius; {} regions, {} boundary vertices",
            r.free_cells_in, r.free_cells_out, r.speck_cells_dropped, args.agent_radius, r.regions, r.boundary_vertices
        ),
        Source::Habitat(r) => println!(
            "source: Habitat navmesh, MSET v{}, {} tiles, {} polygons ({} off-mesh skipped), agent radius {:?}",
            r.version, r.tiles, r.polygons, r.off_mesh_skipped, r.agent_radius_m
        ),
        Source::FloorPlan { floors, stairs } => {
            println!("source: floor plan, {floors} floors, {stairs} stairs, agent radius {} m", args.agent_radius);
        }
    }
    let (lo, hi) = mesh.bounds();
    println!("floors: {}", mesh.layers().len());
    for (i, l) in mesh.layers().iter().enumerate() {
        println!(
            "  layer {i}: floor {} at z {:.2} m, {} triangles, {} search polygons, {:.2} m²",
            l.floor,
            l.z_m,
            l.triangles().len(),
            l.polygon_count(),
            l.area_m2()
        );
    }
    println!("connectors: {}", mesh.connectors().len());
    println!("bounds: ({:.2}, {:.2}, {:.2}) to ({:.2}, {:.2}, {:.2}) m", lo.x, lo.y, lo.z, hi.x, hi.y, hi.z);
    println!("navigable area: {:.2} m²", mesh.area_m2());
    let mut islands = mesh.islands();
    islands.sort_by(|a, b| b.area_m2.total_cmp(&a.area_m2));
    println!("islands: {} (largest {:.2} m²)", islands.len(), islands.first().map_or(0.0, |i| i.area_m2));
    println!("build time: {secs:.3} s");
    Ok(ExitCode::SUCCESS)
}

fn geodesic(args: &MeshArgs, pairs: &Path, out: Option<&Path>, snap: Option<f64>) -> Result<ExitCode> {
    let (mesh, _, _) = args.load()?;
    let text = std::fs::read_to_string(pairs).with_context(|| format!("reading {}", pairs.display()))?;
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        bail!("{} is empty; expected a header ax,ay,az,bx,by,bz", pairs.display())
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |n: &str| names.iter().position(|c| *c == n);
    let cols: Vec<usize> = ["ax", "ay", "az", "bx", "by", "bz"]
        .iter()
        .map(|n| {
            col(n).with_context(|| {
                format!("{}: header has no column {n:?} (expected ax,ay,az,bx,by,bz)", pairs.display())
            })
        })
        .collect::<Result<_>>()?;
    let mut output = String::from("ax,ay,az,bx,by,bz,geodesic_m\n");
    for (n, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let v: Vec<f64> = cols
            .iter()
            .map(|&c| {
                let field = fields.get(c).copied().unwrap_or("");
                field
                    .parse::<f64>()
                    .with_context(|| format!("{} line {}: {field:?} is not a number", pairs.display(), n + 1))
            })
            .collect::<Result<_>>()?;
        let (a, b) = (Point3::new(v[0], v[1], v[2]), Point3::new(v[3], v[4], v[5]));
        let place = |p: &Point3<f64>, which: &str| -> Result<sstg_nav::Location> {
            let loc = match snap {
                Some(r) => mesh.snap(p, r),
                None => mesh.locate(p),
            };
            loc.with_context(|| {
                format!(
                    "{} line {}: point {which} ({}, {}, {}) is not on the navmesh{}",
                    pairs.display(),
                    n + 1,
                    p.x,
                    p.y,
                    p.z,
                    if snap.is_some() { " within the snap distance" } else { "; pass --snap METRES to snap it" }
                )
            })
        };
        let (la, lb) = (place(&a, "a")?, place(&b, "b")?);
        let d = mesh.geodesic_between(&la, &lb).map(|d| format!("{d:.6}")).unwrap_or_default();
        let _ = writeln!(output, "{},{},{},{},{},{},{d}", v[0], v[1], v[2], v[3], v[4], v[5]);
    }
    match out {
        Some(path) => {
            sstg_core::fsx::write_atomic(path, output.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
        }
        None => print!("{output}"),
    }
    Ok(ExitCode::SUCCESS)
}

fn write_topology(
    out: &Path,
    scene_id: &str,
    mesh: &sstg_nav::NavMesh,
    topo: &sstg_nav::topology::Topology,
    params: &TopologyParams,
) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let (nodes, edges) = sstg_stages::topology::rows(scene_id, params.seed, mesh, topo);
    sstg_tables::io::write_table(out, &nodes)?;
    sstg_tables::io::write_table(out, &edges)?;
    Ok(())
}

/// The median (the upper one of an even count; NaN when empty).
pub(crate) fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() { f64::NAN } else { v[v.len() / 2] }
}

/// Up to `pairs` short query pairs, within 3.84 m straight line (as topology edges and fusion make), from the
/// first 4,000 points of `pool`.
pub(crate) fn short_pairs(pool: &[sstg_nav::Location], pairs: usize) -> Vec<(sstg_nav::Location, sstg_nav::Location)> {
    let mut near = Vec::new();
    let head = &pool[..pool.len().min(4000)];
    for (i, a) in head.iter().enumerate() {
        for b in &head[i + 1..] {
            if near.len() == pairs {
                return near;
            }
            if (a.point - b.point).norm() <= 3.84 {
                near.push((*a, *b));
            }
        }
    }
    near
}

fn bench(args: &MeshArgs, pairs: usize, grid: bool) -> Result<ExitCode> {
    let (mesh, _, build_s) = args.load()?;
    println!(
        "build: {build_s:.3} s, {} triangles, {:.1} m², {} islands",
        mesh.layers().iter().map(|l| l.triangles().len()).sum::<usize>(),
        mesh.area_m2(),
        mesh.islands().len()
    );
    match mesh.corner_graph() {
        Some(g) => println!(
            "corner graph: {} nodes, {} edges, {}, built in {:.3} s, {:.1} MiB",
            g.nodes(),
            g.edges(),
            distances_kind(g),
            g.build_seconds(),
            g.bytes() as f64 / (1024.0 * 1024.0)
        ),
        None => println!(
            "corner graph: none (a surface with heights, more than {} corners, or hub labels over their memory \
             bound); polyanya answers",
            sstg_nav::mesh::MAX_GRAPH_NODES
        ),
    }
    let pool = mesh.sample(20 * pairs.max(1), 1, true);
    let near = short_pairs(&pool, pairs);
    let started = Instant::now();
    let mut found = 0;
    for (a, b) in &near {
        found += usize::from(mesh.geodesic_between(a, b).is_some());
    }
    let short_s = started.elapsed().as_secs_f64();
    println!(
        "short queries (<= 3.84 m straight line): {} in {:.3} s = {:.0} queries/s on one core ({} reachable)",
        near.len(),
        short_s,
        near.len() as f64 / short_s,
        found
    );
    // Long queries: random pairs across the largest island.
    let started = Instant::now();
    let mut times = Vec::new();
    let mut lengths = Vec::new();
    for w in pool.chunks(2).take(pairs) {
        if w.len() < 2 {
            break;
        }
        let t = Instant::now();
        let d = mesh.geodesic_between(&w[0], &w[1]);
        times.push(t.elapsed().as_secs_f64() * 1e6);
        if let Some(d) = d {
            lengths.push(d);
        }
    }
    println!(
        "long queries (random pairs): median {:.1} µs, mean length {:.2} m over {} pairs ({:.3} s)",
        median(times),
        lengths.iter().sum::<f64>() / lengths.len().max(1) as f64,
        lengths.len(),
        started.elapsed().as_secs_f64()
    );
    search_comparison(&mesh, &pool, pairs);
    one_to_many(&mesh, &pool);
    if grid {
        grid_comparison(args, &mesh, pairs)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// How a corner graph holds its distances, for a report.
pub(crate) fn distances_kind(g: &sstg_nav::CornerGraph) -> String {
    match g.mean_label() {
        Some(mean) => format!("hub labels ({mean:.0} hubs a node)"),
        None => "all-pairs table".to_owned(),
    }
}

/// The path engine (polyanya) on the same long pairs: its speed, and how often the corner graph finds a
/// shorter path (polyanya is not always optimal on real maps; the corner graph is checked against a brute force).
fn search_comparison(mesh: &NavMesh, pool: &[sstg_nav::Location], pairs: usize) {
    if mesh.corner_graph().is_none() {
        return;
    }
    let started = Instant::now();
    let (mut times, mut shorter, mut worst, mut compared) = (Vec::new(), 0, 0.0f64, 0);
    for w in pool.chunks(2).take(pairs) {
        if w.len() < 2 {
            break;
        }
        let t = Instant::now();
        let theirs = mesh.search_geodesic_between(&w[0], &w[1]);
        times.push(t.elapsed().as_secs_f64() * 1e6);
        if let (Some(e), Some(c)) = (theirs, mesh.geodesic_between(&w[0], &w[1])) {
            compared += 1;
            if c < e - 1e-6 * e - 2e-5 {
                shorter += 1;
                worst = worst.max(100.0 * (e / c - 1.0));
            }
        }
    }
    println!(
        "path engine (polyanya) on the same pairs: median {:.1} µs; the corner graph is shorter on {shorter} of \
         {compared} (polyanya longer by up to {worst:.2} %) ({:.3} s)",
        median(times),
        started.elapsed().as_secs_f64()
    );
}

/// How long one part of `sstg map bench` may take before it reports what it measured so far.
const PART_BUDGET_S: f64 = 20.0;

/// One source to many targets: a distance field from the source, then each target. On a map with no corner graph
/// every target is a search of its own, so the part stops after [`PART_BUDGET_S`] and reports the targets done.
fn one_to_many(mesh: &NavMesh, pool: &[sstg_nav::Location]) {
    let sources = pool.len().min(20);
    let targets = &pool[sources..];
    let started = Instant::now();
    let (mut reached, mut done, mut sources_done) = (0usize, 0usize, 0usize);
    'sources: for s in &pool[..sources] {
        let field = mesh.distance_field(std::slice::from_ref(s));
        sources_done += 1;
        for chunk in targets.chunks(256) {
            reached += chunk.iter().filter(|t| field.to(mesh, t).is_some()).count();
            done += chunk.len();
            if started.elapsed().as_secs_f64() > PART_BUDGET_S {
                break 'sources;
            }
        }
    }
    let s = started.elapsed().as_secs_f64();
    let stopped = if done < sources * targets.len() {
        format!("; stopped after {PART_BUDGET_S} s, {done} of {} targets", sources * targets.len())
    } else {
        String::new()
    };
    println!(
        "one-to-many: {sources_done} sources × {} targets in {s:.3} s = {:.0} targets/s on one core ({reached} reachable; \
         each target's visible corners computed once, then cached{stopped})",
        targets.len(),
        done as f64 / s
    );
}

/// Exact geodesics against a 16-connected grid Dijkstra between the same free-cell centres.
fn grid_comparison(args: &MeshArgs, mesh: &NavMesh, pairs: usize) -> Result<()> {
    let (yaml, grid) =
        sstg_nav::build::occupancy::read_map(&args.map).context("--grid needs a map_server .yaml map")?;
    let params = RasterParams {
        agent_radius_m: args.agent_radius,
        min_region_area_m2: args.min_region_area,
        ..Default::default()
    };
    let mut mask = grid.free_mask(yaml.free_thresh);
    sstg_nav::build::raster::prepare(&mut mask, &params);
    let res = mask.resolution_m;
    let cell = |q: &Point3<f64>| {
        (((q.x - mask.origin[0]) / res).floor() as i64, ((q.y - mask.origin[1]) / res).floor() as i64)
    };
    let centre = |c: (i64, i64)| {
        Point3::new(mask.origin[0] + (c.0 as f64 + 0.5) * res, mask.origin[1] + (c.1 as f64 + 0.5) * res, 0.0)
    };
    // One grid search and one exact distance field per source, each answering many targets: the comparison
    // finishes on a large building, where a search per pair would not.
    let sources = pairs.clamp(1, 50);
    let per_source = pairs.div_ceil(sources);
    let pts = mesh.sample(sources + 4 * pairs, 5, true);
    let (heads, tails) = pts.split_at(sources.min(pts.len()));
    let mut excess = Vec::new();
    let started = Instant::now();
    let (w, h) = (mask.width as i64, mask.height as i64);
    for (k, s) in heads.iter().enumerate() {
        let cs = cell(&s.point);
        let Some(ls) = mesh.locate(&centre(cs)) else { continue };
        let Some(grid_field) = sstg_nav::grid::dijkstra16_field(&mask, cs) else { continue };
        let exact_field = mesh.distance_field(std::slice::from_ref(&ls));
        let mut taken = 0;
        for t in tails.iter().skip(k).step_by(sources) {
            if taken == per_source || excess.len() >= pairs {
                break;
            }
            let ct = cell(&t.point);
            if ct.0 < 0 || ct.1 < 0 || ct.0 >= w || ct.1 >= h {
                continue;
            }
            let g = grid_field[(ct.1 * w + ct.0) as usize];
            let Some(lt) = mesh.locate(&centre(ct)) else { continue };
            let Some(exact) = exact_field.to(mesh, &lt) else { continue };
            if g.is_finite() && exact >= 2.0 {
                excess.push(100.0 * (g / exact - 1.0));
                taken += 1;
            }
        }
    }
    let n = excess.len().max(1) as f64;
    let mean = excess.iter().sum::<f64>() / n;
    let max = excess.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = excess.iter().copied().fold(f64::INFINITY, f64::min);
    println!(
        "16-connected grid vs exact over {} pairs from {sources} sources (>= 2 m, same cell centres; one grid search and \
         one distance field per source): mean {mean:+.2} %, median {:+.2} %, min {min:+.2} %, max {max:+.2} % ({:.1} s)",
        excess.len(),
        median(excess.clone()),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
