//! The navmesh: triangulated floors (layers), connectors between floors, islands, and every query.

use std::collections::HashMap;

use glam::{Vec2, Vec3};
use nalgebra::Point3;

use crate::error::{Error, Result};

/// How far above or below a layer's surface a query point may be and still be "on" it, metres.
pub const DEFAULT_VERTICAL_TOLERANCE_M: f64 = 1.0;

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

/// A uniform grid over a layer's bounding box listing the triangles that overlap each cell.
#[derive(Debug, Clone)]
struct TriangleGrid {
    min: [f64; 2],
    cell_m: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<u32>>,
}

impl TriangleGrid {
    fn new(vertices: &[[f64; 3]], triangles: &[[u32; 3]]) -> Self {
        let (mut min, mut max) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for v in vertices {
            for k in 0..2 {
                min[k] = min[k].min(v[k]);
                max[k] = max[k].max(v[k]);
            }
        }
        let area = ((max[0] - min[0]) * (max[1] - min[1])).max(1e-6);
        let cell_m = (area / triangles.len().max(1) as f64).sqrt().clamp(0.25, 4.0);
        let nx = (((max[0] - min[0]) / cell_m).ceil() as usize).max(1);
        let ny = (((max[1] - min[1]) / cell_m).ceil() as usize).max(1);
        let mut grid = Self { min, cell_m, nx, ny, cells: vec![Vec::new(); nx * ny] };
        for (t, tri) in triangles.iter().enumerate() {
            let (lo, hi) = tri_bounds(vertices, tri);
            let (x0, y0) = grid.cell_of(lo[0], lo[1]);
            let (x1, y1) = grid.cell_of(hi[0], hi[1]);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    grid.cells[y * nx + x].push(t as u32);
                }
            }
        }
        grid
    }

    fn cell_of(&self, x: f64, y: f64) -> (usize, usize) {
        let cx = ((x - self.min[0]) / self.cell_m).floor().clamp(0.0, (self.nx - 1) as f64) as usize;
        let cy = ((y - self.min[1]) / self.cell_m).floor().clamp(0.0, (self.ny - 1) as f64) as usize;
        (cx, cy)
    }

    /// Triangles in cells within `radius` of (x, y), deduplicated.
    fn near(&self, x: f64, y: f64, radius: f64) -> Vec<u32> {
        let (x0, y0) = self.cell_of(x - radius, y - radius);
        let (x1, y1) = self.cell_of(x + radius, y + radius);
        let mut out = Vec::new();
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                out.extend_from_slice(&self.cells[cy * self.nx + cx]);
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }
}

fn tri_bounds(vertices: &[[f64; 3]], tri: &[u32; 3]) -> ([f64; 2], [f64; 2]) {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for &i in tri {
        let v = vertices[i as usize];
        for k in 0..2 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    (lo, hi)
}

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// The closest point to `p` on segment `ab`, in 2-D.
fn closest_on_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    [a[0] + t * dx, a[1] + t * dy]
}

/// One triangulated layer with its path engine.
#[derive(Debug)]
pub struct Layer {
    /// Floor index.
    pub floor: u32,
    /// Nominal floor height, metres.
    pub z_m: f64,
    vertices: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
    areas: Vec<f64>,
    has_heights: bool,
    grid: TriangleGrid,
    engine: polyanya::Mesh,
}

impl Layer {
    fn new(input: LayerInput) -> Result<Self> {
        let LayerInput { floor, z_m, vertices, triangles, has_heights } = input;
        for (i, v) in vertices.iter().enumerate() {
            if !v.iter().all(|c| c.is_finite()) {
                return Err(Error::BadInput(format!("layer {floor}: vertex {i} is not finite: {v:?}")));
            }
        }
        // Keep proper triangles, counter-clockwise, and only the vertices they use.
        let mut used = vec![u32::MAX; vertices.len()];
        let mut kept_vertices = Vec::new();
        let mut kept = Vec::new();
        for (t, tri) in triangles.iter().enumerate() {
            if tri.iter().any(|&i| i as usize >= vertices.len()) {
                return Err(Error::BadInput(format!("layer {floor}: triangle {t} names a vertex that does not exist")));
            }
            let p = |i: u32| [vertices[i as usize][0], vertices[i as usize][1]];
            let area2 = cross(p(tri[0]), p(tri[1]), p(tri[2]));
            if area2.abs() < 1e-12 {
                continue;
            }
            let ordered = if area2 > 0.0 { *tri } else { [tri[0], tri[2], tri[1]] };
            let mut mapped = [0u32; 3];
            for (k, &i) in ordered.iter().enumerate() {
                if used[i as usize] == u32::MAX {
                    used[i as usize] = kept_vertices.len() as u32;
                    let mut v = vertices[i as usize];
                    if !has_heights {
                        v[2] = z_m;
                    }
                    kept_vertices.push(v);
                }
                mapped[k] = used[i as usize];
            }
            kept.push(mapped);
        }
        if kept.is_empty() {
            return Err(Error::NoFreeSpace { what: format!("layer {floor}"), hint: String::new() });
        }
        let areas = kept
            .iter()
            .map(|t| {
                let p = |i: u32| [kept_vertices[i as usize][0], kept_vertices[i as usize][1]];
                cross(p(t[0]), p(t[1]), p(t[2])) / 2.0
            })
            .collect();
        let engine = if has_heights {
            let mut engine = polyanya::Mesh {
                layers: vec![engine_layer(floor, &kept_vertices, &kept, true)?],
                ..Default::default()
            };
            engine.bake();
            engine
        } else {
            let mut engine = engine_layer(floor, &kept_vertices, &kept, false)
                .map(|layer| polyanya::Mesh { layers: vec![layer], ..Default::default() })?;
            // Merging triangles into convex polygons shrinks the search; only safe on flat layers. Each pass
            // merges pairs, so repeat until nothing merges (bounded, in case of a pathological mesh).
            for _ in 0..16 {
                if !engine.merge_polygons() {
                    break;
                }
            }
            engine.bake();
            engine
        };
        let grid = TriangleGrid::new(&kept_vertices, &kept);
        Ok(Self { floor, z_m, vertices: kept_vertices, triangles: kept, areas, has_heights, grid, engine })
    }

    /// Vertices `[x, y, z]`.
    pub fn vertices(&self) -> &[[f64; 3]] {
        &self.vertices
    }

    /// Triangles (counter-clockwise vertex indices).
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Number of convex polygons the path engine searches (triangles merged on flat layers).
    pub fn polygon_count(&self) -> usize {
        self.engine.layers.iter().map(|l| l.polygons.len()).sum()
    }

    /// Navigable area of the layer in plan view, m².
    pub fn area_m2(&self) -> f64 {
        self.areas.iter().sum()
    }

    fn xy(&self, i: u32) -> [f64; 2] {
        let v = self.vertices[i as usize];
        [v[0], v[1]]
    }

    fn contains(&self, t: u32, p: [f64; 2]) -> bool {
        let tri = self.triangles[t as usize];
        let eps = -1e-9;
        cross(self.xy(tri[0]), self.xy(tri[1]), p) >= eps
            && cross(self.xy(tri[1]), self.xy(tri[2]), p) >= eps
            && cross(self.xy(tri[2]), self.xy(tri[0]), p) >= eps
    }

    /// The surface height at `p` inside triangle `t` (barycentric).
    fn height_in(&self, t: u32, p: [f64; 2]) -> f64 {
        if !self.has_heights {
            return self.z_m;
        }
        let tri = self.triangles[t as usize];
        let (a, b, c) = (self.xy(tri[0]), self.xy(tri[1]), self.xy(tri[2]));
        let area = cross(a, b, c);
        let wa = cross(b, c, p) / area;
        let wb = cross(c, a, p) / area;
        let wc = 1.0 - wa - wb;
        wa * self.vertices[tri[0] as usize][2]
            + wb * self.vertices[tri[1] as usize][2]
            + wc * self.vertices[tri[2] as usize][2]
    }

    /// Triangles containing `p` in plan view, with the surface height there.
    fn locate(&self, p: [f64; 2]) -> Vec<(u32, f64)> {
        self.grid
            .near(p[0], p[1], 0.0)
            .into_iter()
            .filter(|&t| self.contains(t, p))
            .map(|t| (t, self.height_in(t, p)))
            .collect()
    }

    /// The closest point of the layer to `p` within `radius` (plan view): (triangle, point, distance).
    fn closest(&self, p: [f64; 2], radius: f64) -> Option<(u32, [f64; 2], f64)> {
        let mut best: Option<(u32, [f64; 2], f64)> = None;
        for t in self.grid.near(p[0], p[1], radius) {
            let q = if self.contains(t, p) {
                p
            } else {
                let tri = self.triangles[t as usize];
                let mut bq = p;
                let mut bd = f64::INFINITY;
                for k in 0..3 {
                    let c = closest_on_segment(p, self.xy(tri[k]), self.xy(tri[(k + 1) % 3]));
                    let d = (c[0] - p[0]).hypot(c[1] - p[1]);
                    if d < bd {
                        bd = d;
                        bq = c;
                    }
                }
                bq
            };
            let d = (q[0] - p[0]).hypot(q[1] - p[1]);
            if d <= radius && best.is_none_or(|b| d < b.2) {
                best = Some((t, q, d));
            }
        }
        best
    }

    /// The shortest path between two located points of this layer, as a 3-D polyline from `a` to `b`.
    fn path(&self, a: &Location, b: &Location) -> Option<Vec<Point3<f64>>> {
        if (a.point - b.point).norm() < 1e-9 {
            return Some(vec![a.point, b.point]);
        }
        let (fa, fb) = (Vec2::new(a.point.x as f32, a.point.y as f32), Vec2::new(b.point.x as f32, b.point.y as f32));
        let mut out = vec![a.point];
        if self.has_heights {
            let ca = self.engine.get_closest_point_at_height(fa, a.point.z as f32)?;
            let cb = self.engine.get_closest_point_at_height(fb, b.point.z as f32)?;
            let path = self.engine.path(ca, cb)?;
            let start = Vec3::new(fa.x, a.point.z as f32, fa.y);
            let end = Vec3::new(fb.x, b.point.z as f32, fb.y);
            let points = path.path_with_height(start, end, &self.engine)?;
            out.extend(points.iter().map(|v| Point3::new(f64::from(v.x), f64::from(v.z), f64::from(v.y))));
        } else {
            let path = self.engine.path(fa, fb)?;
            out.extend(path.path.iter().map(|v| Point3::new(f64::from(v.x), f64::from(v.y), self.z_m)));
        }
        // The engine works in f32: end exactly at the requested point.
        if let Some(last) = out.last_mut() {
            *last = b.point;
        }
        Some(out)
    }
}

/// One polyanya layer from triangles (vertex indices into `vertices`), with heights when asked.
fn engine_layer(floor: u32, vertices: &[[f64; 3]], triangles: &[[u32; 3]], heights: bool) -> Result<polyanya::Layer> {
    let trimesh = polyanya::Trimesh {
        vertices: vertices.iter().map(|v| Vec2::new(v[0] as f32, v[1] as f32)).collect(),
        triangles: triangles.iter().map(|t| [t[0] as usize, t[1] as usize, t[2] as usize]).collect(),
    };
    let mut mesh = polyanya::Mesh::try_from(trimesh)
        .map_err(|e| Error::BadInput(format!("layer {floor}: the path engine rejected the mesh: {e}")))?;
    let mut layer = mesh.layers.remove(0);
    if heights {
        layer
            .set_heights(vertices.iter().map(|v| v[2] as f32).collect())
            .map_err(|e| Error::BadInput(format!("layer {floor}: heights rejected: {e}")))?;
    }
    Ok(layer)
}

/// Whether two triangles overlap in plan view (interiors intersect; touching does not count).
fn triangles_overlap(a: [[f64; 2]; 3], b: [[f64; 2]; 3]) -> bool {
    for tri in [a, b] {
        for k in 0..3 {
            let (p, q) = (tri[k], tri[(k + 1) % 3]);
            let axis = [q[1] - p[1], p[0] - q[0]];
            let project = |t: &[[f64; 2]; 3]| {
                let d: Vec<f64> = t.iter().map(|v| v[0] * axis[0] + v[1] * axis[1]).collect();
                (d.iter().copied().fold(f64::INFINITY, f64::min), d.iter().copied().fold(f64::NEG_INFINITY, f64::max))
            };
            let ((amin, amax), (bmin, bmax)) = (project(&a), project(&b));
            let eps = 1e-7 * (axis[0].abs() + axis[1].abs()).max(1e-12);
            if amax <= bmin + eps || bmax <= amin + eps {
                return false;
            }
        }
    }
    true
}

/// Spacing of the crossing points placed along a seam between split parts, metres. Crossing at the nearest
/// sampled point instead of the optimal one adds about (spacing/2)²/d to a path (under 3 mm for d ≥ 1 m).
pub const SEAM_SPACING_M: f64 = 0.1;

/// Splits a surface whose parts may lie above one another (floors in a Habitat navmesh) into parts that never
/// overlap in plan view, by flood fill over shared edges, and joins the parts with zero-length connectors at
/// points along their shared edges. A 2-D path engine cannot search a surface that folds over itself (a
/// switchback stair), so the parts are searched separately and joined through the connectors.
fn split_overlapping(input: LayerInput, first_layer: usize) -> (Vec<LayerInput>, Vec<Connector>) {
    let LayerInput { floor, z_m, vertices, triangles, has_heights } = input;
    let xy = |t: &[u32; 3]| t.map(|i| [vertices[i as usize][0], vertices[i as usize][1]]);
    let mut edge_tris: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (t, tri) in triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            edge_tris.entry((a.min(b), a.max(b))).or_default().push(t);
        }
    }
    let cell = 1.0;
    let cells_of = |t: &[u32; 3]| {
        let (lo, hi) = tri_bounds(&vertices, t);
        let mut out = Vec::new();
        for cx in (lo[0] / cell).floor() as i64..=(hi[0] / cell).floor() as i64 {
            for cy in (lo[1] / cell).floor() as i64..=(hi[1] / cell).floor() as i64 {
                out.push((cx, cy));
            }
        }
        out
    };
    let mut part = vec![usize::MAX; triangles.len()];
    let mut parts: Vec<Vec<usize>> = Vec::new();
    for seed in 0..triangles.len() {
        if part[seed] != usize::MAX {
            continue;
        }
        let s = parts.len();
        parts.push(Vec::new());
        let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
        let mut queue = std::collections::VecDeque::from([seed]);
        while let Some(t) = queue.pop_front() {
            if part[t] != usize::MAX {
                continue;
            }
            let cells = cells_of(&triangles[t]);
            let overlaps = cells.iter().any(|c| {
                grid.get(c)
                    .is_some_and(|ts| ts.iter().any(|&o| triangles_overlap(xy(&triangles[o]), xy(&triangles[t]))))
            });
            if overlaps {
                continue;
            }
            part[t] = s;
            parts[s].push(t);
            for c in cells {
                grid.entry(c).or_default().push(t);
            }
            let tri = triangles[t];
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                for &n in &edge_tris[&(a.min(b), a.max(b))] {
                    if part[n] == usize::MAX {
                        queue.push_back(n);
                    }
                }
            }
        }
    }
    let layers: Vec<LayerInput> = parts
        .iter()
        .map(|tris| LayerInput {
            floor,
            z_m,
            vertices: vertices.clone(),
            triangles: tris.iter().map(|&t| triangles[t]).collect(),
            has_heights,
        })
        .collect();
    let mut connectors = Vec::new();
    let mut seen = std::collections::HashSet::new();
    let mut seams: Vec<(&(u32, u32), &Vec<usize>)> = edge_tris.iter().collect();
    seams.sort_by_key(|(e, _)| **e);
    for ((a, b), tris) in seams {
        let mut owners: Vec<usize> = tris.iter().map(|&t| part[t]).collect();
        owners.sort_unstable();
        owners.dedup();
        if owners.len() < 2 {
            continue;
        }
        let (va, vb) = (vertices[*a as usize], vertices[*b as usize]);
        let (pa, pb) = (Point3::new(va[0], va[1], va[2]), Point3::new(vb[0], vb[1], vb[2]));
        let pieces = ((pb - pa).norm() / SEAM_SPACING_M).ceil().max(1.0) as usize;
        for k in 0..=pieces {
            let q = pa + (pb - pa) * (k as f64 / pieces as f64);
            let key = [(q.x * 1e6).round() as i64, (q.y * 1e6).round() as i64, (q.z * 1e6).round() as i64];
            if !seen.insert(key) {
                continue;
            }
            for w in owners.windows(2) {
                connectors.push(Connector {
                    kind: "seam".into(),
                    layer_a: first_layer + w[0],
                    a: q,
                    layer_b: first_layer + w[1],
                    b: q,
                    length_m: 0.0,
                });
            }
        }
    }
    (layers, connectors)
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
}

/// One island (connected component of navigable space).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Island {
    /// Island id, in order of first appearance (layer, then triangle).
    pub id: u32,
    /// Plan-view area, m².
    pub area_m2: f64,
}

struct UnionFind(Vec<u32>);

impl UnionFind {
    fn find(&mut self, mut i: u32) -> u32 {
        while self.0[i as usize] != i {
            self.0[i as usize] = self.0[self.0[i as usize] as usize];
            i = self.0[i as usize];
        }
        i
    }
    fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.0[rb as usize] = ra;
        }
    }
}

impl NavMesh {
    /// Builds the mesh: path engines per layer, connectors checked against the layers, islands.
    pub fn new(layers: Vec<LayerInput>, connectors: Vec<Connector>) -> Result<Self> {
        if layers.is_empty() {
            return Err(Error::NoFreeSpace { what: "the navmesh".into(), hint: " (no layers)".into() });
        }
        // Surfaces that fold over themselves are split into non-overlapping parts joined by seams.
        let mut split_layers = Vec::new();
        let mut parts_of = Vec::new();
        let mut connectors = connectors;
        let user_connectors = connectors.len();
        for input in layers {
            let first = split_layers.len();
            if input.has_heights {
                let (parts, seams) = split_overlapping(input, split_layers.len());
                split_layers.extend(parts);
                connectors.extend(seams);
            } else {
                split_layers.push(input);
            }
            parts_of.push(first..split_layers.len());
        }
        let layers = split_layers.into_iter().map(Layer::new).collect::<Result<Vec<_>>>()?;
        // User connectors name input layers: point them at the part of that layer their end lies on.
        for (ci, c) in connectors.iter_mut().take(user_connectors).enumerate() {
            for (layer, p) in [(&mut c.layer_a, c.a), (&mut c.layer_b, c.b)] {
                let Some(range) = parts_of.get(*layer) else {
                    return Err(Error::BadInput(format!("connector {ci} names layer {layer}, which does not exist")));
                };
                let found = range.clone().find(|&part| {
                    layers[part].locate([p.x, p.y]).iter().any(|(_, h)| (h - p.z).abs() <= DEFAULT_VERTICAL_TOLERANCE_M)
                });
                *layer = found.ok_or_else(|| {
                    Error::BadInput(format!(
                        "connector {ci} ({}) end ({:.3}, {:.3}, {:.3}) is not on layer {layer}",
                        c.kind, p.x, p.y, p.z
                    ))
                })?;
            }
        }
        let mut mesh = Self {
            layers,
            connectors: Vec::new(),
            island_of: Vec::new(),
            island_areas: Vec::new(),
            vertical_tolerance_m: DEFAULT_VERTICAL_TOLERANCE_M,
            nodes: Vec::new(),
            node_dist: Vec::new(),
        };
        // Islands: triangles sharing an edge, then connectors.
        let offsets: Vec<u32> = mesh
            .layers
            .iter()
            .scan(0u32, |acc, l| {
                let o = *acc;
                *acc += l.triangles.len() as u32;
                Some(o)
            })
            .collect();
        let total: u32 = mesh.layers.iter().map(|l| l.triangles.len() as u32).sum();
        let mut uf = UnionFind((0..total).collect());
        for (li, layer) in mesh.layers.iter().enumerate() {
            let mut edge_owner: HashMap<(u32, u32), u32> = HashMap::new();
            for (t, tri) in layer.triangles.iter().enumerate() {
                for k in 0..3 {
                    let (a, b) = (tri[k], tri[(k + 1) % 3]);
                    let key = (a.min(b), a.max(b));
                    let g = offsets[li] + t as u32;
                    if let Some(&other) = edge_owner.get(&key) {
                        uf.union(other, g);
                    } else {
                        edge_owner.insert(key, g);
                    }
                }
            }
        }
        for (ci, c) in connectors.iter().enumerate() {
            let ends = [(c.layer_a, c.a), (c.layer_b, c.b)];
            let mut ids = Vec::new();
            for (layer, p) in ends {
                let Some(l) = mesh.layers.get(layer) else {
                    return Err(Error::BadInput(format!("connector {ci} names layer {layer}, which does not exist")));
                };
                let Some(loc) = mesh.locate_in(layer, l, &p) else {
                    return Err(Error::BadInput(format!(
                        "connector {ci} ({}) end ({:.3}, {:.3}, {:.3}) is not on layer {layer}",
                        c.kind, p.x, p.y, p.z
                    )));
                };
                ids.push(offsets[layer] + loc.triangle);
            }
            if !(c.length_m.is_finite() && c.length_m >= 0.0) {
                return Err(Error::BadInput(format!("connector {ci} has length {}", c.length_m)));
            }
            uf.union(ids[0], ids[1]);
        }
        mesh.connectors = connectors;
        let mut compact: HashMap<u32, u32> = HashMap::new();
        let mut areas = Vec::new();
        for (li, layer) in mesh.layers.iter().enumerate() {
            let mut ids = Vec::with_capacity(layer.triangles.len());
            for t in 0..layer.triangles.len() {
                let root = uf.find(offsets[li] + t as u32);
                let next = compact.len() as u32;
                let id = *compact.entry(root).or_insert(next);
                if id as usize == areas.len() {
                    areas.push(0.0);
                }
                areas[id as usize] += layer.areas[t];
                ids.push(id);
            }
            mesh.island_of.push(ids);
        }
        mesh.island_areas = areas;
        // Connector ends and the in-layer geodesics between them, once.
        let mut nodes = Vec::new();
        for c in &mesh.connectors {
            for (layer, p) in [(c.layer_a, c.a), (c.layer_b, c.b)] {
                let loc = mesh.locate_in(layer, &mesh.layers[layer], &p).ok_or_else(|| {
                    Error::BadInput(format!(
                        "connector end ({:.3}, {:.3}, {:.3}) is not on layer {layer}",
                        p.x, p.y, p.z
                    ))
                })?;
                nodes.push(loc);
            }
        }
        let n = nodes.len();
        let mut node_dist = vec![vec![f64::INFINITY; n]; n];
        for i in 0..n {
            node_dist[i][i] = 0.0;
            for j in (i + 1)..n {
                if nodes[i].layer == nodes[j].layer
                    && mesh.island_of(&nodes[i]) == mesh.island_of(&nodes[j])
                    && let Some(p) = mesh.layers[nodes[i].layer].path(&nodes[i], &nodes[j])
                {
                    let d = polyline_length(&p);
                    node_dist[i][j] = d;
                    node_dist[j][i] = d;
                }
            }
        }
        mesh.nodes = nodes;
        mesh.node_dist = node_dist;
        Ok(mesh)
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

    /// The shortest path between two locations.
    pub fn path_between(&self, a: &Location, b: &Location) -> Option<Vec<Point3<f64>>> {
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
        Ok(self.path(a, b)?.map(|p| polyline_length(&p)))
    }

    /// Geodesic between two locations.
    pub fn geodesic_between(&self, a: &Location, b: &Location) -> Option<f64> {
        self.path_between(a, b).map(|p| polyline_length(&p))
    }

    /// The geodesic from `a` to `b` if it is at most `radius_m`, else `None`. Pairs whose 3-D straight-line
    /// distance already exceeds the radius (or on different islands) return at once, with no search.
    pub fn geodesic_within(&self, a: &Location, b: &Location, radius_m: f64) -> Option<f64> {
        if (a.point - b.point).norm() > radius_m {
            return None;
        }
        self.geodesic_between(a, b).filter(|d| *d <= radius_m)
    }

    /// Geodesics from `a` to every target (`None` where unreachable). Targets must be on the mesh.
    pub fn geodesics_from(&self, a: &Point3<f64>, targets: &[Point3<f64>]) -> Result<Vec<Option<f64>>> {
        let la = self.require(a)?;
        targets.iter().map(|t| Ok(self.geodesic_between(&la, &self.require(t)?))).collect()
    }

    /// The nearest target by geodesic, with its index: targets are tried in order of straight-line distance
    /// and the search stops once that lower bound exceeds the best geodesic found.
    pub fn nearest_geodesic(&self, a: &Location, targets: &[Location]) -> Option<(usize, f64)> {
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

    /// Dijkstra over {a, b, connector ends}: in-layer geodesics (precomputed between connector ends) and the
    /// connectors themselves as edges; the winning hops are then expanded into polylines.
    fn path_via_connectors(&self, a: &Location, b: &Location) -> Option<Vec<Point3<f64>>> {
        let m = self.nodes.len();
        // Graph nodes: 0..m connector ends, m = a, m + 1 = b.
        let (ia, ib) = (m, m + 1);
        let all: Vec<&Location> = self.nodes.iter().chain([a, b]).collect();
        let in_layer = |i: usize, j: usize| -> f64 {
            if i < m && j < m {
                return self.node_dist[i][j];
            }
            let (x, y) = (all[i], all[j]);
            if x.layer != y.layer || self.island_of(x) != self.island_of(y) {
                return f64::INFINITY;
            }
            self.layers[x.layer].path(x, y).map_or(f64::INFINITY, |p| polyline_length(&p))
        };
        let mut to_b = vec![f64::INFINITY; m + 2];
        for (j, slot) in to_b.iter_mut().enumerate().take(m) {
            *slot = in_layer(j, ib);
        }
        let n = m + 2;
        let mut dist = vec![f64::INFINITY; n];
        let mut prev: Vec<Option<usize>> = vec![None; n];
        let mut done = vec![false; n];
        dist[ia] = 0.0;
        for _ in 0..n {
            let Some(u) =
                (0..n).filter(|&i| !done[i] && dist[i].is_finite()).min_by(|&x, &y| dist[x].total_cmp(&dist[y]))
            else {
                break;
            };
            done[u] = true;
            if u == ib {
                break;
            }
            for v in 0..n {
                if done[v] || v == ia {
                    continue;
                }
                let mut w = if v == ib {
                    if u == ia { in_layer(ia, ib) } else { to_b[u] }
                } else if u == ia {
                    in_layer(ia, v)
                } else {
                    self.node_dist[u][v]
                };
                // The connector itself: its two ends are nodes 2k and 2k + 1.
                if u < m && v < m && u / 2 == v / 2 && u != v {
                    w = w.min(self.connectors[u / 2].length_m);
                }
                if dist[u] + w < dist[v] {
                    dist[v] = dist[u] + w;
                    prev[v] = Some(u);
                }
            }
        }
        if !dist[ib].is_finite() {
            return None;
        }
        let mut hops = vec![ib];
        while let Some(u) = prev[*hops.last()?] {
            hops.push(u);
        }
        hops.reverse();
        let mut out = vec![a.point];
        for w in hops.windows(2) {
            let (x, y) = (all[w[0]], all[w[1]]);
            let connector_hop = w[0] < m && w[1] < m && w[0] / 2 == w[1] / 2;
            let same = x.layer == y.layer
                && !(connector_hop && self.connectors[w[0] / 2].length_m < self.node_dist[w[0]][w[1]]);
            if same {
                out.extend(self.layers[x.layer].path(x, y)?.into_iter().skip(1));
            } else {
                out.push(y.point);
            }
        }
        Some(out)
    }

    /// `count` points drawn uniformly by area (seeded), from every island or only the largest.
    ///
    /// Deterministic: the same mesh, count and seed give the same points. Uses NumPy's PCG64 stream.
    pub fn sample(&self, count: usize, seed: u64, largest_island_only: bool) -> Vec<Location> {
        let keep = largest_island_only.then(|| self.largest_island());
        let mut cumulative = Vec::new();
        let mut index = Vec::new();
        let mut total = 0.0;
        for (li, layer) in self.layers.iter().enumerate() {
            for (t, a) in layer.areas.iter().enumerate() {
                if keep.is_some_and(|k| self.island_of[li][t] != k) {
                    continue;
                }
                total += a;
                cumulative.push(total);
                index.push((li, t as u32));
            }
        }
        let mut rng = sstg_core::stats::numpy::Pcg64::from_seed(u128::from(seed));
        (0..count)
            .map(|_| {
                let r = rng.next_f64() * total;
                let k = cumulative.partition_point(|c| *c <= r).min(index.len() - 1);
                let (li, t) = index[k];
                let layer = &self.layers[li];
                let tri = layer.triangles[t as usize];
                let (r1, r2) = (rng.next_f64().sqrt(), rng.next_f64());
                let (a, b, c) = (layer.xy(tri[0]), layer.xy(tri[1]), layer.xy(tri[2]));
                let p = [
                    (1.0 - r1) * a[0] + r1 * (1.0 - r2) * b[0] + r1 * r2 * c[0],
                    (1.0 - r1) * a[1] + r1 * (1.0 - r2) * b[1] + r1 * r2 * c[1],
                ];
                Location { layer: li, triangle: t, point: Point3::new(p[0], p[1], layer.height_in(t, p)) }
            })
            .collect()
    }

    /// Boundary edges of every layer (edges used by one triangle only), as 3-D segments.
    pub fn boundary_edges(&self) -> Vec<(usize, Point3<f64>, Point3<f64>)> {
        let mut out = Vec::new();
        for (li, layer) in self.layers.iter().enumerate() {
            let mut count: HashMap<(u32, u32), u32> = HashMap::new();
            for tri in &layer.triangles {
                for k in 0..3 {
                    let (a, b) = (tri[k], tri[(k + 1) % 3]);
                    *count.entry((a.min(b), a.max(b))).or_default() += 1;
                }
            }
            let mut edges: Vec<(u32, u32)> = count.into_iter().filter(|(_, c)| *c == 1).map(|(e, _)| e).collect();
            edges.sort_unstable();
            for (a, b) in edges {
                let (va, vb) = (layer.vertices[a as usize], layer.vertices[b as usize]);
                out.push((li, Point3::new(va[0], va[1], va[2]), Point3::new(vb[0], vb[1], vb[2])));
            }
        }
        out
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
