//! One triangulated layer (a floor, or a part of a folded surface) with its polyanya path engine.

use glam::{Vec2, Vec3};
use nalgebra::Point3;

use super::grid::{TriangleGrid, closest_on_segment, cross};
use super::{LayerInput, Location};
use crate::error::{Error, Result};

/// One triangulated layer with its path engine.
#[derive(Debug)]
pub struct Layer {
    /// Floor index.
    pub floor: u32,
    /// Nominal floor height, metres.
    pub z_m: f64,
    pub(super) vertices: Vec<[f64; 3]>,
    pub(super) triangles: Vec<[u32; 3]>,
    pub(super) areas: Vec<f64>,
    pub(super) has_heights: bool,
    pub(super) grid: TriangleGrid,
    /// The path engine, built on first use (see [`Self::deferred`]); the error if it would not build.
    engine: std::sync::OnceLock<std::result::Result<polyanya::Mesh, String>>,
    /// Whether a failed engine has been reported.
    reported: std::sync::Once,
}

impl Layer {
    /// The layer of `input`, its path engine built (an input the engine rejects is an error here).
    pub(super) fn new(input: LayerInput) -> Result<Self> {
        let layer = Self::deferred(input)?;
        match layer.engine.get_or_init(|| layer.build_engine()) {
            Ok(_) => Ok(layer),
            Err(e) => Err(Error::BadInput(e.clone())),
        }
    }

    /// The layer of `input` with its path engine left for its first path: for a layer read back from a kept
    /// mesh, whose engine built from the same triangles when it was made (most readers only ever ask the
    /// corner graph, and building the engine is much of the cost of reading a mesh).
    pub(super) fn deferred(input: LayerInput) -> Result<Self> {
        let LayerInput { floor, z_m, vertices, triangles, has_heights } = input;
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
        let grid = TriangleGrid::new(&kept_vertices, &kept);
        Ok(Self {
            floor,
            z_m,
            vertices: kept_vertices,
            triangles: kept,
            areas,
            has_heights,
            grid,
            engine: std::sync::OnceLock::new(),
            reported: std::sync::Once::new(),
        })
    }

    fn build_engine(&self) -> std::result::Result<polyanya::Mesh, String> {
        let (floor, vertices, triangles) = (self.floor, &self.vertices, &self.triangles);
        let engine = if self.has_heights {
            let mut engine = polyanya::Mesh {
                layers: vec![engine_layer(floor, vertices, triangles, true).map_err(|e| e.to_string())?],
                ..Default::default()
            };
            engine.bake();
            engine
        } else {
            let mut engine = engine_layer(floor, vertices, triangles, false)
                .map(|layer| polyanya::Mesh { layers: vec![layer], ..Default::default() })
                .map_err(|e| e.to_string())?;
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
        Ok(engine)
    }

    /// The path engine, built now if it was deferred; `None`, reported once, if it will not build (a kept mesh
    /// whose triangles the engine rejects: it was not written by this build's [`Self::new`]).
    fn engine(&self) -> Option<&polyanya::Mesh> {
        match self.engine.get_or_init(|| self.build_engine()) {
            Ok(engine) => Some(engine),
            Err(e) => {
                self.reported.call_once(|| eprintln!("{e}: no paths on this layer"));
                None
            }
        }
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
        self.engine().map_or(0, |e| e.layers.iter().map(|l| l.polygons.len()).sum())
    }

    /// Navigable area of the layer in plan view, m².
    pub fn area_m2(&self) -> f64 {
        self.areas.iter().sum()
    }

    pub(super) fn xy(&self, i: u32) -> [f64; 2] {
        let v = self.vertices[i as usize];
        [v[0], v[1]]
    }

    pub(super) fn contains(&self, t: u32, p: [f64; 2]) -> bool {
        let tri = self.triangles[t as usize];
        let eps = -1e-9;
        cross(self.xy(tri[0]), self.xy(tri[1]), p) >= eps
            && cross(self.xy(tri[1]), self.xy(tri[2]), p) >= eps
            && cross(self.xy(tri[2]), self.xy(tri[0]), p) >= eps
    }

    /// The surface height at `p` inside triangle `t` (barycentric).
    pub(super) fn height_in(&self, t: u32, p: [f64; 2]) -> f64 {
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
    pub(super) fn locate(&self, p: [f64; 2]) -> Vec<(u32, f64)> {
        self.grid
            .near(p[0], p[1], 0.0)
            .into_iter()
            .filter(|&t| self.contains(t, p))
            .map(|t| (t, self.height_in(t, p)))
            .collect()
    }

    /// The closest point of the layer to `p` within `radius` (plan view): (triangle, point, distance).
    pub(super) fn closest(&self, p: [f64; 2], radius: f64) -> Option<(u32, [f64; 2], f64)> {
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
    pub(super) fn path(&self, a: &Location, b: &Location) -> Option<Vec<Point3<f64>>> {
        if (a.point - b.point).norm() < 1e-9 {
            return Some(vec![a.point, b.point]);
        }
        let (fa, fb) = (Vec2::new(a.point.x as f32, a.point.y as f32), Vec2::new(b.point.x as f32, b.point.y as f32));
        let mut out = vec![a.point];
        let engine = self.engine()?;
        if self.has_heights {
            let ca = engine.get_closest_point_at_height(fa, a.point.z as f32)?;
            let cb = engine.get_closest_point_at_height(fb, b.point.z as f32)?;
            let path = engine.path(ca, cb)?;
            let start = Vec3::new(fa.x, a.point.z as f32, fa.y);
            let end = Vec3::new(fb.x, b.point.z as f32, fb.y);
            let points = path.path_with_height(start, end, engine)?;
            out.extend(points.iter().map(|v| Point3::new(f64::from(v.x), f64::from(v.z), f64::from(v.y))));
        } else {
            let path = engine.path(fa, fb)?;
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
pub(super) fn engine_layer(
    floor: u32,
    vertices: &[[f64; 3]],
    triangles: &[[u32; 3]],
    heights: bool,
) -> Result<polyanya::Layer> {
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
