//! Free-cell masks to triangulated layers.

use std::collections::HashMap;

use crate::error::{Error, Result};
use crate::mesh::LayerInput;

/// Parameters of the raster pipeline.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RasterParams {
    /// Agent radius: free space closer than this to an obstacle is removed, metres.
    pub agent_radius_m: f64,
    /// Free regions smaller than this are dropped (before and after inflation), m².
    pub min_region_area_m2: f64,
    /// Largest distance a simplified boundary may move from the traced cell boundary, in cells.
    pub simplify_cells: f64,
}

impl Default for RasterParams {
    fn default() -> Self {
        Self { agent_radius_m: 0.1, min_region_area_m2: 0.25, simplify_cells: 0.5 }
    }
}

/// A boolean grid of navigable cells. Cell (x, y) spans `[x, x+1] × [y, y+1]` cells from the origin; y grows
/// up (row 0 of a map image is the top row, so loaders flip it).
#[derive(Debug, Clone, PartialEq)]
pub struct FreeMask {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Cell size, metres.
    pub resolution_m: f64,
    /// Map-frame position of the corner of cell (0, 0), metres.
    pub origin: [f64; 2],
    /// Rotation of the grid about its origin, radians (map_server's origin yaw).
    pub origin_yaw_rad: f64,
    /// Row-major (y * width + x) navigability.
    pub free: Vec<bool>,
}

impl FreeMask {
    fn at(&self, x: i64, y: i64) -> bool {
        x >= 0
            && y >= 0
            && (x as usize) < self.width
            && (y as usize) < self.height
            && self.free[y as usize * self.width + x as usize]
    }

    /// Number of free cells.
    pub fn free_cells(&self) -> usize {
        self.free.iter().filter(|f| **f).count()
    }

    /// Map-frame position of grid corner (i, j) (in cells).
    pub fn corner_to_map(&self, i: f64, j: f64) -> [f64; 2] {
        let (s, c) = self.origin_yaw_rad.sin_cos();
        let (lx, ly) = (i * self.resolution_m, j * self.resolution_m);
        [self.origin[0] + c * lx - s * ly, self.origin[1] + s * lx + c * ly]
    }
}

/// 4-connected components of free cells: a label per cell (`u32::MAX` for non-free) and each size.
fn components(mask: &FreeMask) -> (Vec<u32>, Vec<usize>) {
    let mut label = vec![u32::MAX; mask.free.len()];
    let mut sizes = Vec::new();
    let mut stack = Vec::new();
    for start in 0..mask.free.len() {
        if !mask.free[start] || label[start] != u32::MAX {
            continue;
        }
        let id = sizes.len() as u32;
        let mut size = 0;
        label[start] = id;
        stack.push(start);
        while let Some(i) = stack.pop() {
            size += 1;
            let (x, y) = ((i % mask.width) as i64, (i / mask.width) as i64);
            for (dx, dy) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                let (nx, ny) = (x + dx, y + dy);
                if mask.at(nx, ny) {
                    let n = ny as usize * mask.width + nx as usize;
                    if label[n] == u32::MAX {
                        label[n] = id;
                        stack.push(n);
                    }
                }
            }
        }
        sizes.push(size);
    }
    (label, sizes)
}

/// Drops free regions with fewer than `min_cells` cells.
pub fn drop_small_regions(mask: &mut FreeMask, min_cells: usize) -> usize {
    let (label, sizes) = components(mask);
    let mut dropped = 0;
    for (i, l) in label.iter().enumerate() {
        if *l != u32::MAX && sizes[*l as usize] < min_cells {
            mask.free[i] = false;
            dropped += 1;
        }
    }
    dropped
}

/// Felzenszwalb–Huttenlocher 1-D squared distance transform, in place.
fn edt_1d(f: &mut [f64]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let mut v = vec![0usize; n];
    let mut z = vec![0.0; n + 1];
    let mut k = 0usize;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    let meet = |f: &[f64], q: usize, p: usize| {
        ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * q as f64 - 2.0 * p as f64)
    };
    for q in 1..n {
        let mut s = meet(f, q, v[k]);
        while s <= z[k] {
            k -= 1;
            s = meet(f, q, v[k]);
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    let mut d = vec![0.0; n];
    k = 0;
    for (q, out) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        *out = (q as f64 - p as f64).powi(2) + f[p];
    }
    f.copy_from_slice(&d);
}

/// Squared distance (in cells) from each cell centre to the nearest non-free cell centre; cells outside the
/// grid count as non-free.
fn squared_distance_to_obstacles(mask: &FreeMask) -> Vec<f64> {
    // Pad by one cell of obstacle on every side so the map edge counts.
    let (w, h) = (mask.width + 2, mask.height + 2);
    // Larger than any squared distance in the grid, small enough that f64 stays exact on integers.
    let big = ((w + h) as f64).powi(2) * 4.0 + 1.0;
    let mut g = vec![0.0; w * h];
    for y in 0..mask.height {
        for x in 0..mask.width {
            if mask.free[y * mask.width + x] {
                g[(y + 1) * w + x + 1] = big;
            }
        }
    }
    let mut col = vec![0.0; h];
    for x in 0..w {
        for y in 0..h {
            col[y] = g[y * w + x];
        }
        edt_1d(&mut col);
        for y in 0..h {
            g[y * w + x] = col[y];
        }
    }
    for y in 0..h {
        edt_1d(&mut g[y * w..(y + 1) * w]);
    }
    let mut out = vec![0.0; mask.free.len()];
    for y in 0..mask.height {
        for x in 0..mask.width {
            out[y * mask.width + x] = g[(y + 1) * w + x + 1];
        }
    }
    out
}

/// Removes free cells whose centre is closer than `radius_m` to an obstacle cell's edge (centre distance
/// below `radius_m + resolution/2`). Exact Euclidean distances, not a square stencil.
pub fn inflate(mask: &mut FreeMask, radius_m: f64) {
    if radius_m <= 0.0 {
        return;
    }
    let d2 = squared_distance_to_obstacles(mask);
    let need = radius_m / mask.resolution_m + 0.5;
    for (f, d) in mask.free.iter_mut().zip(d2) {
        if *f && d.sqrt() < need - 1e-9 {
            *f = false;
        }
    }
}

/// Closed rings along cell edges with free space on the left: outer boundaries counter-clockwise, holes
/// clockwise, each with the component label of its free cells. At a corner where two free cells touch only
/// diagonally the ring turns left, so free regions stay 4-connected.
fn trace_rings(mask: &FreeMask, label: &[u32]) -> Vec<(u32, Vec<[i64; 2]>)> {
    let mut edges: Vec<([i64; 2], [i64; 2], u32)> = Vec::new();
    for y in 0..mask.height as i64 {
        for x in 0..mask.width as i64 {
            if !mask.at(x, y) {
                continue;
            }
            let l = label[y as usize * mask.width + x as usize];
            if !mask.at(x, y - 1) {
                edges.push(([x, y], [x + 1, y], l));
            }
            if !mask.at(x + 1, y) {
                edges.push(([x + 1, y], [x + 1, y + 1], l));
            }
            if !mask.at(x, y + 1) {
                edges.push(([x + 1, y + 1], [x, y + 1], l));
            }
            if !mask.at(x - 1, y) {
                edges.push(([x, y + 1], [x, y], l));
            }
        }
    }
    let mut outgoing: HashMap<[i64; 2], Vec<usize>> = HashMap::new();
    for (i, e) in edges.iter().enumerate() {
        outgoing.entry(e.0).or_default().push(i);
    }
    let mut used = vec![false; edges.len()];
    let mut rings = Vec::new();
    for start in 0..edges.len() {
        if used[start] {
            continue;
        }
        let mut ring = Vec::new();
        let mut e = start;
        loop {
            used[e] = true;
            let (a, b, _) = edges[e];
            ring.push(a);
            let dir = [b[0] - a[0], b[1] - a[1]];
            let Some(next) = outgoing.get(&b).and_then(|cands| {
                let unused: Vec<usize> = cands.iter().copied().filter(|c| !used[*c] || *c == start).collect();
                // Prefer a left turn, then straight, then right.
                let left = [-dir[1], dir[0]];
                let pick = |want: [i64; 2]| {
                    unused.iter().copied().find(|c| {
                        let (ca, cb, _) = edges[*c];
                        [cb[0] - ca[0], cb[1] - ca[1]] == want
                    })
                };
                pick(left).or_else(|| pick(dir)).or_else(|| pick([dir[1], -dir[0]]))
            }) else {
                break;
            };
            if next == start {
                break;
            }
            e = next;
        }
        rings.push((edges[start].2, ring));
    }
    rings
}

/// Drops vertices where the ring goes straight on.
fn corners_only(ring: &[[i64; 2]]) -> Vec<[f64; 2]> {
    let n = ring.len();
    (0..n)
        .filter(|&i| {
            let (p, c, q) = (ring[(i + n - 1) % n], ring[i], ring[(i + 1) % n]);
            (c[0] - p[0]) * (q[1] - c[1]) - (c[1] - p[1]) * (q[0] - c[0]) != 0
        })
        .map(|i| [ring[i][0] as f64, ring[i][1] as f64])
        .collect()
}

fn point_segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
}

fn douglas_peucker(points: &[[f64; 2]], tolerance: f64, out: &mut Vec<[f64; 2]>) {
    // Appends the simplified points of `points`, excluding the last.
    if points.len() < 3 {
        out.push(points[0]);
        return;
    }
    let (a, b) = (points[0], points[points.len() - 1]);
    let (mut worst, mut index) = (0.0, 0);
    for (i, p) in points.iter().enumerate().take(points.len() - 1).skip(1) {
        let d = point_segment_distance(*p, a, b);
        if d > worst {
            worst = d;
            index = i;
        }
    }
    if worst > tolerance {
        douglas_peucker(&points[..=index], tolerance, out);
        douglas_peucker(&points[index..], tolerance, out);
    } else {
        out.push(a);
    }
}

/// Simplifies a closed ring so no traced point is farther than `tolerance` (cells) from the result.
fn simplify_ring(ring: &[[f64; 2]], tolerance: f64) -> Vec<[f64; 2]> {
    if ring.len() <= 4 || tolerance <= 0.0 {
        return ring.to_vec();
    }
    // Split the closed ring at its first point and the point farthest from it.
    let far = (1..ring.len())
        .max_by(|&i, &j| {
            let d = |k: usize| (ring[k][0] - ring[0][0]).hypot(ring[k][1] - ring[0][1]);
            d(i).total_cmp(&d(j)).then(j.cmp(&i))
        })
        .unwrap_or(1);
    let mut first: Vec<[f64; 2]> = ring[..=far].to_vec();
    let mut second: Vec<[f64; 2]> = ring[far..].to_vec();
    second.push(ring[0]);
    let mut out = Vec::new();
    douglas_peucker(&first, tolerance, &mut out);
    douglas_peucker(&second, tolerance, &mut out);
    first.clear();
    if out.len() < 3 { ring.to_vec() } else { out }
}

fn signed_area(ring: &[[f64; 2]]) -> f64 {
    let n = ring.len();
    (0..n).map(|i| ring[i][0] * ring[(i + 1) % n][1] - ring[(i + 1) % n][0] * ring[i][1]).sum::<f64>() / 2.0
}

/// A ring as corner points, in cells.
type Ring = Vec<[f64; 2]>;

/// What the pipeline did, for `sstg map info`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RasterReport {
    /// Free cells in the input mask.
    pub free_cells_in: usize,
    /// Cells dropped as specks before inflation.
    pub speck_cells_dropped: usize,
    /// Free cells after inflation and the second speck pass.
    pub free_cells_out: usize,
    /// Free regions triangulated.
    pub regions: usize,
    /// Boundary vertices after simplification.
    pub boundary_vertices: usize,
}

/// The navigable cells the mesh is traced from: specks dropped, obstacles inflated by the agent radius, specks
/// dropped again. Returns what was done.
pub fn prepare(mask: &mut FreeMask, params: &RasterParams) -> RasterReport {
    let mut report = RasterReport { free_cells_in: mask.free_cells(), ..Default::default() };
    let min_cells = (params.min_region_area_m2 / (mask.resolution_m * mask.resolution_m)).ceil() as usize;
    report.speck_cells_dropped = drop_small_regions(mask, min_cells);
    inflate(mask, params.agent_radius_m);
    drop_small_regions(mask, min_cells);
    report.free_cells_out = mask.free_cells();
    report
}

/// The finest cell a map may have, metres (0.1 mm): finer is a damaged resolution field.
pub const MIN_RESOLUTION_M: f64 = 1e-4;
/// The coarsest cell a map may have, metres.
pub const MAX_RESOLUTION_M: f64 = 1e3;

/// Runs the pipeline on `mask` and returns one layer at height `z_m`. The resolution must lie within
/// [`MIN_RESOLUTION_M`, `MAX_RESOLUTION_M`] and the origin be finite.
pub fn mask_to_layer(
    mut mask: FreeMask,
    params: &RasterParams,
    floor: u32,
    z_m: f64,
    what: &str,
) -> Result<(LayerInput, RasterReport)> {
    if !(params.agent_radius_m >= 0.0 && params.min_region_area_m2 >= 0.0 && params.simplify_cells >= 0.0) {
        return Err(Error::BadInput(format!("raster parameters must be non-negative: {params:?}")));
    }
    let res = mask.resolution_m;
    if !(MIN_RESOLUTION_M..=MAX_RESOLUTION_M).contains(&res) {
        return Err(Error::BadInput(format!(
            "{what}: resolution {res} m per cell is outside [{MIN_RESOLUTION_M}, {MAX_RESOLUTION_M}] m"
        )));
    }
    if !(mask.origin.iter().all(|v| v.is_finite()) && mask.origin_yaw_rad.is_finite()) {
        return Err(Error::BadInput(format!(
            "{what}: origin ({}, {}, yaw {}) is not finite",
            mask.origin[0], mask.origin[1], mask.origin_yaw_rad
        )));
    }
    if mask.free.len() != mask.width.saturating_mul(mask.height) {
        return Err(Error::BadInput(format!(
            "{what}: a {}x{} grid holds {} cells",
            mask.width,
            mask.height,
            mask.free.len()
        )));
    }
    let mut report = prepare(&mut mask, params);
    if report.free_cells_out == 0 {
        return Err(Error::NoFreeSpace {
            what: what.to_owned(),
            hint: format!(
                " after dropping regions under {} m² and inflating by the {} m agent radius ({} free cells before)",
                params.min_region_area_m2, params.agent_radius_m, report.free_cells_in
            ),
        });
    }
    let (label, _) = components(&mask);
    let rings = trace_rings(&mask, &label);
    let mut by_region: HashMap<u32, (Option<Ring>, Vec<Ring>)> = HashMap::new();
    for (l, ring) in rings {
        let corners = corners_only(&ring);
        if corners.len() < 3 {
            continue;
        }
        let area = signed_area(&corners);
        let simplified = simplify_ring(&corners, params.simplify_cells);
        let entry = by_region.entry(l).or_default();
        if area > 0.0 {
            entry.0 = Some(simplified);
        } else {
            entry.1.push(simplified);
        }
    }
    let mut regions: Vec<(u32, Ring, Vec<Ring>)> =
        by_region.into_iter().filter_map(|(l, (outer, holes))| outer.map(|o| (l, o, holes))).collect();
    regions.sort_by_key(|r| r.0);
    let mut vertices: Vec<[f64; 3]> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    for (_, outer, holes) in &regions {
        report.boundary_vertices += outer.len() + holes.iter().map(Vec::len).sum::<usize>();
        let to_ls = |r: &Vec<[f64; 2]>| {
            polyanya::geo::LineString::from(r.iter().map(|p| (p[0] as f32 * 1.0, p[1] as f32)).collect::<Vec<_>>())
        };
        let polygon = polyanya::geo::Polygon::new(to_ls(outer), holes.iter().map(to_ls).collect());
        let layer = polyanya::Triangulation::from_geo_polygon(polygon).as_layer();
        let base = vertices.len() as u32;
        for v in &layer.vertices {
            let p = mask.corner_to_map(f64::from(v.coords.x), f64::from(v.coords.y));
            vertices.push([p[0], p[1], z_m]);
        }
        for poly in &layer.polygons {
            let vs = &poly.vertices;
            for k in 1..vs.len().saturating_sub(1) {
                triangles.push([base + vs[0], base + vs[k], base + vs[k + 1]]);
            }
        }
    }
    report.regions = regions.len();
    Ok((LayerInput { floor, z_m, vertices, triangles, has_heights: false }, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mask(width: usize, height: usize, free: impl Fn(usize, usize) -> bool) -> FreeMask {
        let mut cells = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                cells.push(free(x, y));
            }
        }
        FreeMask { width, height, resolution_m: 0.1, origin: [0.0, 0.0], origin_yaw_rad: 0.0, free: cells }
    }

    /// The exact EDT: a free 11×11 square, the centre cell is 6 cells from the padded border.
    #[test]
    fn distance_transform_is_euclidean() {
        let m = mask(11, 11, |_, _| true);
        let d = squared_distance_to_obstacles(&m);
        assert_eq!(d[5 * 11 + 5], 36.0);
        assert_eq!(d[0], 1.0);
        let m = mask(11, 11, |x, y| !(x == 5 && y == 5));
        let d = squared_distance_to_obstacles(&m);
        assert_eq!(d[6 * 11 + 7], 4.0 + 1.0); // (7, 6) to the obstacle (5, 5): 2² + 1², nearer than any border
        assert_eq!(d[8 * 11 + 9], 4.0); // (9, 8): the padded border at x = 11 is 2 away, nearer than (5, 5)
    }

    /// Inflating by 0.1 m at 0.1 m cells keeps cells whose centre is ≥ 0.15 m from obstacle centres' edges:
    /// the outermost ring of a 10×10 free square goes, an 8×8 core remains.
    #[test]
    fn inflation_removes_one_ring_for_one_cell_of_radius() {
        let mut m = mask(10, 10, |_, _| true);
        inflate(&mut m, 0.1);
        assert_eq!(m.free_cells(), 64);
    }

    #[test]
    fn specks_are_dropped_and_a_hole_is_kept() {
        // 20×20 free with a 4×4 obstacle in the middle and a lone free cell in a blocked corner.
        let hole = |x: usize, y: usize| (8..12).contains(&x) && (8..12).contains(&y);
        let corner = |x: usize, y: usize| x >= 17 && y >= 17;
        let mut m = mask(20, 20, |x, y| !(hole(x, y) || corner(x, y)));
        m.free[19 * 20 + 19] = true;
        let params = RasterParams { agent_radius_m: 0.0, min_region_area_m2: 0.05, simplify_cells: 0.0 };
        let (layer, report) = mask_to_layer(m, &params, 0, 0.0, "test").unwrap();
        assert_eq!(report.speck_cells_dropped, 1);
        assert_eq!(report.regions, 1);
        let area: f64 = layer
            .triangles
            .iter()
            .map(|t| {
                let p = |i: u32| layer.vertices[i as usize];
                ((p(t[1])[0] - p(t[0])[0]) * (p(t[2])[1] - p(t[0])[1])
                    - (p(t[1])[1] - p(t[0])[1]) * (p(t[2])[0] - p(t[0])[0]))
                    .abs()
                    / 2.0
            })
            .sum();
        // 400 cells − 16 (hole) − 9 (blocked corner) = 375 cells of 0.01 m².
        assert!((area - 3.75).abs() < 1e-4, "{area}");
    }

    #[test]
    fn diagonal_touching_cells_stay_separate_regions() {
        let m = mask(4, 4, |x, y| (x < 2 && y < 2) || (x >= 2 && y >= 2));
        let params = RasterParams { agent_radius_m: 0.0, min_region_area_m2: 0.0, simplify_cells: 0.0 };
        let (_, report) = mask_to_layer(m, &params, 0, 0.0, "test").unwrap();
        assert_eq!(report.regions, 2);
    }

    #[test]
    fn nothing_free_is_an_error_that_says_why() {
        let m = mask(5, 5, |_, _| true);
        let err = mask_to_layer(m, &RasterParams { agent_radius_m: 0.5, ..Default::default() }, 0, 0.0, "tiny.pgm")
            .unwrap_err();
        assert!(err.to_string().contains("tiny.pgm has no navigable space"), "{err}");
    }
}
