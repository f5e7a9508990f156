//! The triangle grid of a layer: which triangles overlap each cell of a uniform grid, for point location.

/// A uniform grid over a layer's bounding box listing the triangles that overlap each cell.
#[derive(Debug, Clone)]
pub(super) struct TriangleGrid {
    min: [f64; 2],
    cell_m: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<u32>>,
}

impl TriangleGrid {
    pub(super) fn new(vertices: &[[f64; 3]], triangles: &[[u32; 3]]) -> Self {
        let (mut min, mut max) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for v in vertices {
            for k in 0..2 {
                min[k] = min[k].min(v[k]);
                max[k] = max[k].max(v[k]);
            }
        }
        let area = ((max[0] - min[0]) * (max[1] - min[1])).max(1e-6);
        // About one triangle a cell, between 0.25 and 4 m; a sparse mesh over a wide area gets larger cells so
        // the grid never has many more cells than triangles.
        let tris = triangles.len().max(1) as f64;
        let cell_m = (area / tris).sqrt().clamp(0.25, 4.0).max((area / (16.0 * tris + 4096.0)).sqrt());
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

    pub(super) fn cell_of(&self, x: f64, y: f64) -> (usize, usize) {
        let cx = ((x - self.min[0]) / self.cell_m).floor().clamp(0.0, (self.nx - 1) as f64) as usize;
        let cy = ((y - self.min[1]) / self.cell_m).floor().clamp(0.0, (self.ny - 1) as f64) as usize;
        (cx, cy)
    }

    /// Triangles in cells within `radius` of (x, y), deduplicated.
    pub(super) fn near(&self, x: f64, y: f64, radius: f64) -> Vec<u32> {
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

pub(super) fn tri_bounds(vertices: &[[f64; 3]], tri: &[u32; 3]) -> ([f64; 2], [f64; 2]) {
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

pub(super) fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// The closest point to `p` on segment `ab`, in 2-D.
pub(super) fn closest_on_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    [a[0] + t * dx, a[1] + t * dy]
}
