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

/// Whether `p` is inside `ring` (even-odd rule): the per-point reference that [`mark_inside`] answers a row at a
/// time.
#[cfg(test)]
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

/// Marks in `out` the cells of one row (centres `xs`, increasing, at height `py`) that [`inside`] finds inside
/// `ring`: a cell is inside when an odd number of the ring's crossings of the row lie to its right, which for
/// sorted crossings `c` is `c[2k] <= x < c[2k + 1]`.
fn mark_inside(ring: &[[f64; 2]], py: f64, xs: &[f64], crossings: &mut Vec<f64>, out: &mut [bool]) {
    crossings.clear();
    let n = ring.len();
    for i in 0..n {
        let (a, b) = (ring[i], ring[(i + 1) % n]);
        if (a[1] > py) != (b[1] > py) {
            crossings.push((b[0] - a[0]) * (py - a[1]) / (b[1] - a[1]) + a[0]);
        }
    }
    if crossings.is_empty() {
        return;
    }
    crossings.sort_by(f64::total_cmp);
    if crossings.len() % 2 == 1 || crossings.iter().any(|c| c.is_nan()) {
        // Not a closed ring's crossings (cannot happen for finite points); ask every cell.
        for (o, &x) in out.iter_mut().zip(xs) {
            *o |= crossings.iter().filter(|&&c| x < c).count() % 2 == 1;
        }
        return;
    }
    for pair in crossings.chunks_exact(2) {
        let from = xs.partition_point(|&x| x < pair[0]);
        let to = xs.partition_point(|&x| x < pair[1]);
        for o in &mut out[from..to.max(from)] {
            *o = true;
        }
    }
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
        // Row by row: a ring's edges cross a row's centre line at the same abscissae for every cell of the row,
        // so each ring gives the row a set of intervals, and the cells are exactly those `inside` accepts.
        let xs: Vec<f64> = (0..width).map(|x| origin[0] + (x as f64 + 0.5) * resolution_m).collect();
        let mut free = Vec::with_capacity(width * height);
        let (mut row, mut hole, mut crossings) = (vec![false; width], vec![false; width], Vec::new());
        for y in 0..height {
            let py = origin[1] + (y as f64 + 0.5) * resolution_m;
            row.fill(false);
            hole.fill(false);
            mark_inside(&floor.outer, py, &xs, &mut crossings, &mut row);
            for h in &floor.holes {
                mark_inside(h, py, &xs, &mut crossings, &mut hole);
            }
            free.extend(row.iter().zip(&hole).map(|(&r, &h)| r && !h));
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

/// A fixed 16 × 12 m apartment: six rooms on a hallway, 0.1 m walls, 0.9 m doors, furniture footprints, and
/// (with `two_floors`) a 6 × 4 m loft at 3 m reached by a straight stair. A test and benchmark fixture
/// (`sstg map info builtin:apartment`); the procedural houses of the embedded world are more varied.
pub fn example_apartment(two_floors: bool) -> FloorPlan {
    let r = |x0: f64, y0: f64, x1: f64, y1: f64| vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]];
    let mut holes = Vec::new();
    // Hallway y in [5, 7] along x; rooms below (y < 5) and above (y > 7).
    // Horizontal walls at y = 5 and y = 7 with a door (0.9 m) into each room.
    for (y, doors) in [(4.95, [1.5, 6.5, 12.0]), (6.95, [2.0, 8.0, 13.0])] {
        let mut x = 0.0;
        for d in doors {
            holes.push(r(x, y, d, y + 0.1));
            x = d + 0.9;
        }
        holes.push(r(x, y, 16.0, y + 0.1));
    }
    // Vertical walls between rooms.
    for x in [5.0, 11.0] {
        holes.push(r(x - 0.05, 0.0, x + 0.05, 4.95));
    }
    for x in [6.0, 11.5] {
        holes.push(r(x - 0.05, 7.05, x + 0.05, 12.0));
    }
    // Furniture: a bed, a sofa, a table, a desk, a wardrobe, a bathtub, a kitchen counter.
    for f in [
        r(1.0, 1.0, 3.0, 3.2),
        r(6.0, 0.3, 8.4, 1.2),
        r(7.5, 2.5, 9.0, 3.5),
        r(12.0, 0.2, 13.4, 0.8),
        r(14.5, 2.0, 15.8, 4.5),
        r(0.2, 10.5, 2.0, 11.8),
        r(7.0, 11.2, 11.0, 11.8),
        r(13.0, 9.0, 14.2, 10.2),
    ] {
        holes.push(f);
    }
    let ground = Floor { z_m: 0.0, outer: r(0.0, 0.0, 16.0, 12.0), holes };
    if !two_floors {
        return FloorPlan::single(ground);
    }
    let loft = Floor { z_m: 3.0, outer: r(0.0, 7.05, 6.0, 12.0), holes: vec![r(2.5, 9.5, 4.0, 11.0)] };
    // The stair runs up the hallway's west end: from (4.5, 6.0) on the ground to (1.0, 8.0) on the loft.
    FloorPlan {
        floors: vec![ground, loft],
        stairs: vec![Stair { lower: 0, bottom: [4.5, 6.0], upper: 1, top: [1.0, 8.0] }],
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// The cell-by-cell rule the row-by-row rasterisation replaces.
    fn mask_by_cells(floor: &Floor, mask: &FreeMask) -> Vec<bool> {
        let r = mask.resolution_m;
        let mut free = Vec::new();
        for y in 0..mask.height {
            for x in 0..mask.width {
                let p = [mask.origin[0] + (x as f64 + 0.5) * r, mask.origin[1] + (y as f64 + 0.5) * r];
                free.push(inside(&floor.outer, p) && !floor.holes.iter().any(|h| inside(h, p)));
            }
        }
        free
    }

    #[test]
    fn rows_give_the_cells_the_point_test_gives() {
        // Star-shaped rings with many vertices, holes that overlap each other and the boundary, vertices on
        // cell centres' rows, and a few resolutions.
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let ring = |cx: f64, cy: f64, r: f64, n: usize, next: &mut dyn FnMut() -> f64| -> Vec<[f64; 2]> {
            (0..n)
                .map(|i| {
                    let a = i as f64 / n as f64 * std::f64::consts::TAU;
                    let rr = r * (0.3 + 0.7 * next());
                    // Every fourth vertex on a row of cell centres (0.05 m cells: centres at k*0.05 + 0.025).
                    let y = cy + rr * a.sin();
                    let y = if i % 4 == 0 { (y / 0.05).floor() * 0.05 + 0.025 } else { y };
                    [cx + rr * a.cos(), y]
                })
                .collect()
        };
        for case in 0..40 {
            let outer = ring(5.0, 4.0, 4.0, 5 + case % 17, &mut next);
            let holes = (0..case % 9)
                .map(|_| ring(2.0 + 6.0 * next(), 1.0 + 6.0 * next(), 1.0, 4 + case % 5, &mut next))
                .collect();
            let floor = Floor { z_m: 0.0, outer, holes };
            let plan = FloorPlan::single(floor.clone());
            for resolution in [0.05, 0.1, 0.037] {
                let mask = plan.floor_mask(0, resolution).unwrap();
                assert_eq!(mask.free, mask_by_cells(&floor, &mask), "case {case}, resolution {resolution}");
            }
        }
    }
}
