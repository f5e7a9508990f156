//! Goal-independent topology (REFERENCE.md §1): the navigable pool, greedy farthest-point cover, edges.

use nalgebra::Point3;

use crate::mesh::{Location, NavMesh};

/// Topology parameters, with the paper's values as defaults.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TopologyParams {
    /// Seed of the navigable pool (the authors use 20260719 + scene index).
    pub seed: u64,
    /// Number of pool points drawn uniformly by area.
    pub pool_size: usize,
    /// r: every pool point ends within this 3-D distance of a node (inclusive), metres.
    pub cover_radius_m: f64,
    /// Node cap (the authors' max_nodes; never binding at the paper's scale).
    pub max_nodes: usize,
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
            pool_size: 12_000,
            cover_radius_m: 0.8,
            max_nodes: 2_500,
            neighbors: 8,
            max_edge_m: 2.4,
            max_edge_geodesic_m: 3.84,
            asymmetric_neighbors: false,
        }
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
pub fn farthest_cover(pool: &[Point3<f64>], radius_m: f64, max_nodes: usize) -> Cover {
    if pool.is_empty() || max_nodes == 0 {
        return Cover { selected: Vec::new(), radius_m: 0.0 };
    }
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
    let radius = nearest.iter().copied().fold(0.0, f64::max).sqrt();
    Cover { selected, radius_m: radius }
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
}

/// Edges over `nodes`: each node's `neighbors` Euclidean-nearest (stable order, self excluded), straight
/// line ≤ `max_edge_m` and geodesic ≤ `max_edge_geodesic_m`.
pub fn build_edges(mesh: &NavMesh, nodes: &[Location], params: &TopologyParams) -> (Vec<Edge>, usize) {
    let n = nodes.len();
    let mut candidates: Vec<(usize, usize)> = Vec::new();
    for i in 0..n {
        let mut order: Vec<(f64, usize)> =
            (0..n).filter(|&j| j != i).map(|j| ((nodes[j].point - nodes[i].point).norm(), j)).collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(d, j) in order.iter().take(params.neighbors) {
            if d > params.max_edge_m {
                break;
            }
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

/// Pool, cover and edges for one mesh.
pub fn build_topology(mesh: &NavMesh, params: &TopologyParams) -> Topology {
    let pool = mesh.sample(params.pool_size, params.seed, false);
    let points: Vec<Point3<f64>> = pool.iter().map(|l| l.point).collect();
    let cover = farthest_cover(&points, params.cover_radius_m, params.max_nodes);
    let nodes: Vec<Location> = cover.selected.iter().map(|&i| pool[i]).collect();
    let (edges, geodesic_calls) = build_edges(mesh, &nodes, params);
    Topology { pool, nodes, cover_radius_m: cover.radius_m, edges, geodesic_calls }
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
}
