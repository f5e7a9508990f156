//! The corner graph is exact: equal to an independent brute-force visibility graph on crops of the real Willow
//! map, equal to polyanya (the path engine) within 1e-6 relative on the example houses, never longer than it
//! on Willow (where polyanya misses the shortest path on a few percent of long pairs); one-to-many and
//! multi-source fields equal point-to-point queries, and the bounded query agrees with the unbounded one.
//! Hub labels (what a graph above `MAX_CORNER_NODES` keeps instead of the table) give the table's distances
//! on the same meshes, equal the brute force on crops of Willow and of a generated office floor, and on an
//! office floor above the table's limit agree with polyanya.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use nalgebra::Point3;
use sstg_nav::build::floorplan::{FloorPlanParams, example_apartment};
use sstg_nav::build::office::{OfficeParams, office_floor};
use sstg_nav::build::raster::RasterParams;
use sstg_nav::{Location, NavMesh};

fn willow() -> NavMesh {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/maps/willow/willow.yaml");
    sstg_nav::build::occupancy::build_from_yaml(&path, &RasterParams::default()).unwrap().0
}

fn meshes() -> Vec<(&'static str, NavMesh)> {
    let fp = FloorPlanParams::default();
    vec![
        ("willow", willow()),
        ("apartment", example_apartment(false).build(&fp).unwrap()),
        ("apartment2", example_apartment(true).build(&fp).unwrap()),
    ]
}

/// Relative difference, with the path engine's single-precision coordinates as the floor (2e-5 m: 4 ulps of
/// f32 at 40 m from the origin).
fn agree(ours: Option<f64>, theirs: Option<f64>) -> Result<(), String> {
    match (ours, theirs) {
        (None, None) => Ok(()),
        (Some(a), Some(b)) if (a - b).abs() <= 1e-6 * b.max(20.0) => Ok(()),
        other => Err(format!("{other:?}")),
    }
}

/// Whether a plan-view path stays on the mesh: points every 5 mm along each segment are on it, or within
/// 0.1 mm of it (the path engine's single-precision vertices lie that close to the boundary).
fn on_mesh(mesh: &NavMesh, path: &[(usize, [f64; 2])]) -> bool {
    path.windows(2).all(|w| {
        let (s, t) = (w[0].1, w[1].1);
        let steps = ((t[0] - s[0]).hypot(t[1] - s[1]) / 0.005).ceil().max(1.0) as usize;
        (1..steps).all(|k| {
            let f = k as f64 / steps as f64;
            let q = Point3::new(s[0] + (t[0] - s[0]) * f, s[1] + (t[1] - s[1]) * f, 0.0);
            mesh.is_navigable(&q) || mesh.snap(&q, 1e-4).is_some()
        })
    })
}

/// On the example houses the corner graph equals polyanya within 1e-6 relative on every pair. On the real
/// Willow map it is never longer, and where it is shorter (polyanya is not always optimal there: its search
/// misses the best path on a few percent of long pairs) its own path stays on the mesh, so the shorter
/// length is a real path; `corner_graph_equals_a_brute_force_visibility_graph_on_willow_crops` shows it is
/// the shortest.
#[test]
fn corner_graph_against_the_path_engine_on_random_pairs() {
    for (name, mesh) in meshes() {
        let g = mesh.corner_graph().expect("flat meshes have a corner graph");
        assert!(g.nodes() > 0 && g.edges() > 0, "{name}");
        let pts = mesh.sample(if name == "willow" { 400 } else { 1200 }, 17, false);
        let (mut shorter, mut pairs) = (0, 0);
        for pair in pts.chunks(2) {
            let (a, b) = (&pair[0], &pair[1]);
            let ours = mesh.geodesic_between(a, b);
            let theirs = mesh.search_geodesic_between(a, b);
            pairs += 1;
            if agree(ours, theirs).is_ok() {
                continue;
            }
            let (Some(x), Some(y)) = (ours, theirs) else {
                panic!("{name}: {:?} -> {:?}: {ours:?} vs {theirs:?}", a.point, b.point)
            };
            assert!(
                name == "willow" && x < y,
                "{name}: {:?} -> {:?}: corner graph {x}, polyanya {y}",
                a.point,
                b.point
            );
            let path = mesh.corner_path(a, b).unwrap();
            let length: f64 = path.windows(2).map(|w| (w[1].1[0] - w[0].1[0]).hypot(w[1].1[1] - w[0].1[1])).sum();
            assert!((length - x).abs() < 1e-6 * x, "{name}: the path's length {length} is not the geodesic {x}");
            assert!(on_mesh(&mesh, &path), "{name}: {:?} -> {:?}: the shorter path leaves the mesh", a.point, b.point);
            shorter += 1;
        }
        println!("{name}: {pairs} pairs, the corner graph is shorter than polyanya on {shorter}");
        assert!(shorter * 10 <= pairs, "{name}: {shorter} of {pairs} differ");
    }
}

#[test]
fn fields_equal_point_to_point() {
    for (name, mesh) in meshes() {
        let pts: Vec<Location> = mesh.sample(300, 5, false);
        let (sources, targets) = pts.split_at(3);
        let one = mesh.distance_field(&sources[..1]);
        let many = mesh.distance_field(sources);
        for t in targets {
            let single = mesh.geodesic_between(&sources[0], t);
            agree(one.to(&mesh, t), single).unwrap_or_else(|e| panic!("{name}: one-to-many {e}"));
            let nearest = sources.iter().filter_map(|s| mesh.geodesic_between(s, t)).reduce(f64::min);
            agree(many.to(&mesh, t), nearest).unwrap_or_else(|e| panic!("{name}: multi-source {e}"));
            let bounded = mesh.geodesic_within(&sources[0], t, 5.0);
            assert_eq!(bounded.is_some(), single.is_some_and(|d| d <= 5.0), "{name}: bounded query");
        }
    }
}

/// An independent shortest path on a small mesh: Dijkstra over the visibility graph of every boundary vertex,
/// visibility tested against every boundary edge (as in `exactness.rs`, with the matrix computed once).
struct BruteForce {
    points: Vec<Point3<f64>>,
    boundary: Vec<(Point3<f64>, Point3<f64>)>,
    sees: Vec<Vec<bool>>,
}

fn orient(o: &Point3<f64>, s: &Point3<f64>, t: &Point3<f64>) -> f64 {
    (s.x - o.x) * (t.y - o.y) - (s.y - o.y) * (t.x - o.x)
}

impl BruteForce {
    fn new(mesh: &NavMesh) -> Self {
        let boundary: Vec<_> = mesh.boundary_edges().into_iter().map(|(_, u, v)| (u, v)).collect();
        let mut points: Vec<Point3<f64>> = Vec::new();
        for (u, v) in &boundary {
            for q in [u, v] {
                if !points.iter().any(|x| (x - q).norm() < 1e-9) {
                    points.push(*q);
                }
            }
        }
        let mut me = Self { points, boundary, sees: Vec::new() };
        let n = me.points.len();
        me.sees = (0..n)
            .map(|i| (0..n).map(|j| i != j && me.visible(mesh, &me.points[i], &me.points[j])).collect())
            .collect();
        me
    }

    fn visible(&self, mesh: &NavMesh, s: &Point3<f64>, t: &Point3<f64>) -> bool {
        for (u, v) in &self.boundary {
            let (d1, d2, d3, d4) = (orient(u, v, s), orient(u, v, t), orient(s, t, u), orient(s, t, v));
            if d1 * d2 < -1e-12 && d3 * d4 < -1e-12 {
                return false;
            }
        }
        let len2 = (t - s).norm_squared();
        let mut cuts = vec![0.0, 1.0];
        for q in &self.points {
            let f = (q - s).dot(&(t - s)) / len2;
            if f > 0.0 && f < 1.0 && orient(s, t, q).abs() < 1e-9 * len2.sqrt() {
                cuts.push(f);
            }
        }
        cuts.sort_by(f64::total_cmp);
        cuts.windows(2).all(|w| mesh.is_navigable(&(s + (t - s) * f64::midpoint(w[0], w[1]))))
    }

    fn geodesic(&self, mesh: &NavMesh, a: Point3<f64>, b: Point3<f64>) -> Option<f64> {
        if self.visible(mesh, &a, &b) {
            return Some((b - a).norm());
        }
        let n = self.points.len();
        let mut dist: Vec<f64> = self
            .points
            .iter()
            .map(|q| if self.visible(mesh, &a, q) { (q - a).norm() } else { f64::INFINITY })
            .collect();
        let mut done = vec![false; n];
        let mut best = f64::INFINITY;
        let to_b: Vec<f64> = self
            .points
            .iter()
            .map(|q| if self.visible(mesh, q, &b) { (b - q).norm() } else { f64::INFINITY })
            .collect();
        while let Some(u) =
            (0..n).filter(|&i| !done[i] && dist[i].is_finite()).min_by(|&x, &y| dist[x].total_cmp(&dist[y]))
        {
            if dist[u] >= best {
                break;
            }
            done[u] = true;
            best = best.min(dist[u] + to_b[u]);
            for v in 0..n {
                if self.sees[u][v] {
                    let nd = dist[u] + (self.points[v] - self.points[u]).norm();
                    if nd < dist[v] {
                        dist[v] = nd;
                    }
                }
            }
        }
        best.is_finite().then_some(best)
    }
}

/// A `side` × `side` m window of `grid` whose corner is at the fractions (`cx`, `cy`) of its size.
fn crop(
    grid: &sstg_nav::build::occupancy::OccupancyGrid,
    side_m: f64,
    (cx, cy): (f64, f64),
) -> sstg_nav::build::occupancy::OccupancyGrid {
    let cells = (side_m / grid.resolution_m) as usize;
    let (x0, y0) = (((grid.width as f64) * cx) as usize, ((grid.height as f64) * cy) as usize);
    let (w, h) = (cells.min(grid.width - x0), cells.min(grid.height - y0));
    let mut data = Vec::with_capacity(w * h);
    for y in y0..y0 + h {
        data.extend_from_slice(&grid.data[y * grid.width + x0..y * grid.width + x0 + w]);
    }
    sstg_nav::build::occupancy::OccupancyGrid {
        width: w,
        height: h,
        resolution_m: grid.resolution_m,
        origin: [grid.origin[0] + x0 as f64 * grid.resolution_m, grid.origin[1] + y0 as f64 * grid.resolution_m, 0.0],
        data,
    }
}

/// Checks the corner graph of each crop, with its table and with hub labels, against the brute force on
/// `pairs` random pairs; the pairs checked, and how many polyanya gets longer.
fn against_brute_force(crops: &[sstg_nav::build::occupancy::OccupancyGrid], free: f64, pairs: usize) -> (usize, usize) {
    let (mut checked, mut engine_longer) = (0, 0);
    for crop in crops {
        let Ok((mesh, _)) = crop.build(free, &RasterParams::default(), "crop") else { continue };
        let labelled = crop.build(free, &RasterParams::default(), "crop").unwrap().0.with_hub_labels();
        assert!(labelled.corner_graph().unwrap().mean_label().is_some(), "the crop keeps labels");
        let brute = BruteForce::new(&mesh);
        let fresh = mesh.sample(pairs, 4, true);
        for (pair, c) in mesh.sample(2 * pairs, 3, true).chunks(2).zip(&fresh) {
            let (a, b) = (&pair[0], &pair[1]);
            let want = brute.geodesic(&mesh, a.point, b.point);
            // Labels are asked three times: a point asked about for the first time (an ellipse), again (its
            // sight kept, its virtual label made) and a third time (the kept label); then one end known and the
            // other new.
            let asked: Vec<_> = (0..3).map(|_| labelled.geodesic_between(a, b)).collect();
            let known_and_new = (labelled.geodesic_between(a, c), brute.geodesic(&mesh, a.point, c.point));
            assert!(
                agree(known_and_new.0, known_and_new.1).is_ok(),
                "labels, one end known: {:?} -> {:?}: {known_and_new:?}",
                a.point,
                c.point
            );
            for (how, ours) in [
                ("table", mesh.geodesic_between(a, b)),
                ("labels, first", asked[0]),
                ("labels, second", asked[1]),
                ("labels, virtual label kept", asked[2]),
            ] {
                match (ours, want) {
                    (Some(x), Some(y)) => assert!(
                        (x - y).abs() <= 1e-6 * y + 2e-5,
                        "{how}: {:?} -> {:?}: ours {x}, brute force {y}",
                        a.point,
                        b.point
                    ),
                    other => panic!("{how}: {:?} -> {:?}: {other:?}", a.point, b.point),
                }
            }
            if let (Some(e), Some(y)) = (mesh.search_geodesic_between(a, b), want) {
                engine_longer += usize::from(e > y + 1e-6 * y + 2e-5);
            }
            checked += 1;
        }
    }
    (checked, engine_longer)
}

/// Crops of the real Willow map (12 × 12 m windows), each small enough for the brute force: the corner graph,
/// with its table and with labels, equals it on every pair (the path engine, polyanya, is reported, not
/// asserted: it is not always optimal).
#[test]
fn corner_graph_equals_a_brute_force_visibility_graph_on_willow_crops() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/maps/willow/willow.yaml");
    let (yaml, grid) = sstg_nav::build::occupancy::read_map(&path).unwrap();
    let crops: Vec<_> =
        [(0.3, 0.3), (0.45, 0.45), (0.5, 0.2), (0.25, 0.55)].into_iter().map(|at| crop(&grid, 12.0, at)).collect();
    let (checked, engine_longer) = against_brute_force(&crops, yaml.free_thresh, 40);
    assert!(checked >= 120, "only {checked} pairs checked");
    println!("{checked} pairs: the corner graph equals the brute force on all; polyanya is longer on {engine_longer}");
}

/// The generated office floor (`sstg map generate`'s, with its ragged laser-map walls): crops of it against
/// the brute force, table and labels alike.
#[test]
fn corner_graph_equals_a_brute_force_visibility_graph_on_office_crops() {
    let params = OfficeParams { width_m: 60.0, depth_m: 40.0, ..Default::default() };
    let (grid, _) = office_floor(&params).unwrap();
    let crops: Vec<_> =
        [(0.1, 0.1), (0.4, 0.3), (0.7, 0.5), (0.2, 0.6)].into_iter().map(|at| crop(&grid, 7.0, at)).collect();
    let (checked, engine_longer) = against_brute_force(&crops, 0.196, 30);
    assert!(checked >= 100, "only {checked} pairs checked");
    println!("{checked} office pairs: equal to the brute force on all; polyanya is longer on {engine_longer}");
}

/// Hub labels hold the table's distances: on Willow and the example houses, a labelled graph's geodesics,
/// bounded geodesics, fields and paths equal the table graph's (to rounding: a label sums a path in two
/// halves), and its paths measure their geodesic and stay on the mesh.
#[test]
fn hub_labels_equal_the_all_pairs_table() {
    let fp = FloorPlanParams::default();
    let labelled = [
        willow().with_hub_labels(),
        example_apartment(false).build(&fp).unwrap().with_hub_labels(),
        example_apartment(true).build(&fp).unwrap().with_hub_labels(),
    ];
    for ((name, mesh), with_labels) in meshes().into_iter().zip(&labelled) {
        let g = with_labels.corner_graph().unwrap();
        assert!(g.mean_label().is_some() && mesh.corner_graph().unwrap().mean_label().is_none(), "{name}");
        assert_eq!(g.nodes(), mesh.corner_graph().unwrap().nodes(), "{name}");
        let close = |x: Option<f64>, y: Option<f64>| match (x, y) {
            (Some(x), Some(y)) => (x - y).abs() <= 1e-12 * y.max(1.0),
            (x, y) => x == y,
        };
        let pts = mesh.sample(400, 23, false);
        for pair in pts.chunks(2) {
            let (a, b) = (&pair[0], &pair[1]);
            let (want, got) = (mesh.geodesic_between(a, b), with_labels.geodesic_between(a, b));
            assert!(close(want, got), "{name}: {:?} -> {:?}: table {want:?}, labels {got:?}", a.point, b.point);
            let (w, g) = (mesh.geodesic_within(a, b, 6.0), with_labels.geodesic_within(a, b, 6.0));
            assert!(close(w, g) || w.or(g).is_some_and(|d| (d - 6.0).abs() < 1e-9), "{name}: within 6 m");
            let Some(d) = got else { continue };
            let path = with_labels.corner_path(a, b).unwrap();
            let length: f64 = path.windows(2).map(|w| (w[1].1[0] - w[0].1[0]).hypot(w[1].1[1] - w[0].1[1])).sum();
            if a.layer == b.layer {
                assert!((length - d).abs() <= 1e-9 * d.max(1.0), "{name}: path {length} against geodesic {d}");
                assert!(on_mesh(with_labels, &path), "{name}: a path through labels leaves the mesh");
            }
        }
        let (sources, targets) = pts.split_at(3);
        let (want, got) = (mesh.distance_field(sources), with_labels.distance_field(sources));
        for t in targets {
            assert!(close(want.to(&mesh, t), got.to(with_labels, t)), "{name}: field");
        }
    }
}

/// An office floor above the table's limit gets hub labels on its own, and they agree with polyanya on random
/// pairs (or are shorter, along a path that stays on the mesh), and with their own fields.
#[test]
fn a_floor_above_the_table_limit_keeps_labels_that_agree_with_polyanya() {
    let params = OfficeParams { width_m: 75.0, depth_m: 55.0, ..Default::default() };
    let (grid, _) = office_floor(&params).unwrap();
    let (mesh, _) = grid.build(0.196, &RasterParams::default(), "office").unwrap();
    let g = mesh.corner_graph().expect("a flat floor has a corner graph");
    assert!(g.nodes() > sstg_nav::mesh::MAX_CORNER_NODES, "{} nodes: the floor is too small for the test", g.nodes());
    let mean = g.mean_label().expect("above the limit the graph keeps labels");
    println!("{} nodes, {} edges, {mean:.0} hubs a label, {} MiB", g.nodes(), g.edges(), g.bytes() >> 20);
    let pts = mesh.sample(240, 31, true);
    let (mut shorter, mut pairs) = (0, 0);
    for pair in pts.chunks(2) {
        let (a, b) = (&pair[0], &pair[1]);
        let (ours, theirs) = (mesh.geodesic_between(a, b), mesh.search_geodesic_between(a, b));
        pairs += 1;
        if agree(ours, theirs).is_ok() {
            continue;
        }
        let (Some(x), Some(y)) = (ours, theirs) else {
            panic!("{:?} -> {:?}: {ours:?} vs {theirs:?}", a.point, b.point)
        };
        assert!(x < y, "{:?} -> {:?}: labels {x}, polyanya {y}", a.point, b.point);
        let path = mesh.corner_path(a, b).unwrap();
        assert!(on_mesh(&mesh, &path), "the shorter path leaves the mesh");
        shorter += 1;
    }
    assert!(shorter * 10 <= pairs, "{shorter} of {pairs} differ");
    let field = mesh.distance_field(&pts[..1]);
    for t in &pts[1..60] {
        agree(field.to(&mesh, t), mesh.geodesic_between(&pts[0], t)).unwrap_or_else(|e| panic!("field: {e}"));
    }
}

/// Paths come from the corner graph too: on one floor a path measures its geodesic and stays on the mesh.
#[test]
fn paths_measure_the_geodesic() {
    for (name, mesh) in meshes() {
        for pair in mesh.sample(100, 9, true).chunks(2) {
            let (a, b) = (&pair[0], &pair[1]);
            if a.layer != b.layer {
                continue;
            }
            let path = mesh.path_between(a, b).unwrap();
            let (length, d) = (sstg_nav::mesh::polyline_length(&path), mesh.geodesic_between(a, b).unwrap());
            assert!((length - d).abs() <= 1e-9 * d, "{name}: path {length} vs geodesic {d}");
            assert_eq!((path[0], *path.last().unwrap()), (a.point, b.point));
            let plan: Vec<(usize, [f64; 2])> = path.iter().map(|p| (a.layer, [p.x, p.y])).collect();
            assert!(on_mesh(&mesh, &plan), "{name}: the path leaves the mesh");
        }
    }
}
