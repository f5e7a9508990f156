//! `sstg bench scale`: the navigable-space machinery against the size of the building, on generated office
//! floors (`sstg map generate`) from a house to a campus: navmesh build, corner graph (an all-pairs table or
//! hub labels), short, long and one-to-many geodesics, and the topology with its derived pool and node cap. One
//! Markdown table, for `tests/bench_scale.sh` to write into docs/measurements.md.

use std::process::ExitCode;
use std::time::Instant;

use anyhow::Result;
use sstg_nav::build::office::{OfficeParams, office_floor};
use sstg_nav::build::raster::RasterParams;
use sstg_nav::topology::{TopologyParams, build_topology};
use sstg_pipeline::memory;

use super::map::median;

/// How long the one-to-many measurement of one size may take before it reports the targets it did.
const ONE_TO_MANY_BUDGET_S: f64 = 10.0;

/// Footprints as `WxD` in metres (e.g. `25x20`).
fn footprint(text: &str) -> Result<(f64, f64)> {
    let bad = || anyhow::anyhow!("--sizes {text:?}: expected WIDTHxDEPTH in metres, e.g. 150x110");
    let (w, d) = text.split_once('x').ok_or_else(bad)?;
    Ok((w.trim().parse().map_err(|_| bad())?, d.trim().parse().map_err(|_| bad())?))
}

pub fn run(sizes: &[String], pairs: usize, seed: u64) -> Result<ExitCode> {
    let sizes: Vec<(f64, f64)> = sizes.iter().map(|s| footprint(s)).collect::<Result<_>>()?;
    println!(
        "| footprint | navigable m² | boundary vertices | navmesh build, s | corner graph: nodes, distances, build \
         s, MiB | short queries/s | long query median: new points, known points (mean length) | one-to-many \
         targets/s | topology: pool, nodes, cover radius, s | peak MiB |"
    );
    println!("|---|---:|---:|---:|---|---:|---|---:|---|---:|");
    for (w, d) in sizes {
        eprintln!("scale: {w} × {d} m");
        let reset = memory::reset_peak();
        let (grid, _) = office_floor(&OfficeParams { width_m: w, depth_m: d, seed, ..Default::default() })?;
        let t = Instant::now();
        let (mesh, raster) = grid.build(0.196, &RasterParams::default(), "office")?;
        let build_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let graph = match mesh.corner_graph() {
            Some(g) => format!(
                "{}, {}, {:.2}, {:.0}",
                g.nodes(),
                super::map::distances_kind(g),
                t.elapsed().as_secs_f64(),
                g.bytes() as f64 / (1024.0 * 1024.0)
            ),
            None => "none (polyanya answers)".to_owned(),
        };
        let pool = mesh.sample(4 * pairs.max(1) + 20, 1, true);
        let near = super::map::short_pairs(&pool, pairs);
        let t = Instant::now();
        for (a, b) in &near {
            std::hint::black_box(mesh.geodesic_between(a, b));
        }
        let short = near.len() as f64 / t.elapsed().as_secs_f64();
        // Long pairs between points no query has seen (what each end sees is found for the first time), then
        // the same pairs twice more: the second time keeps what each end sees, the third is the steady state
        // of points asked about again and again (the method's fixed candidates and nodes), which is reported.
        let long_pool = mesh.sample(2 * pairs.max(1), 2, true);
        let (mut cold, mut again, mut kept, mut lengths) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for times in [&mut cold, &mut again, &mut kept] {
            lengths.clear();
            for p in long_pool.chunks(2) {
                if let [a, b] = p {
                    let t = Instant::now();
                    let g = mesh.geodesic_between(a, b);
                    times.push(t.elapsed().as_secs_f64() * 1e6);
                    lengths.extend(g);
                }
            }
        }
        let mean_length = lengths.iter().sum::<f64>() / lengths.len().max(1) as f64;
        let (sources, targets) = pool.split_at(20.min(pool.len()));
        let t = Instant::now();
        let mut done = 0usize;
        'sources: for s in sources {
            let field = mesh.distance_field(std::slice::from_ref(s));
            for chunk in targets.chunks(64) {
                for b in chunk {
                    std::hint::black_box(field.to(&mesh, b));
                }
                done += chunk.len();
                if t.elapsed().as_secs_f64() > ONE_TO_MANY_BUDGET_S {
                    break 'sources;
                }
            }
        }
        let one_to_many = done as f64 / t.elapsed().as_secs_f64();
        let t = Instant::now();
        let topo = build_topology(&mesh, &TopologyParams::default());
        let topo_s = t.elapsed().as_secs_f64();
        for warning in topo.warnings() {
            eprintln!("{}{w} × {d} m: {warning}", sstg_stage_api::WARNING);
        }
        let peak = if reset { memory::peak_bytes() } else { None };
        println!(
            "| {w} × {d} m | {:.0} | {} | {build_s:.2} | {graph} | {short:.0} | {:.1} µs, {:.1} µs ({mean_length:.0} m) | \
             {one_to_many:.0} | {}, {}, {:.2} m, {topo_s:.2} | {} |",
            mesh.area_m2(),
            raster.boundary_vertices,
            median(cold),
            median(kept),
            topo.pool.len(),
            topo.nodes.len(),
            topo.cover_radius_m,
            memory::mib(peak)
        );
    }
    Ok(ExitCode::SUCCESS)
}
