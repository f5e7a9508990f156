//! The navmesh: triangulated floors (layers), connectors between floors, islands, and every query.

use nalgebra::Point3;

use crate::error::{Error, Result};

mod connectors;
mod corners;
mod fold;
mod grid;
pub mod hubs;
mod islands;
mod kept;
mod layer;
mod sample;
mod store;
mod visibility;

pub use corners::{CornerGraph, MAX_CORNER_NODES, MAX_GRAPH_NODES};
pub use fold::SEAM_SPACING_M;
use fold::split_overlapping;
pub use islands::Island;
pub use layer::Layer;
pub use store::{BUILD_VERSION, FORMAT as STORE_FORMAT};

/// How far above or below a layer's surface a query point may be and still be "on" it, metres.
pub const DEFAULT_VERTICAL_TOLERANCE_M: f64 = 1.0;

/// How far from the map origin a navmesh vertex may lie, metres (100 km). The path engine works in single
/// precision, where 100 km still resolves 8 mm; a vertex farther out comes from a damaged resolution, origin
/// or vertex, and is refused before anything is sized by it.
pub const MAX_EXTENT_M: f64 = 1e5;

/// One floor (or, for Habitat meshes, one height-varying surface) as input to [`NavMesh::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct LayerInput {
    /// Floor index (0 = ground).
    pub floor: u32,
    /// Nominal floor height, metres.
    pub z_m: f64,
    /// Vertices `[x, y, z]` in the map frame.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles as vertex indices (any orientation; degenerate ones are dropped).
    pub triangles: Vec<[u32; 3]>,
    /// Whether the vertex heights vary (ramps, stairs inside the layer); else every vertex is at `z_m`.
    pub has_heights: bool,
}

impl LayerInput {
    /// Every vertex finite and within [`MAX_EXTENT_M`] of the origin, checked before anything (the fold
    /// split, the triangle grid, the path engine) is sized by the coordinates.
    fn check(&self) -> Result<()> {
        let floor = self.floor;
        for (i, v) in self.vertices.iter().enumerate() {
            if !v.iter().all(|c| c.is_finite()) {
                return Err(Error::BadInput(format!("layer {floor}: vertex {i} is not finite: {v:?}")));
            }
            if v.iter().any(|c| c.abs() > MAX_EXTENT_M) {
                return Err(Error::BadInput(format!(
                    "layer {floor}: vertex {i} at {v:?} is more than {} km from the origin (the path engine works \
                     in single precision; is the map's resolution or origin damaged?)",
                    MAX_EXTENT_M / 1000.0
                )));
            }
        }
        if !self.z_m.is_finite() {
            return Err(Error::BadInput(format!("layer {floor}: floor height {} is not finite", self.z_m)));
        }
        Ok(())
    }
}

/// A connector between two layers: a stair or ramp, walked from `a` to `b` (and back) at a 3-D length.
#[derive(Debug, Clone, PartialEq)]
pub struct Connector {
    /// `stair` or `ramp`.
    pub kind: String,
    /// Layer of the lower end.
    pub layer_a: usize,
    /// The lower end, on layer `layer_a`.
    pub a: Point3<f64>,
    /// Layer of the upper end.
    pub layer_b: usize,
    /// The upper end, on layer `layer_b`.
    pub b: Point3<f64>,
    /// Walking length of the connector itself, metres (3-D, the climb counts).
    pub length_m: f64,
}

/// A point located on the navmesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Location {
    /// Layer index.
    pub layer: usize,
    /// Triangle index within the layer.
    pub triangle: u32,
    /// The point, with z on the layer's surface.
    pub point: Point3<f64>,
}

/// Total 3-D length of a polyline.
pub fn polyline_length(points: &[Point3<f64>]) -> f64 {
    points.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// Navigable space: layers, connectors and islands. Immutable after construction and `Sync`, so one mesh
/// can be shared by every rayon worker.
#[derive(Debug)]
pub struct NavMesh {
    layers: Vec<Layer>,
    connectors: Vec<Connector>,
    /// Island id of each triangle, per layer.
    island_of: Vec<Vec<u32>>,
    island_areas: Vec<f64>,
    vertical_tolerance_m: f64,
    /// Connector ends, located (2k and 2k + 1 for connector k).
    nodes: Vec<Location>,
    /// In-layer geodesics between connector ends (infinite when unreachable or on different layers).
    node_dist: Vec<Vec<f64>>,
    /// Exact distances between corners, for meshes of flat layers (`None`: polyanya answers),
    /// built on the first geodesic query (building a mesh to render or sample it does not pay for it).
    corners: std::sync::OnceLock<Option<CornerGraph>>,
}

/// Geodesics from a set of sources (one, or many such as a category's viewpoints) to any point, computed once:
/// with a corner graph, the distance from the nearest source to every corner; each target then costs only the
/// corners it sees. Made by [`NavMesh::distance_field`].
#[derive(Debug, Clone)]
pub struct Field {
    sources: Vec<Location>,
    /// With a corner graph: the distance to every corner, and the triangles each source lies in.
    to: Option<(Vec<f64>, Vec<Vec<u32>>)>,
}

impl Field {
    /// The sources.
    pub fn sources(&self) -> &[Location] {
        &self.sources
    }

    /// The geodesic from the nearest source to `b` (`None` when no source reaches it).
    pub fn to(&self, mesh: &NavMesh, b: &Location) -> Option<f64> {
        match (mesh.corner_graph(), &self.to) {
            (Some(g), Some((to, starts))) => {
                if !self.sources.iter().any(|a| mesh.island_of(a) == mesh.island_of(b)) {
                    return None;
                }
                g.geodesic_from(&mesh.layers, (&self.sources, starts), to, b)
            }
            _ => mesh.nearest_by_search(b, &self.sources).map(|(_, d)| d),
        }
    }
}

impl NavMesh {
    /// Builds the mesh: path engines per layer, connectors checked against the layers, islands.
    pub fn new(layers: Vec<LayerInput>, connectors: Vec<Connector>) -> Result<Self> {
        if layers.is_empty() {
            return Err(Error::NoFreeSpace { what: "the navmesh".into(), hint: " (no layers)".into() });
        }
        for input in &layers {
            input.check()?;
        }
        // Surfaces that fold over themselves are split into non-overlapping parts joined by seams.
        let mut split_layers = Vec::new();
        let mut parts_of = Vec::new();
        let mut connectors = connectors;
        let user_connectors = connectors.len();
        for input in layers {
            let first = split_layers.len();
            if input.has_heights {
                let (parts, seams) = split_overlapping(input, split_layers.len())?;
                split_layers.extend(parts);
                connectors.extend(seams);
            } else {
                split_layers.push(input);
            }
            parts_of.push(first..split_layers.len());
        }
        let layers = split_layers.into_iter().map(Layer::new).collect::<Result<Vec<_>>>()?;
        connectors::to_parts(&layers, &mut connectors[..user_connectors], &parts_of)?;
        let mut mesh = Self {
            layers,
            connectors: Vec::new(),
            island_of: Vec::new(),
            island_areas: Vec::new(),
            vertical_tolerance_m: DEFAULT_VERTICAL_TOLERANCE_M,
            nodes: Vec::new(),
            node_dist: Vec::new(),
            corners: std::sync::OnceLock::new(),
        };
        mesh.find_islands(&connectors)?;
        mesh.connectors = connectors;
        mesh.link_connector_ends()?;
        Ok(mesh)
    }

    /// The corner graph that answers geodesics on flat meshes: an all-pairs table up to [`MAX_CORNER_NODES`]
    /// nodes, hub labels above. `None` on surfaces with heights, above [`MAX_GRAPH_NODES`] nodes, or when the
    /// labels would pass their memory bound; polyanya answers those.
    pub fn corner_graph(&self) -> Option<&CornerGraph> {
        self.corners.get_or_init(|| CornerGraph::build(&self.layers, &self.connectors, &self.nodes)).as_ref()
    }

    /// The same mesh with its corner graph built now with hub labels, whatever its size (above
    /// [`MAX_CORNER_NODES`] nodes they are what it gets anyway); for testing the labels on small meshes
    /// against the all-pairs table. A mesh whose graph is already built keeps it.
    #[doc(hidden)]
    #[must_use]
    pub fn with_hub_labels(self) -> Self {
        let _ = self.corners.get_or_init(|| CornerGraph::build_with(&self.layers, &self.connectors, &self.nodes, 0));
        self
    }

    /// The layers.
    pub fn layers(&self) -> &[Layer] {
        &self.layers
    }

    /// The connectors between layers.
    pub fn connectors(&self) -> &[Connector] {
        &self.connectors
    }

    /// Navigable plan-view area over all layers, m².
    pub fn area_m2(&self) -> f64 {
        self.layers.iter().map(Layer::area_m2).sum()
    }

    /// Every island, by id.
    pub fn islands(&self) -> Vec<Island> {
        self.island_areas.iter().enumerate().map(|(i, a)| Island { id: i as u32, area_m2: *a }).collect()
    }

    /// The id of the largest island (first on ties).
    pub fn largest_island(&self) -> u32 {
        let mut best = 0;
        for (i, a) in self.island_areas.iter().enumerate() {
            if *a > self.island_areas[best] {
                best = i;
            }
        }
        best as u32
    }

    /// The island a location belongs to.
    pub fn island_of(&self, loc: &Location) -> u32 {
        self.island_of[loc.layer][loc.triangle as usize]
    }

    /// Minimum and maximum corner of all vertices.
    pub fn bounds(&self) -> (Point3<f64>, Point3<f64>) {
        let mut lo = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut hi = Point3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for l in &self.layers {
            for v in &l.vertices {
                for k in 0..3 {
                    lo[k] = lo[k].min(v[k]);
                    hi[k] = hi[k].max(v[k]);
                }
            }
        }
        (lo, hi)
    }

    fn locate_in(&self, li: usize, layer: &Layer, p: &Point3<f64>) -> Option<Location> {
        layer
            .locate([p.x, p.y])
            .into_iter()
            .filter(|(_, h)| (h - p.z).abs() <= self.vertical_tolerance_m)
            .min_by(|a, b| (a.1 - p.z).abs().total_cmp(&(b.1 - p.z).abs()))
            .map(|(t, h)| Location { layer: li, triangle: t, point: Point3::new(p.x, p.y, h) })
    }

    /// The navmesh location of `p`: a triangle containing it in plan view whose surface is within the
    /// vertical tolerance (1 m) of `p.z`, the nearest surface first.
    pub fn locate(&self, p: &Point3<f64>) -> Option<Location> {
        self.layers
            .iter()
            .enumerate()
            .filter_map(|(li, l)| self.locate_in(li, l, p))
            .min_by(|a, b| (a.point.z - p.z).abs().total_cmp(&(b.point.z - p.z).abs()))
    }

    /// Whether `p` is on navigable space.
    pub fn is_navigable(&self, p: &Point3<f64>) -> bool {
        self.locate(p).is_some()
    }

    /// The nearest navigable point within `max_distance_m` (plan view), preferring the floor whose surface is
    /// within the vertical tolerance of `p.z`; `None` when nothing is that close.
    pub fn snap(&self, p: &Point3<f64>, max_distance_m: f64) -> Option<Location> {
        if let Some(loc) = self.locate(p) {
            return Some(loc);
        }
        let mut best: Option<(bool, f64, Location)> = None;
        for (li, layer) in self.layers.iter().enumerate() {
            if let Some((t, q, d)) = layer.closest([p.x, p.y], max_distance_m) {
                let z = layer.height_in(t, q);
                let other_floor = (z - p.z).abs() > self.vertical_tolerance_m;
                let loc = Location { layer: li, triangle: t, point: Point3::new(q[0], q[1], z) };
                if best.as_ref().is_none_or(|(o, bd, _)| (other_floor, d) < (*o, *bd)) {
                    best = Some((other_floor, d, loc));
                }
            }
        }
        best.map(|(_, _, loc)| loc)
    }

    fn require(&self, p: &Point3<f64>) -> Result<Location> {
        self.locate(p).ok_or(Error::OffMesh { x: p.x, y: p.y, z: p.z, hint: "; snap it first (NavMesh::snap)" })
    }

    /// The shortest path from `a` to `b` as a 3-D polyline (`None` when unreachable). Both must be on the mesh.
    pub fn path(&self, a: &Point3<f64>, b: &Point3<f64>) -> Result<Option<Vec<Point3<f64>>>> {
        let (la, lb) = (self.require(a)?, self.require(b)?);
        Ok(self.path_between(&la, &lb))
    }

    /// The shortest path between two locations: the corner graph's on flat meshes, else the path engine's.
    pub fn path_between(&self, a: &Location, b: &Location) -> Option<Vec<Point3<f64>>> {
        if self.island_of(a) != self.island_of(b) {
            return None;
        }
        if let Some(path) = self.corner_graph().and_then(|g| g.path(&self.layers, a, b)) {
            let last = path.len() - 1;
            return Some(
                path.into_iter()
                    .enumerate()
                    .map(|(i, (layer, p))| match i {
                        0 => a.point,
                        _ if i == last => b.point,
                        _ => Point3::new(p[0], p[1], self.layers[layer].z_m),
                    })
                    .collect(),
            );
        }
        self.search_path_between(a, b)
    }

    /// The path engine's (polyanya's) shortest path, whatever answers [`Self::path_between`].
    pub fn search_path_between(&self, a: &Location, b: &Location) -> Option<Vec<Point3<f64>>> {
        if self.island_of(a) != self.island_of(b) {
            return None;
        }
        if self.connectors.is_empty() {
            return if a.layer == b.layer { self.layers[a.layer].path(a, b) } else { None };
        }
        self.path_via_connectors(a, b)
    }

    /// Exact geodesic distance from `a` to `b`, metres: `None` when unreachable; an error when either point
    /// is off the mesh.
    pub fn geodesic(&self, a: &Point3<f64>, b: &Point3<f64>) -> Result<Option<f64>> {
        let (la, lb) = (self.require(a)?, self.require(b)?);
        Ok(self.geodesic_between(&la, &lb))
    }

    /// Geodesic between two locations: through the corner graph where there is one, else the length of the
    /// path engine's path.
    pub fn geodesic_between(&self, a: &Location, b: &Location) -> Option<f64> {
        if self.island_of(a) != self.island_of(b) {
            return None;
        }
        match self.corner_graph() {
            Some(g) => g.geodesic(&self.layers, a, b, f64::INFINITY),
            None => self.search_path_between(a, b).map(|p| polyline_length(&p)),
        }
    }

    /// The corner graph's shortest path, plan view with layers (`None` without a corner graph or when
    /// unreachable); for checking it against the path engine.
    #[doc(hidden)]
    pub fn corner_path(&self, a: &Location, b: &Location) -> Option<Vec<(usize, [f64; 2])>> {
        self.corner_graph()?.path(&self.layers, a, b)
    }

    /// The length of the path engine's shortest path (polyanya), whatever answers [`Self::geodesic_between`];
    /// for checking one engine against the other.
    pub fn search_geodesic_between(&self, a: &Location, b: &Location) -> Option<f64> {
        self.search_path_between(a, b).map(|p| polyline_length(&p))
    }

    /// The geodesic from `a` to `b` if it is at most `radius_m`, else `None`. Pairs whose 3-D straight-line
    /// distance already exceeds the radius (or on different islands) return at once, with no search; the
    /// corner graph skips every corner farther than the radius.
    pub fn geodesic_within(&self, a: &Location, b: &Location, radius_m: f64) -> Option<f64> {
        if (a.point - b.point).norm() > radius_m || self.island_of(a) != self.island_of(b) {
            return None;
        }
        match self.corner_graph() {
            Some(g) => g.geodesic(&self.layers, a, b, radius_m),
            None => self.geodesic_between(a, b).filter(|d| *d <= radius_m),
        }
    }

    /// The field of `sources`: geodesics from the nearest source to anywhere, computed once ([`Field::to`]).
    pub fn distance_field(&self, sources: &[Location]) -> Field {
        let to = self.corner_graph().map(|g| g.field(&self.layers, sources));
        Field { sources: sources.to_vec(), to }
    }

    /// Geodesics from `a` to every target (`None` where unreachable), in one pass over the corner graph.
    /// Targets must be on the mesh.
    pub fn geodesics_from(&self, a: &Point3<f64>, targets: &[Point3<f64>]) -> Result<Vec<Option<f64>>> {
        let field = self.distance_field(&[self.require(a)?]);
        targets.iter().map(|t| Ok(field.to(self, &self.require(t)?))).collect()
    }

    /// The nearest target by geodesic, with its index: targets are tried in order of straight-line distance
    /// and the search stops once that lower bound exceeds the best geodesic found.
    pub fn nearest_geodesic(&self, a: &Location, targets: &[Location]) -> Option<(usize, f64)> {
        self.nearest_by_search(a, targets)
    }

    fn nearest_by_search(&self, a: &Location, targets: &[Location]) -> Option<(usize, f64)> {
        let mut order: Vec<(f64, usize)> =
            targets.iter().enumerate().map(|(i, t)| ((t.point - a.point).norm(), i)).collect();
        order.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        let mut best: Option<(usize, f64)> = None;
        for (euclid, i) in order {
            if best.is_some_and(|(_, d)| euclid >= d) {
                break;
            }
            if let Some(d) = self.geodesic_between(a, &targets[i])
                && best.is_none_or(|(_, bd)| d < bd)
            {
                best = Some((i, d));
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(size: f64) -> LayerInput {
        LayerInput {
            floor: 0,
            z_m: 0.0,
            vertices: vec![[0.0, 0.0, 0.0], [size, 0.0, 0.0], [size, size, 0.0], [0.0, size, 0.0]],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
            has_heights: false,
        }
    }

    #[test]
    fn navmesh_is_send_and_sync() {
        fn assert_sync<T: Send + Sync>() {}
        assert_sync::<NavMesh>();
    }

    /// A straight line across a 10 m square: 3-4-5 triangle, 5 m.
    #[test]
    fn straight_line_in_a_square() {
        let mesh = NavMesh::new(vec![square(10.0)], vec![]).unwrap();
        let d = mesh.geodesic(&Point3::new(1.0, 1.0, 0.0), &Point3::new(4.0, 5.0, 0.0)).unwrap().unwrap();
        assert!((d - 5.0).abs() < 1e-5, "{d}");
        assert!((mesh.area_m2() - 100.0).abs() < 1e-9);
        assert_eq!(mesh.islands().len(), 1);
    }

    #[test]
    fn off_mesh_points_are_errors_and_snap_brings_them_back() {
        let mesh = NavMesh::new(vec![square(10.0)], vec![]).unwrap();
        let off = Point3::new(12.0, 5.0, 0.0);
        assert!(matches!(mesh.geodesic(&off, &Point3::new(1.0, 1.0, 0.0)), Err(Error::OffMesh { .. })));
        let s = mesh.snap(&off, 3.0).unwrap();
        assert!((s.point - Point3::new(10.0, 5.0, 0.0)).norm() < 1e-9);
        assert!(mesh.snap(&off, 1.0).is_none());
        assert!(!mesh.is_navigable(&Point3::new(5.0, 5.0, 3.0)), "too far above the floor");
    }

    #[test]
    fn sampling_is_seeded_and_inside() {
        let mesh = NavMesh::new(vec![square(4.0)], vec![]).unwrap();
        let a = mesh.sample(500, 7, false);
        let b = mesh.sample(500, 7, false);
        assert_eq!(a, b);
        assert!(a.iter().all(|l| mesh.is_navigable(&l.point)));
        let mean_x = a.iter().map(|l| l.point.x).sum::<f64>() / 500.0;
        assert!((mean_x - 2.0).abs() < 0.2, "{mean_x}");
    }
}
