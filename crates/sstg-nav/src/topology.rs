//! Goal-independent topology (REFERENCE.md §1): the navigable pool, greedy farthest-point cover, edges.
//!
//! The paper's pool (12,000 points) and node cap (2,500) were sized for HM3D houses of 100–400 m². Left unset
//! ([`Count::Auto`]), both follow the navigable area instead (docs/design/mapping-stages.md):
//!
//! - pool: 12,000 points up to [`PAPER_SCALE_M2`] (every HM3D-sized scene, so the paper's tables are unchanged),
//!   then the same density, 12 points per m², beyond it;
//! - node cap: 2,500, or the packing bound when that is larger (from 628 m² at r = 0.8 m). Each node the cover
//!   adds is more than r from every node before it, so disks of radius r / 2 around the nodes are disjoint; twice
//!   the area over a disk's area (the factor for disks cut by walls and narrow corridors) bounds the nodes a cover
//!   of r can need. The cap then does not bind, and the cover reaches r. Where the paper's cap did not bind (every
//!   HM3D-sized scene), a larger one changes nothing.
//!
//! When the cover still ends above r (a fixed cap too small for the building), or the pool is too sparse for the
//! cover it measures to mean anything, [`Topology::warnings`] says so and why.

use nalgebra::Point3;

use crate::mesh::{Location, NavMesh};

/// The paper's pool size.
pub const PAPER_POOL: usize = 12_000;
/// The paper's node cap (the authors' max_nodes).
pub const PAPER_MAX_NODES: usize = 2_500;
/// The navigable area up to which a derived pool is the paper's 12,000 points, m²; beyond it the pool keeps that
/// density (12 per m²). It is above every HM3D-sized scene (the embedded houses are checked against it).
pub const PAPER_SCALE_M2: f64 = 1_000.0;

/// The largest pool or node cap derived from an area (the stage's bound on given ones): past 833,000 m² the pool is
/// sparser than the paper's, and [`Topology::warnings`] says so.
pub const MAX_DERIVED: usize = 10_000_000;

/// A size that is either given or derived from the navigable area (`"auto"` in a pipeline file or `--set`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Count {
    /// Derived from the navigable area (the module's rule).
    #[default]
    Auto,
    /// Exactly this many.
    Fixed(usize),
}

impl Count {
    /// The count for a scene, `derived` when [`Count::Auto`].
    pub fn or(self, derived: usize) -> usize {
        match self {
            Count::Auto => derived,
            Count::Fixed(n) => n,
        }
    }
}

impl std::fmt::Display for Count {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Count::Auto => f.write_str("auto"),
            Count::Fixed(n) => write!(f, "{n}"),
        }
    }
}

impl std::str::FromStr for Count {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "auto" => Ok(Count::Auto),
            t => t.parse().map(Count::Fixed).map_err(|_| format!("{s:?}: expected a whole number or \"auto\"")),
        }
    }
}

impl serde::Serialize for Count {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Count::Auto => s.serialize_str("auto"),
            Count::Fixed(n) => s.serialize_u64(*n as u64),
        }
    }
}

impl<'de> serde::Deserialize<'de> for Count {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visit;
        impl serde::de::Visitor<'_> for Visit {
            type Value = Count;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a whole number or \"auto\"")
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Count, E> {
                usize::try_from(v).map(Count::Fixed).map_err(|_| E::custom(format!("{v} is too large")))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Count, E> {
                u64::try_from(v)
                    .map_err(|_| E::custom(format!("{v}: expected a whole number >= 0 or \"auto\"")))
                    .and_then(|v| self.visit_u64(v))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Count, E> {
                v.parse().map_err(E::custom)
            }
        }
        d.deserialize_any(Visit)
    }
}

/// Topology parameters, with the paper's values as defaults.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TopologyParams {
    /// Seed of the navigable pool (the authors use 20260719 + scene index).
    pub seed: u64,
    /// Number of pool points drawn uniformly by area (`auto`: the paper's 12,000 up to 1,000 m², then 12 per m²).
    pub pool_size: Count,
    /// r: every pool point ends within this 3-D distance of a node (inclusive), metres.
    pub cover_radius_m: f64,
    /// Node cap (the authors' max_nodes, 2,500; `auto`: that or the packing bound of the area, if larger).
    pub max_nodes: Count,
    /// Neighbours tested per node (Euclidean-nearest).
    pub neighbors: usize,
    /// Longest edge, straight line, metres.
    pub max_edge_m: f64,
    /// Longest edge, geodesic, metres (the authors' 1.6 × 2.4 m).
    pub max_edge_geodesic_m: f64,
    /// The authors' asymmetric test (§1.3): pair (i < j) tested only when j is among i's nearest
    /// neighbours. Off (default): tested when either is among the other's, the paper's reading.
    pub asymmetric_neighbors: bool,
}

impl Default for TopologyParams {
    fn default() -> Self {
        Self {
            seed: 20_260_719,
            pool_size: Count::Auto,
            cover_radius_m: 0.8,
            max_nodes: Count::Auto,
            neighbors: 8,
            max_edge_m: 2.4,
            max_edge_geodesic_m: 3.84,
            asymmetric_neighbors: false,
        }
    }
}

impl TopologyParams {
    /// The pool size for a scene of `area_m2` navigable square metres.
    pub fn pool_for(&self, area_m2: f64) -> usize {
        let density = PAPER_POOL as f64 / PAPER_SCALE_M2;
        self.pool_size.or(PAPER_POOL.max((area_m2 * density).ceil() as usize).min(MAX_DERIVED))
    }

    /// The node cap for a scene of `area_m2` navigable square metres.
    pub fn cap_for(&self, area_m2: f64) -> usize {
        let disk = std::f64::consts::PI * self.cover_radius_m * self.cover_radius_m / 4.0;
        let packing = (2.0 * area_m2 / disk).ceil();
        let derived = if packing.is_finite() { PAPER_MAX_NODES.max(packing as usize) } else { PAPER_MAX_NODES };
        self.max_nodes.or(derived.min(MAX_DERIVED))
    }
}

/// The result of farthest-point cover.
#[derive(Debug, Clone, PartialEq)]
pub struct Cover {
    /// Pool indices of the nodes, in selection order (node id = position here).
    pub selected: Vec<usize>,
    /// The empirical cover radius: the largest distance from a pool point to its nearest node, metres.
    pub radius_m: f64,
}

/// Greedy farthest-point cover, exactly the authors' `farthest_cover`: start at the pool point nearest the
/// pool's centroid (first on ties); repeatedly add the point farthest from the nodes so far (first on ties)
/// until every point is within `radius_m` (inclusive) or `max_nodes` are chosen. 3-D distances.
///
/// The same nodes as the authors' scan of the whole pool per node, found faster: a node added at squared distance
/// M from the others can only bring nearer the points within √M of it (every point is within √M of a node
/// already), so only the grid cells within √M are visited; and the farthest point comes from a heap of each
/// point's distance to its nearest node (stale entries skipped), ordered as the scan's `argmax` (largest, then
/// first). On a campus this is hundreds of times less work; in a house, the same.
pub fn farthest_cover(pool: &[Point3<f64>], radius_m: f64, max_nodes: usize) -> Cover {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    if pool.is_empty() || max_nodes == 0 {
        return Cover { selected: Vec::new(), radius_m: 0.0 };
    }
    let centre = pool.iter().fold(Point3::origin(), |acc, p| acc + p.coords) / pool.len() as f64;
    let d2 = |a: &Point3<f64>, b: &Point3<f64>| (a - b).norm_squared();
    let first = argmin(pool.iter().map(|p| d2(p, &centre)));
    let mut selected = vec![first];
    let mut nearest: Vec<f64> = pool.iter().map(|p| d2(p, &pool[first])).collect();
    // Squared distances are never negative, so their bits order as the values do.
    let mut heap: BinaryHeap<(u64, Reverse<usize>)> =
        nearest.iter().enumerate().map(|(i, v)| (v.to_bits(), Reverse(i))).collect();
    let grid = PlanGrid::new(pool, radius_m);
    while selected.len() < max_nodes {
        let Some(&(bits, Reverse(index))) = heap.peek() else { break };
        if nearest[index].to_bits() != bits {
            heap.pop();
            continue;
        }
        if nearest[index] <= radius_m * radius_m {
            break;
        }
        heap.pop();
        selected.push(index);
        let reach = nearest[index];
        grid.visit(&pool[index], reach.sqrt(), |i| {
            let d = d2(&pool[i], &pool[index]);
            if d < nearest[i] {
                nearest[i] = d;
                heap.push((d.to_bits(), Reverse(i)));
            }
        });
    }
    let radius = nearest.iter().copied().fold(0.0, f64::max).sqrt();
    Cover { selected, radius_m: radius }
}

/// Points (the pool, or the nodes) bucketed in square plan cells (x, y) over their bounding box, at most as many
/// cells as points, so a sparse set over a wide area stays small; every point within a distance in 3-D is in the
/// cells within that distance in plan.
struct PlanGrid {
    min: [f64; 2],
    cell_m: f64,
    cols: usize,
    rows: usize,
    cells: Vec<Vec<u32>>,
}

impl PlanGrid {
    /// Cells at least `cell_hint_m` wide (the distance the grid is asked about).
    fn new(points: &[Point3<f64>], cell_hint_m: f64) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points {
            lo = [lo[0].min(p.x), lo[1].min(p.y)];
            hi = [hi[0].max(p.x), hi[1].max(p.y)];
        }
        let span = [(hi[0] - lo[0]).max(0.0), (hi[1] - lo[1]).max(0.0)];
        let even = (span[0] * span[1] / points.len() as f64).sqrt();
        let cell_m = [cell_hint_m, even, span[0] / 4096.0, span[1] / 4096.0, 1e-6]
            .into_iter()
            .filter(|v| v.is_finite())
            .fold(f64::MIN_POSITIVE, f64::max);
        let cols = (span[0] / cell_m).floor() as usize + 1;
        let rows = (span[1] / cell_m).floor() as usize + 1;
        let mut cells = vec![Vec::new(); cols * rows];
        let mut grid = Self { min: lo, cell_m, cols, rows, cells: Vec::new() };
        for (i, p) in points.iter().enumerate() {
            let (c, r) = grid.cell(p);
            cells[r * cols + c].push(i as u32);
        }
        grid.cells = cells;
        grid
    }

    fn cell(&self, p: &Point3<f64>) -> (usize, usize) {
        let at = |v: f64, lo: f64, n: usize| (((v - lo) / self.cell_m).floor().max(0.0) as usize).min(n - 1);
        (at(p.x, self.min[0], self.cols), at(p.y, self.min[1], self.rows))
    }

    /// Calls `f` with every point in the cells within `reach` metres (in plan) of `p`.
    fn visit(&self, p: &Point3<f64>, reach: f64, mut f: impl FnMut(usize)) {
        let span = |v: f64, lo: f64, n: usize| {
            let a = ((v - reach - lo) / self.cell_m).floor().max(0.0);
            let b = ((v + reach - lo) / self.cell_m).floor().max(0.0);
            (a.min((n - 1) as f64) as usize, b.min((n - 1) as f64) as usize)
        };
        let (c0, c1) = span(p.x, self.min[0], self.cols);
        let (r0, r1) = span(p.y, self.min[1], self.rows);
        for r in r0..=r1 {
            for &i in self.cells[r * self.cols + c0..=r * self.cols + c1].iter().flatten() {
                f(i as usize);
            }
        }
    }
}

fn argmin(values: impl Iterator<Item = f64>) -> usize {
    let mut best = (0, f64::INFINITY);
    for (i, v) in values.enumerate() {
        if v < best.1 {
            best = (i, v);
        }
    }
    best.0
}

/// The first index of the largest value (the authors' `argmax`; the scan the tests compare the cover with).
#[cfg(test)]
fn argmax(values: impl Iterator<Item = f64>) -> usize {
    let mut best = (0, f64::NEG_INFINITY);
    for (i, v) in values.enumerate() {
        if v > best.1 {
            best = (i, v);
        }
    }
    best.0
}

/// One topology edge (`source < target`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// Lower node id.
    pub source: usize,
    /// Higher node id.
    pub target: usize,
    /// 3-D straight-line length, metres.
    pub euclidean_m: f64,
    /// Geodesic length, metres.
    pub geodesic_m: f64,
}

/// What [`build_topology`] made.
#[derive(Debug, Clone)]
pub struct Topology {
    /// The pool drawn.
    pub pool: Vec<Location>,
    /// Nodes in selection order.
    pub nodes: Vec<Location>,
    /// Empirical cover radius, metres.
    pub cover_radius_m: f64,
    /// Edges, sorted by (source, target).
    pub edges: Vec<Edge>,
    /// Geodesic queries made for edges.
    pub geodesic_calls: usize,
    /// The navigable area the pool was drawn over, m².
    pub area_m2: f64,
    /// The node cap the cover ran with (given, or derived from the area).
    pub max_nodes: usize,
    /// The cover radius asked for, metres.
    pub target_radius_m: f64,
}

impl Topology {
    /// What is wrong with this topology, for people: the cover ended above r (the node cap bound), or the pool is
    /// so sparse (a point every `sqrt(area / pool)` metres, more than r / 2) that a cover measured on it says
    /// little about the space between its points. Empty when neither.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.cover_radius_m > self.target_radius_m {
            out.push(format!(
                "the cover radius is {:.2} m, above r = {} m: the node cap of {} bound over {:.0} m² of navigable \
                 space (raise max_nodes, or leave it auto to derive it from the area)",
                self.cover_radius_m, self.target_radius_m, self.max_nodes, self.area_m2
            ));
        }
        let spacing = (self.area_m2 / self.pool.len().max(1) as f64).sqrt();
        if !self.pool.is_empty() && spacing > self.target_radius_m / 2.0 {
            out.push(format!(
                "the pool is sparse: {} points over {:.0} m² ({:.2} per m², one every {spacing:.2} m against r = {} m), \
                 so the cover is measured on too few points (raise pool_size, or leave it auto)",
                self.pool.len(),
                self.area_m2,
                self.pool.len() as f64 / self.area_m2.max(f64::MIN_POSITIVE),
                self.target_radius_m
            ));
        }
        out
    }
}

/// Edges over `nodes`: each node's `neighbors` Euclidean-nearest (stable order, self excluded), straight
/// line ≤ `max_edge_m` and geodesic ≤ `max_edge_geodesic_m`. Only nodes within `max_edge_m` can make an edge,
/// so each node looks at the grid cells within that distance around it, not at every node: the same edges as a scan
/// of all pairs, at a cost that grows with the nodes, not their square.
pub fn build_edges(mesh: &NavMesh, nodes: &[Location], params: &TopologyParams) -> (Vec<Edge>, usize) {
    let points: Vec<Point3<f64>> = nodes.iter().map(|n| n.point).collect();
    let near = PlanGrid::new(&points, params.max_edge_m);
    let mut candidates: Vec<(usize, usize)> = Vec::new();
    let mut order: Vec<(f64, usize)> = Vec::new();
    for (i, node) in nodes.iter().enumerate() {
        order.clear();
        near.visit(&node.point, params.max_edge_m, |j| {
            let d = (nodes[j].point - node.point).norm();
            if j != i && d <= params.max_edge_m {
                order.push((d, j));
            }
        });
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(_, j) in order.iter().take(params.neighbors) {
            if params.asymmetric_neighbors && j < i {
                continue;
            }
            candidates.push((i.min(j), i.max(j)));
        }
    }
    candidates.sort_unstable();
    candidates.dedup();
    let mut edges = Vec::new();
    for &(i, j) in &candidates {
        if let Some(g) = mesh.geodesic_within(&nodes[i], &nodes[j], params.max_edge_geodesic_m) {
            edges.push(Edge {
                source: i,
                target: j,
                euclidean_m: (nodes[j].point - nodes[i].point).norm(),
                geodesic_m: g,
            });
        }
    }
    (edges, candidates.len())
}

/// Pool, cover and edges for one mesh; the pool size and node cap derived from its area where not given.
pub fn build_topology(mesh: &NavMesh, params: &TopologyParams) -> Topology {
    let area_m2 = mesh.area_m2();
    let pool = mesh.sample(params.pool_for(area_m2), params.seed, false);
    let points: Vec<Point3<f64>> = pool.iter().map(|l| l.point).collect();
    let max_nodes = params.cap_for(area_m2);
    let cover = farthest_cover(&points, params.cover_radius_m, max_nodes);
    let nodes: Vec<Location> = cover.selected.iter().map(|&i| pool[i]).collect();
    let (edges, geodesic_calls) = build_edges(mesh, &nodes, params);
    Topology {
        pool,
        nodes,
        cover_radius_m: cover.radius_m,
        edges,
        geodesic_calls,
        area_m2,
        max_nodes,
        target_radius_m: params.cover_radius_m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The authors' `test_farthest_cover_respects_empirical_radius`: pool 0, 0.4, 1, 1.4 on a line, radius 0.5
    /// → indices [1, 3] (the centroid 0.7 is nearest 0.4; 1.4 is then farthest) and radius 0.4.
    #[test]
    fn farthest_cover_respects_empirical_radius() {
        let pool: Vec<Point3<f64>> = [0.0, 0.4, 1.0, 1.4].iter().map(|&x| Point3::new(x, 0.0, 0.0)).collect();
        let cover = farthest_cover(&pool, 0.5, 10);
        assert_eq!(cover.selected, vec![1, 3]);
        assert!((cover.radius_m - 0.4).abs() < 1e-12);
    }

    /// The stop rule is inclusive: a point exactly r away does not add a node.
    #[test]
    fn stop_rule_is_inclusive() {
        let pool = vec![Point3::new(0.0, 0.0, 0.0), Point3::new(0.8, 0.0, 0.0)];
        // centroid 0.4: both tie, the first wins; the other is exactly 0.8 away.
        assert_eq!(farthest_cover(&pool, 0.8, 10).selected, vec![0]);
        assert_eq!(farthest_cover(&pool, 0.79, 10).selected, vec![0, 1]);
        assert_eq!(farthest_cover(&pool, 0.0, 1).selected.len(), 1, "the node cap binds");
    }

    fn square(side_m: f64) -> NavMesh {
        let layer = crate::mesh::LayerInput {
            floor: 0,
            z_m: 0.0,
            vertices: vec![[0.0, 0.0, 0.0], [side_m, 0.0, 0.0], [side_m, side_m, 0.0], [0.0, side_m, 0.0]],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
            has_heights: false,
        };
        NavMesh::new(vec![layer], Vec::new()).unwrap()
    }

    /// The grid-bucketed edge search gives exactly the edges and candidate count of a scan of every pair (the
    /// rule as it was written before), in both neighbour readings.
    #[test]
    fn bucketed_edges_equal_the_all_pairs_scan() {
        let mesh = square(30.0);
        let nodes = mesh.sample(700, 3, false);
        for asymmetric in [false, true] {
            let params = TopologyParams { asymmetric_neighbors: asymmetric, ..Default::default() };
            let mut candidates = Vec::new();
            for i in 0..nodes.len() {
                let mut order: Vec<(f64, usize)> = (0..nodes.len())
                    .filter(|&j| j != i)
                    .map(|j| ((nodes[j].point - nodes[i].point).norm(), j))
                    .collect();
                order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                for &(d, j) in order.iter().take(params.neighbors) {
                    if d > params.max_edge_m {
                        break;
                    }
                    if !(asymmetric && j < i) {
                        candidates.push((i.min(j), i.max(j)));
                    }
                }
            }
            candidates.sort_unstable();
            candidates.dedup();
            let (edges, tested) = build_edges(&mesh, &nodes, &params);
            assert_eq!(tested, candidates.len());
            let pairs: Vec<(usize, usize)> = edges.iter().map(|e| (e.source, e.target)).collect();
            assert_eq!(pairs, candidates, "an open square: every candidate is an edge");
            // An edge limit of infinity puts every node in one cell and still finds the nearest.
            let far = TopologyParams { max_edge_m: f64::INFINITY, ..params };
            assert_eq!(build_edges(&mesh, &nodes[..50], &far).1, {
                let near = TopologyParams { max_edge_m: 1e9, ..params };
                build_edges(&mesh, &nodes[..50], &near).1
            });
        }
    }

    /// Auto sizes are the paper's at the paper's scale and follow the area beyond it; given sizes are kept.
    #[test]
    fn sizes_follow_the_area_beyond_the_papers_scale() {
        let p = TopologyParams::default();
        for area in [0.0, 150.0, 400.0, 620.0] {
            assert_eq!((p.pool_for(area), p.cap_for(area)), (PAPER_POOL, PAPER_MAX_NODES), "{area} m²");
        }
        // Beyond 628 m² the cap is the packing bound, which a cover at r cannot reach; the pool stays the paper's
        // up to 1,000 m².
        assert_eq!((p.pool_for(PAPER_SCALE_M2), p.cap_for(PAPER_SCALE_M2)), (PAPER_POOL, 3_979));
        assert_eq!(p.pool_for(PAPER_SCALE_M2 + 1.0), PAPER_POOL + 12);
        assert_eq!(p.pool_for(9_089.0), 109_068);
        assert!(p.cap_for(9_089.0) > 9_089 * 3, "{}", p.cap_for(9_089.0));
        assert_eq!((p.pool_for(1e12), p.cap_for(f64::INFINITY)), (MAX_DERIVED, PAPER_MAX_NODES));
        let fixed = TopologyParams { pool_size: Count::Fixed(500), max_nodes: Count::Fixed(7), ..p };
        assert_eq!((fixed.pool_for(9_089.0), fixed.cap_for(9_089.0)), (500, 7));
        let json = serde_json::to_string(&fixed).unwrap();
        assert!(json.contains("\"pool_size\":500") && json.contains("\"max_nodes\":7"), "{json}");
        let back: TopologyParams = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(back, p);
        let err = serde_json::from_str::<TopologyParams>(r#"{"pool_size": "many"}"#).unwrap_err().to_string();
        assert!(err.contains("expected a whole number or \"auto\""), "{err}");
    }

    /// On 3,600 m² (nine times a large house) the derived sizes reach r; the paper's fixed cap does not, and the
    /// topology says so, as it does for a pool too sparse to measure a cover on.
    #[test]
    fn a_large_floor_is_covered_with_derived_sizes_and_a_short_cap_is_reported() {
        let mesh = square(60.0);
        let auto = build_topology(&mesh, &TopologyParams::default());
        assert!(auto.cover_radius_m <= 0.8, "{}", auto.cover_radius_m);
        assert!(auto.nodes.len() > PAPER_MAX_NODES && auto.warnings().is_empty(), "{:?}", auto.warnings());
        let paper = TopologyParams { max_nodes: Count::Fixed(PAPER_MAX_NODES), ..Default::default() };
        let capped = build_topology(&mesh, &paper);
        assert_eq!(capped.nodes.len(), PAPER_MAX_NODES);
        let w = capped.warnings();
        assert!(w.len() == 1 && w[0].contains("node cap of 2500 bound"), "{w:?}");
        let sparse = TopologyParams { pool_size: Count::Fixed(3_000), ..Default::default() };
        let w = build_topology(&mesh, &sparse).warnings();
        assert!(w.iter().any(|w| w.contains("the pool is sparse: 3000 points")), "{w:?}");
    }

    /// The authors' scan of the whole pool per node, as it was written: the reference the grid and heap keep.
    fn scanned_cover(pool: &[Point3<f64>], radius_m: f64, max_nodes: usize) -> Cover {
        let centre = pool.iter().fold(Point3::origin(), |acc, p| acc + p.coords) / pool.len() as f64;
        let d2 = |a: &Point3<f64>, b: &Point3<f64>| (a - b).norm_squared();
        let first = argmin(pool.iter().map(|p| d2(p, &centre)));
        let mut selected = vec![first];
        let mut nearest: Vec<f64> = pool.iter().map(|p| d2(p, &pool[first])).collect();
        while selected.len() < max_nodes {
            let index = argmax(nearest.iter().copied());
            if nearest[index] <= radius_m * radius_m {
                break;
            }
            selected.push(index);
            for (n, p) in nearest.iter_mut().zip(pool) {
                *n = n.min(d2(p, &pool[index]));
            }
        }
        Cover { selected, radius_m: nearest.iter().copied().fold(0.0, f64::max).sqrt() }
    }

    /// The grid-and-heap cover selects exactly the scan's nodes, in order, with the same radius to the bit: on
    /// sampled floors with two storeys, on a lattice (every distance tied many times), with duplicate points,
    /// with a binding cap, and on one point.
    #[test]
    fn the_bucketed_cover_equals_the_scan_of_the_pool() {
        let mesh = square(40.0);
        let mut pools: Vec<Vec<Point3<f64>>> = Vec::new();
        for seed in [1, 2] {
            let mut pts: Vec<Point3<f64>> = mesh.sample(6_000, seed, false).iter().map(|l| l.point).collect();
            let upper: Vec<Point3<f64>> = pts.iter().take(1_500).map(|p| Point3::new(p.x, p.y, 3.0)).collect();
            pts.extend(upper);
            pools.push(pts);
        }
        let lattice: Vec<Point3<f64>> = (0..60)
            .flat_map(|i| (0..40).map(move |j| Point3::new(f64::from(i) * 0.5, f64::from(j) * 0.5, 0.0)))
            .collect();
        let mut doubled = lattice.clone();
        doubled.extend(lattice.iter().take(500).copied());
        pools.extend([lattice, doubled, vec![Point3::new(1.0, 2.0, 0.0)]]);
        for (k, pool) in pools.iter().enumerate() {
            for (r, cap) in [(0.8, 100_000), (0.8, 37), (2.0, 100_000), (0.3, 100_000)] {
                let (ours, theirs) = (farthest_cover(pool, r, cap), scanned_cover(pool, r, cap));
                assert_eq!(ours.selected, theirs.selected, "pool {k}, r {r}, cap {cap}");
                assert_eq!(ours.radius_m.to_bits(), theirs.radius_m.to_bits(), "pool {k}, r {r}, cap {cap}");
            }
        }
    }
}
