//! 16-connected grid Dijkstra on a free-cell mask: the approximation `sstg` does not use, kept to measure
//! what exact geodesics buy (NAVIGATION.md: 8-connected grids overestimate by up to 8 %, 16-connected by ~2–3 %).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::NavMesh;
use crate::build::raster::FreeMask;

/// The 16 moves: (±1, 0), (0, ±1), (±1, ±1), (±1, ±2), (±2, ±1).
const MOVES: [(i64, i64); 16] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
    (1, 2),
    (1, -2),
    (-1, 2),
    (-1, -2),
    (2, 1),
    (2, -1),
    (-2, 1),
    (-2, -1),
];

/// Shortest 16-connected path length between two cells, metres, with no corner cutting (every cell a move
/// passes through must be free). `None` when unreachable or either cell is not free.
pub fn dijkstra16(mask: &FreeMask, from: (i64, i64), to: (i64, i64)) -> Option<f64> {
    if !is_free(mask, to) {
        return None;
    }
    search(mask, from, Some(to)).and_then(|(_, reached)| reached).map(|d| d * mask.resolution_m)
}

/// Shortest 16-connected path lengths from one cell to every cell, metres, row-major (`y * width + x`);
/// infinity where unreachable. One search answers every target of a source. `None` when `from` is not free.
pub fn dijkstra16_field(mask: &FreeMask, from: (i64, i64)) -> Option<Vec<f64>> {
    let (dist, _) = search(mask, from, None)?;
    Some(dist.into_iter().map(|d| d * mask.resolution_m).collect())
}

fn is_free(mask: &FreeMask, (x, y): (i64, i64)) -> bool {
    let (w, h) = (mask.width as i64, mask.height as i64);
    x >= 0 && y >= 0 && x < w && y < h && mask.free[(y * w + x) as usize]
}

/// Dijkstra in cell units from `from`, stopping when `to` is settled (its distance second) or when every
/// reachable cell is.
fn search(mask: &FreeMask, from: (i64, i64), to: Option<(i64, i64)>) -> Option<(Vec<f64>, Option<f64>)> {
    let w = mask.width as i64;
    let free = |x: i64, y: i64| is_free(mask, (x, y));
    if !free(from.0, from.1) {
        return None;
    }
    let mut dist = vec![f64::INFINITY; mask.free.len()];
    let mut heap = BinaryHeap::new();
    dist[(from.1 * w + from.0) as usize] = 0.0;
    heap.push((Reverse(0u64), from));
    while let Some((Reverse(bits), (x, y))) = heap.pop() {
        let d = f64::from_bits(bits);
        if Some((x, y)) == to {
            return Some((dist, Some(d)));
        }
        if d > dist[(y * w + x) as usize] {
            continue;
        }
        for (dx, dy) in MOVES {
            let (nx, ny) = (x + dx, y + dy);
            let through = match (dx.abs(), dy.abs()) {
                (1, 1) => free(x + dx, y) && free(x, y + dy),
                (2, 1) => free(x + dx.signum(), y) && free(x + dx.signum(), y + dy),
                (1, 2) => free(x, y + dy.signum()) && free(x + dx, y + dy.signum()),
                _ => true,
            };
            if free(nx, ny) && through {
                let nd = d + ((dx * dx + dy * dy) as f64).sqrt();
                let slot = &mut dist[(ny * w + nx) as usize];
                if nd < *slot {
                    *slot = nd;
                    heap.push((Reverse(nd.to_bits()), (nx, ny)));
                }
            }
        }
    }
    Some((dist, None))
}

/// The navigable cells of each layer of `mesh` at `resolution_m`, in layer order: a cell is free when its centre
/// lies in one of the layer's triangles (NAVIGATION.md §1.2's rasterisation for grid methods). Each grid covers
/// its layer's plan-view bounds with one cell to spare on every side, so its border is never free.
pub fn layer_masks(mesh: &NavMesh, resolution_m: f64) -> Vec<FreeMask> {
    mesh.layers().iter().map(|layer| layer_mask(layer.vertices(), layer.triangles(), resolution_m)).collect()
}

fn layer_mask(vertices: &[[f64; 3]], triangles: &[[u32; 3]], res: f64) -> FreeMask {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for v in vertices {
        for a in 0..2 {
            lo[a] = lo[a].min(v[a]);
            hi[a] = hi[a].max(v[a]);
        }
    }
    if !lo[0].is_finite() {
        return FreeMask {
            width: 0,
            height: 0,
            resolution_m: res,
            origin: [0.0; 2],
            origin_yaw_rad: 0.0,
            free: vec![],
        };
    }
    let origin = [(lo[0] / res).floor() * res - res, (lo[1] / res).floor() * res - res];
    let width = ((hi[0] - origin[0]) / res).ceil() as usize + 1;
    let height = ((hi[1] - origin[1]) / res).ceil() as usize + 1;
    let mut free = vec![false; width * height];
    let cross = |a: [f64; 2], b: [f64; 2], p: [f64; 2]| (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
    for tri in triangles {
        let [a, b, c] = tri.map(|i| [vertices[i as usize][0], vertices[i as usize][1]]);
        // Counter-clockwise, so "inside" is every edge's cross product non-negative.
        let (a, b, c) = if cross(a, b, c) >= 0.0 { (a, b, c) } else { (a, c, b) };
        let cell = |x: f64, o: f64| ((x - o) / res - 0.5).max(0.0);
        let (x0, x1) = (
            cell(a[0].min(b[0]).min(c[0]), origin[0]).ceil() as usize,
            cell(a[0].max(b[0]).max(c[0]), origin[0]) as usize,
        );
        let (y0, y1) = (
            cell(a[1].min(b[1]).min(c[1]), origin[1]).ceil() as usize,
            cell(a[1].max(b[1]).max(c[1]), origin[1]) as usize,
        );
        for y in y0..=y1.min(height - 1) {
            for x in x0..=x1.min(width - 1) {
                let p = [origin[0] + (x as f64 + 0.5) * res, origin[1] + (y as f64 + 0.5) * res];
                if cross(a, b, p) >= -1e-12 && cross(b, c, p) >= -1e-12 && cross(c, a, p) >= -1e-12 {
                    free[y * width + x] = true;
                }
            }
        }
    }
    FreeMask { width, height, resolution_m: res, origin, origin_yaw_rad: 0.0, free }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// In open space a (2, 1) knight move is exact: 10 cells right and 5 up is √125 cells.
    #[test]
    fn knight_moves_are_exact_along_their_direction() {
        let mask = FreeMask {
            width: 20,
            height: 20,
            resolution_m: 0.1,
            origin: [0.0; 2],
            origin_yaw_rad: 0.0,
            free: vec![true; 400],
        };
        let d = dijkstra16(&mask, (0, 0), (10, 5)).unwrap();
        assert!((d - 125f64.sqrt() * 0.1).abs() < 1e-12);
        assert_eq!(dijkstra16(&mask, (0, 0), (25, 0)), None);
    }

    /// A 2 × 1 m rectangle at 0.1 m is 20 × 10 free cells, with a spare cell all round; its 16-connected
    /// diagonal is the knight-move length.
    #[test]
    fn a_rectangle_rasterises_to_its_cells() {
        let vertices = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
        let mask = layer_mask(&vertices, &[[0, 1, 2], [0, 2, 3]], 0.1);
        assert_eq!(mask.free.iter().filter(|f| **f).count(), 200);
        assert!((mask.origin[0] + 0.1).abs() < 1e-12 && (mask.origin[1] + 0.1).abs() < 1e-12, "{:?}", mask.origin);
        assert!(!mask.free[0] && mask.free[mask.width + 1], "the border is blocked, the first cell inside free");
        let d = dijkstra16(&mask, (1, 1), (20, 10)).unwrap();
        assert!((d - (19f64.powi(2) + 9f64.powi(2)).sqrt() * 0.1).abs() < 0.05, "{d}");
    }

    /// One search's field gives every target the distance a search to that target alone gives, around a wall.
    #[test]
    fn a_field_equals_the_searches_to_each_target() {
        let (w, h) = (30usize, 20usize);
        let mut free = vec![true; w * h];
        for y in 0..15 {
            free[y * w + 12] = false;
        }
        let mask = FreeMask { width: w, height: h, resolution_m: 0.05, origin: [0.0; 2], origin_yaw_rad: 0.0, free };
        let field = dijkstra16_field(&mask, (2, 3)).unwrap();
        for (x, y) in [(2, 3), (11, 0), (13, 0), (29, 19), (20, 5)] {
            let one = dijkstra16(&mask, (2, 3), (x, y)).unwrap();
            assert_eq!(field[y as usize * w + x as usize].to_bits(), one.to_bits(), "({x}, {y})");
        }
        assert!(field[12].is_infinite(), "a wall cell is never reached");
        assert_eq!(dijkstra16_field(&mask, (12, 0)), None, "a source on the wall");
    }
}
