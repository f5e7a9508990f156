//! Geodesics are exact: known shortest paths by hand, random pairs against an independent brute-force
//! visibility-graph search, the real Willow Garage SLAM map against a 16-connected grid, and topology cover.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BinaryHeap;
use std::path::PathBuf;

use nalgebra::Point3;
use sstg_nav::NavMesh;
use sstg_nav::build::floorplan::{Floor, FloorPlan, FloorPlanParams, Stair};
use sstg_nav::build::raster::RasterParams;

fn exact_params() -> FloorPlanParams {
    // No inflation and boundaries on the 5 cm grid: the mesh is exactly the plan.
    FloorPlanParams { raster: RasterParams { agent_radius_m: 0.0, ..Default::default() }, ..Default::default() }
}

fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<[f64; 2]> {
    vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
}

fn p(x: f64, y: f64) -> Point3<f64> {
    Point3::new(x, y, 0.0)
}

fn assert_close(got: f64, want: f64, what: &str) {
    assert!(((got - want) / want).abs() < 1e-3, "{what}: geodesic {got} vs true {want}");
}

fn doorway_plan() -> FloorPlan {
    // Two rooms split by a 0.2 m wall at x = 4, a 1 m door at y in [2, 3].
    FloorPlan::single(Floor {
        z_m: 0.0,
        outer: rect(0.0, 0.0, 8.2, 5.0),
        holes: vec![rect(4.0, 0.0, 4.2, 2.0), rect(4.0, 3.0, 4.2, 5.0)],
    })
}

fn u_wall_plan() -> FloorPlan {
    FloorPlan::single(Floor {
        z_m: 0.0,
        outer: rect(0.0, 0.0, 10.0, 10.0),
        holes: vec![rect(3.0, 3.0, 7.0, 3.2), rect(3.0, 3.2, 3.2, 7.0), rect(6.8, 3.2, 7.0, 7.0)],
    })
}

/// Straight line: √(8² + 4²) = 8.9443 m.
#[test]
fn straight_line() {
    let mesh = FloorPlan::single(Floor { z_m: 0.0, outer: rect(0.0, 0.0, 10.0, 6.0), holes: vec![] })
        .build(&exact_params())
        .unwrap();
    assert_close(mesh.geodesic(&p(1.0, 1.0), &p(9.0, 5.0)).unwrap().unwrap(), 80f64.sqrt(), "straight");
}

/// Around one corner of an L-shaped room: via (2, 2), √10 + √10 = 6.3246 m.
#[test]
fn around_one_corner() {
    let outer = vec![[0.0, 0.0], [6.0, 0.0], [6.0, 2.0], [2.0, 2.0], [2.0, 6.0], [0.0, 6.0]];
    let mesh = FloorPlan::single(Floor { z_m: 0.0, outer, holes: vec![] }).build(&exact_params()).unwrap();
    assert_close(mesh.geodesic(&p(5.0, 1.0), &p(1.0, 5.0)).unwrap().unwrap(), 2.0 * 10f64.sqrt(), "corner");
}

/// Through a doorway: via the door's lower corners (4, 2) and (4.2, 2): √10 + 0.2 + √(2.8² + 1) = 6.3355 m.
#[test]
fn through_a_doorway() {
    let mesh = doorway_plan().build(&exact_params()).unwrap();
    let want = 10f64.sqrt() + 0.2 + (2.8f64 * 2.8 + 1.0).sqrt();
    assert_close(mesh.geodesic(&p(1.0, 1.0), &p(7.0, 1.0)).unwrap().unwrap(), want, "doorway");
}

/// Out of a U: from inside (5, 4) over the left arm's top (3.2, 7), (3, 7), down its outside to (3, 3),
/// then to (5, 1): √(1.8² + 3²) + 0.2 + 4 + √8 = 10.5270 m.
#[test]
fn around_a_u_shaped_wall() {
    let mesh = u_wall_plan().build(&exact_params()).unwrap();
    let want = (1.8f64 * 1.8 + 9.0).sqrt() + 0.2 + 4.0 + 8f64.sqrt();
    assert_close(mesh.geodesic(&p(5.0, 4.0), &p(5.0, 1.0)).unwrap().unwrap(), want, "U");
}

/// Two 10 × 4 m floors, 3 m apart, joined by a stair from (8, 2) below to (5, 2) above.
fn two_floors() -> FloorPlan {
    FloorPlan {
        floors: vec![
            Floor { z_m: 0.0, outer: rect(0.0, 0.0, 10.0, 4.0), holes: vec![] },
            Floor { z_m: 3.0, outer: rect(0.0, 0.0, 10.0, 4.0), holes: vec![] },
        ],
        stairs: vec![Stair { lower: 0, bottom: [8.0, 2.0], upper: 1, top: [5.0, 2.0] }],
    }
}

/// Between floors over a stair from (8, 2) at z 0 to (5, 2) at z 3: 7 + √(3² + 3²) + 4 = 15.2426 m, and the
/// path climbs.
#[test]
fn between_floors_over_a_stair() {
    let plan = two_floors();
    let mesh = plan.build(&exact_params()).unwrap();
    assert_eq!(mesh.islands().len(), 1, "the stair joins the floors");
    let (a, b) = (Point3::new(1.0, 2.0, 0.0), Point3::new(1.0, 2.0, 3.0));
    let want = 7.0 + 18f64.sqrt() + 4.0;
    assert_close(mesh.geodesic(&a, &b).unwrap().unwrap(), want, "stair");
    let path = mesh.path(&a, &b).unwrap().unwrap();
    assert!(path.iter().any(|q| q.z == 3.0) && path[0].z == 0.0);
    // Without the stair the floors are separate islands and the query is unreachable, not an error.
    let apart = FloorPlan { stairs: vec![], ..plan }.build(&exact_params()).unwrap();
    assert_eq!(apart.geodesic(&a, &b).unwrap(), None);
}

/// An independent shortest path: Dijkstra on the visibility graph of the mesh's boundary vertices.
fn brute_force(mesh: &NavMesh, a: Point3<f64>, b: Point3<f64>) -> Option<f64> {
    let boundary = mesh.boundary_edges();
    let mut points = vec![a, b];
    for (_, u, v) in &boundary {
        for q in [u, v] {
            if !points.iter().any(|x| (x - q).norm() < 1e-9) {
                points.push(*q);
            }
        }
    }
    let orient =
        |o: &Point3<f64>, s: &Point3<f64>, t: &Point3<f64>| (s.x - o.x) * (t.y - o.y) - (s.y - o.y) * (t.x - o.x);
    let visible = |s: &Point3<f64>, t: &Point3<f64>| {
        for (_, u, v) in &boundary {
            let (d1, d2, d3, d4) = (orient(u, v, s), orient(u, v, t), orient(s, t, u), orient(s, t, v));
            if d1 * d2 < -1e-12 && d3 * d4 < -1e-12 {
                return false;
            }
        }
        // Split the segment at every boundary vertex it passes through; each piece's midpoint must be free.
        let len2 = (t - s).norm_squared();
        let mut cuts = vec![0.0, 1.0];
        for (_, u, v) in &boundary {
            for q in [u, v] {
                let f = (q - s).dot(&(t - s)) / len2;
                if f > 0.0 && f < 1.0 && orient(s, t, q).abs() < 1e-9 * len2.sqrt() {
                    cuts.push(f);
                }
            }
        }
        cuts.sort_by(f64::total_cmp);
        cuts.windows(2).all(|w| mesh.is_navigable(&(s + (t - s) * f64::midpoint(w[0], w[1]))))
    };
    let n = points.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut heap = BinaryHeap::new();
    dist[0] = 0.0;
    heap.push((std::cmp::Reverse(0u64), 0usize));
    while let Some((std::cmp::Reverse(dk), u)) = heap.pop() {
        let d = f64::from_bits(dk);
        if d > dist[u] {
            continue;
        }
        if u == 1 {
            return Some(d);
        }
        for v in 0..n {
            if v != u && visible(&points[u], &points[v]) {
                let nd = d + (points[v] - points[u]).norm();
                if nd < dist[v] {
                    dist[v] = nd;
                    heap.push((std::cmp::Reverse(nd.to_bits()), v));
                }
            }
        }
    }
    None
}

#[test]
fn random_pairs_match_a_brute_force_visibility_graph() {
    for (name, plan) in [("doorway", doorway_plan()), ("u_wall", u_wall_plan())] {
        let mesh = plan.build(&exact_params()).unwrap();
        let pts = mesh.sample(80, 11, true);
        for pair in pts.chunks(2) {
            let (a, b) = (pair[0].point, pair[1].point);
            let ours = mesh.geodesic(&a, &b).unwrap().unwrap();
            let theirs = brute_force(&mesh, a, b).unwrap();
            assert!(ours >= (a - b).norm() - 1e-6, "{name}: shorter than the straight line");
            assert!(
                (ours - theirs).abs() <= 1e-3 * theirs.max(0.01),
                "{name}: {a} -> {b}: ours {ours}, brute force {theirs}"
            );
        }
    }
}

fn willow() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/maps/willow/willow.yaml")
}

/// The real SLAM map: it builds, and exact geodesics are never longer than a 16-connected grid Dijkstra
/// between the same free cells, which comes out a few percent longer on average (NAVIGATION.md: +2–3 %).
#[test]
fn willow_geodesics_against_a_16_connected_grid() {
    let (yaml, grid) = sstg_nav::build::occupancy::read_map(&willow()).unwrap();
    let params = RasterParams::default();
    let (mesh, _) = grid.build(yaml.free_thresh, &params, "willow").unwrap();
    assert!(mesh.area_m2() > 500.0 && !mesh.islands().is_empty());
    // The same free cells the mesh was built from, after specks and inflation.
    let mut mask = grid.free_mask(yaml.free_thresh);
    sstg_nav::build::raster::prepare(&mut mask, &params);
    let (w, h, res) = (mask.width as i64, mask.height as i64, mask.resolution_m);
    let free = |x: i64, y: i64| x >= 0 && y >= 0 && x < w && y < h && mask.free[(y * w + x) as usize];
    let pts = mesh.sample(126, 3, true);
    let cell = |q: &Point3<f64>| {
        (((q.x - mask.origin[0]) / res).floor() as i64, ((q.y - mask.origin[1]) / res).floor() as i64)
    };
    let centre = |c: (i64, i64)| {
        Point3::new(mask.origin[0] + (c.0 as f64 + 0.5) * res, mask.origin[1] + (c.1 as f64 + 0.5) * res, 0.0)
    };
    // Six sources, each with one grid search to all its targets (the field equals a search per pair: grid.rs).
    let (sources, targets) = pts.split_at(6);
    let mut ratios = Vec::new();
    for (k, s) in sources.iter().enumerate() {
        let ca = cell(&s.point);
        let Some(field) = sstg_nav::grid::dijkstra16_field(&mask, ca) else { continue };
        for t in targets.iter().skip(k).step_by(sources.len()) {
            let cb = cell(&t.point);
            if !free(cb.0, cb.1) {
                continue;
            }
            let g = field[(cb.1 * w + cb.0) as usize];
            let (a, b) = (centre(ca), centre(cb));
            let Some(exact) = mesh.geodesic(&a, &b).ok().flatten() else { continue };
            if exact < 2.0 || !g.is_finite() {
                continue;
            }
            assert!(g >= exact * (1.0 - 0.01), "grid {g} shorter than exact {exact}");
            ratios.push(g / exact - 1.0);
        }
    }
    assert!(ratios.len() >= 20, "too few comparable pairs: {}", ratios.len());
    let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
    assert!((0.0..0.05).contains(&mean), "grid excess {mean}");
}

/// Topology on Willow: every pool point within 0.8 m of a node (the inclusive stop rule), nested order.
#[test]
fn willow_topology_covers_the_pool() {
    let (mesh, _) = sstg_nav::build::occupancy::build_from_yaml(&willow(), &RasterParams::default()).unwrap();
    let params =
        sstg_nav::topology::TopologyParams { pool_size: sstg_nav::topology::Count::Fixed(3000), ..Default::default() };
    let topo = sstg_nav::topology::build_topology(&mesh, &params);
    assert!(topo.cover_radius_m <= 0.8 + 1e-12);
    for q in &topo.pool {
        assert!(topo.nodes.iter().any(|n| (n.point - q.point).norm() <= 0.8 + 1e-12));
    }
    for e in &topo.edges {
        assert!(
            e.source < e.target && e.euclidean_m <= 2.4 && e.geodesic_m <= 3.84 && e.geodesic_m >= e.euclidean_m - 1e-6
        );
    }
    // The asymmetric test never finds more edges than the symmetric one.
    let asym = sstg_nav::topology::build_edges(
        &mesh,
        &topo.nodes,
        &sstg_nav::topology::TopologyParams { asymmetric_neighbors: true, ..params },
    );
    assert!(asym.0.len() <= topo.edges.len());
}

/// One-to-many, nearest-of-many with pruning, the bounded query, and snapping that prefers the same floor.
#[test]
fn many_nearest_bounded_and_snap_queries() {
    let plan = two_floors();
    let mesh = plan.build(&exact_params()).unwrap();
    let a = Point3::new(1.0, 2.0, 0.0);
    let targets = [Point3::new(4.0, 2.0, 0.0), Point3::new(1.0, 2.0, 3.0), Point3::new(9.0, 2.0, 0.0)];
    let d = mesh.geodesics_from(&a, &targets).unwrap();
    assert!((d[0].unwrap() - 3.0).abs() < 1e-4 && (d[2].unwrap() - 8.0).abs() < 1e-4);
    assert!((d[1].unwrap() - (7.0 + 18f64.sqrt() + 4.0)).abs() < 1e-3);
    // The target straight above is nearest by Euclid but farthest by geodesic.
    let la = mesh.locate(&a).unwrap();
    let locs: Vec<_> = targets.iter().map(|t| mesh.locate(t).unwrap()).collect();
    let (i, best) = mesh.nearest_geodesic(&la, &locs).unwrap();
    assert_eq!(i, 0);
    assert!((best - 3.0).abs() < 1e-4);
    assert_eq!(mesh.geodesic_within(&la, &locs[0], 2.5), None);
    assert!(mesh.geodesic_within(&la, &locs[0], 3.5).is_some());
    assert_eq!(mesh.geodesic_within(&la, &locs[1], 3.84), None, "3 m above but 15 m away");
    // Off the edge of the upper floor at z 2.9: snaps onto the upper floor, not the ground.
    let s = mesh.snap(&Point3::new(5.0, 4.3, 2.9), 0.5).unwrap();
    assert_eq!((s.layer, s.point.z), (1, 3.0));
    assert!(matches!(mesh.geodesics_from(&a, &[Point3::new(20.0, 2.0, 0.0)]), Err(sstg_nav::Error::OffMesh { .. })));
}
