//! Floor plans: per floor an outer boundary and holes (walls, furniture footprints), and stairs between
//! floors. This is how the embedded world describes its houses.
//!
//! Each floor is rasterised at `resolution_m` (a cell is free when its centre is inside the outer boundary
//! and outside every hole) and goes through the raster pipeline, which inflates obstacles by the agent
//! radius. A stair is a connector from a point on its lower floor to a point on its upper floor, walked at
//! its 3-D length (the climb counts).

use nalgebra::Point3;

use super::raster::{FreeMask, RasterParams, mask_to_layer};
use crate::error::{Error, Result};
use crate::mesh::{Connector, NavMesh};

/// One floor of a plan.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Floor {
    /// Floor height, metres.
    pub z_m: f64,
    /// Outer boundary, `[x, y]` metres, either orientation.
    pub outer: Vec<[f64; 2]>,
    /// Holes: walls, furniture footprints, stairwells.
    pub holes: Vec<Vec<[f64; 2]>>,
}

/// A straight stair from `bottom` on floor `lower` to `top` on floor `upper`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Stair {
    /// Index of the lower floor.
    pub lower: usize,
    /// Where the stair starts on the lower floor, `[x, y]`.
    pub bottom: [f64; 2],
    /// Index of the upper floor.
    pub upper: usize,
    /// Where the stair ends on the upper floor, `[x, y]`.
    pub top: [f64; 2],
}

/// A multi-floor plan.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FloorPlan {
    /// The floors, lowest first.
    pub floors: Vec<Floor>,
    /// Stairs between floors.
    pub stairs: Vec<Stair>,
}

/// How a plan becomes a navmesh.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FloorPlanParams {
    /// Raster cell size, metres.
    pub resolution_m: f64,
    /// The raster pipeline (agent radius, speck size, simplification).
    pub raster: RasterParams,
    /// How far a stair end may be from its floor's navigable space before it is an error, metres.
    pub stair_snap_m: f64,
}

impl Default for FloorPlanParams {
    fn default() -> Self {
        Self { resolution_m: 0.05, raster: RasterParams::default(), stair_snap_m: 0.5 }
    }
}

fn inside(ring: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut c = false;
    let n = ring.len();
    for i in 0..n {
        let (a, b) = (ring[i], ring[(i + 1) % n]);
        if (a[1] > p[1]) != (b[1] > p[1]) && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0] {
            c = !c;
        }
    }
    c
}

impl FloorPlan {
    /// A plan of one floor and no stairs.
    pub fn single(floor: Floor) -> Self {
        Self { floors: vec![floor], stairs: vec![] }
    }

    /// Rasterises floor `index` into a free mask.
    pub fn floor_mask(&self, index: usize, resolution_m: f64) -> Result<FreeMask> {
        let floor = &self.floors[index];
        if floor.outer.len() < 3 {
            return Err(Error::BadInput(format!("floor {index}: the outer boundary needs at least 3 points")));
        }
        if floor.outer.iter().chain(floor.holes.iter().flatten()).any(|p| !p[0].is_finite() || !p[1].is_finite()) {
            return Err(Error::BadInput(format!("floor {index}: a boundary point is not finite")));
        }
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in &floor.outer {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let origin = [(lo[0] / resolution_m).floor() * resolution_m, (lo[1] / resolution_m).floor() * resolution_m];
        let width = ((hi[0] - origin[0]) / resolution_m).ceil() as usize;
        let height = ((hi[1] - origin[1]) / resolution_m).ceil() as usize;
        let mut free = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                let p = [origin[0] + (x as f64 + 0.5) * resolution_m, origin[1] + (y as f64 + 0.5) * resolution_m];
                free.push(inside(&floor.outer, p) && !floor.holes.iter().any(|h| inside(h, p)));
            }
        }
        Ok(FreeMask { width, height, resolution_m, origin, origin_yaw_rad: 0.0, free })
    }

    /// Builds the navmesh: one layer per floor, one connector per stair.
    pub fn build(&self, params: &FloorPlanParams) -> Result<NavMesh> {
        if self.floors.is_empty() {
            return Err(Error::BadInput("the floor plan has no floors".into()));
        }
        if !(params.resolution_m.is_finite() && params.resolution_m > 0.0) {
            return Err(Error::BadInput(format!("resolution must be positive, got {}", params.resolution_m)));
        }
        let mut layers = Vec::new();
        for (i, floor) in self.floors.iter().enumerate() {
            let mask = self.floor_mask(i, params.resolution_m)?;
            let (layer, _) = mask_to_layer(mask, &params.raster, i as u32, floor.z_m, &format!("floor {i}"))?;
            layers.push(layer);
        }
        // Locate stair ends on their floors (snapping a little, since inflation moves boundaries).
        let flat = NavMesh::new(layers.clone(), vec![])?;
        let mut connectors = Vec::new();
        for (s, stair) in self.stairs.iter().enumerate() {
            let mut ends = Vec::new();
            for (floor, xy) in [(stair.lower, stair.bottom), (stair.upper, stair.top)] {
                let Some(f) = self.floors.get(floor) else {
                    return Err(Error::BadInput(format!("stair {s} names floor {floor}, which does not exist")));
                };
                let p = Point3::new(xy[0], xy[1], f.z_m);
                let loc = flat.snap(&p, params.stair_snap_m).filter(|l| l.layer == floor).ok_or_else(|| {
                    Error::BadInput(format!(
                        "stair {s}: end ({:.2}, {:.2}) is not within {} m of floor {floor}'s navigable space",
                        xy[0], xy[1], params.stair_snap_m
                    ))
                })?;
                ends.push(loc.point);
            }
            connectors.push(Connector {
                kind: "stair".into(),
                layer_a: stair.lower,
                a: ends[0],
                layer_b: stair.upper,
                b: ends[1],
                length_m: (ends[1] - ends[0]).norm(),
            });
        }
        NavMesh::new(layers, connectors)
    }
}
