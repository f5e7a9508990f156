//! 16-connected grid Dijkstra on a free-cell mask: the approximation `sstg` does not use, kept to measure
//! what exact geodesics buy (NAVIGATION.md: 8-connected grids overestimate by up to 8 %, 16-connected by ~2–3 %).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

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
    let (w, h) = (mask.width as i64, mask.height as i64);
    let free = |x: i64, y: i64| x >= 0 && y >= 0 && x < w && y < h && mask.free[(y * w + x) as usize];
    if !free(from.0, from.1) || !free(to.0, to.1) {
        return None;
    }
    let mut dist = vec![f64::INFINITY; (w * h) as usize];
    let mut heap = BinaryHeap::new();
    dist[(from.1 * w + from.0) as usize] = 0.0;
    heap.push((Reverse(0u64), from));
    while let Some((Reverse(bits), (x, y))) = heap.pop() {
        let d = f64::from_bits(bits);
        if (x, y) == to {
            return Some(d * mask.resolution_m);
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
    None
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
}
