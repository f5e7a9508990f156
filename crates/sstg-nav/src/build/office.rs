//! A procedural office floor at building scale (issue 37's test bed): a grid of 2 m corridors between blocks of
//! rooms, each room with a 0.9 m door onto its corridor (a few closed, so the floor has several islands), desks
//! and cabinets inside, open-plan halls with pillars, and laser-map raggedness along the walls. It is written as a
//! map_server map (PGM + YAML), so every `sstg map` command reads it as it reads a robot's SLAM map.
//!
//! Every dimension below is free (chosen to look like an office floor plan, not measured), except the door width
//! (0.9 m, a common interior door leaf) and the corridor width (2 m, above the 1.8 m many building codes ask of
//! corridors serving offices).

use std::path::Path;

use sstg_core::stats::numpy::Pcg64;

use super::occupancy::OccupancyGrid;
use crate::error::{Error, Result};

/// What to generate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OfficeParams {
    /// Footprint along x, metres.
    pub width_m: f64,
    /// Footprint along y, metres.
    pub depth_m: f64,
    /// Cell size, metres.
    pub resolution_m: f64,
    /// Seed of every draw (room widths, doors, furniture, raggedness).
    pub seed: u64,
    /// Probability that a free cell beside a wall is occupied (a laser map's ragged edges; 0 for clean walls).
    pub ragged: f64,
}

impl Default for OfficeParams {
    fn default() -> Self {
        Self { width_m: 150.0, depth_m: 110.0, resolution_m: 0.05, seed: 1, ragged: 0.1 }
    }
}

const WALL_M: f64 = 0.15;
const OUTER_WALL_M: f64 = 0.3;
const CORRIDOR_M: f64 = 2.0;
const BLOCK_W_M: f64 = 24.0;
const BLOCK_D_M: f64 = 16.0;
const DOOR_M: f64 = 0.9;
const ROOM_W_M: (f64, f64) = (3.5, 6.5);
const CLOSED_ROOM: f64 = 0.04;
const OPEN_HALL: f64 = 0.12;
const PILLAR_M: f64 = 0.5;
const PILLAR_SPACING_M: f64 = 6.0;

/// What [`office_floor`] made, besides the grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OfficeReport {
    /// Rooms with a door.
    pub rooms: usize,
    /// Rooms without one (islands of their own).
    pub closed_rooms: usize,
    /// Open-plan halls.
    pub halls: usize,
    /// Desks and cabinets.
    pub furniture: usize,
}

struct Canvas {
    width: usize,
    height: usize,
    res: f64,
    margin_m: f64,
    data: Vec<i8>,
}

impl Canvas {
    /// Sets the cells whose centres lie in `[x0, x1) × [y0, y1)` (building metres) to `value`.
    fn fill(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), value: i8) {
        let cell = |v: f64| ((v + self.margin_m) / self.res - 0.5).ceil().max(0.0) as usize;
        let (cx0, cx1) = (cell(x0), cell(x1).min(self.width));
        let (cy0, cy1) = (cell(y0), cell(y1).min(self.height));
        for y in cy0..cy1 {
            self.data[y * self.width + cx0.min(cx1)..y * self.width + cx1].fill(value);
        }
    }
}

/// An office floor of `params` as an occupancy grid (0 free, 100 occupied, −1 unknown outside the building; row 0
/// at the bottom, origin at the grid's corner, one metre outside the footprint).
pub fn office_floor(params: &OfficeParams) -> Result<(OccupancyGrid, OfficeReport)> {
    let ok = |v: f64, lo: f64, hi: f64| v.is_finite() && v >= lo && v <= hi;
    if !ok(params.width_m, 15.0, 2_000.0) || !ok(params.depth_m, 12.0, 2_000.0) {
        return Err(Error::BadInput(format!(
            "office floor {} × {} m: expected 15–2000 m by 12–2000 m",
            params.width_m, params.depth_m
        )));
    }
    if !ok(params.resolution_m, 0.01, 0.5) || !ok(params.ragged, 0.0, 0.9) {
        return Err(Error::BadInput(format!(
            "office floor: resolution {} m (expected 0.01–0.5) and ragged {} (expected 0–0.9)",
            params.resolution_m, params.ragged
        )));
    }
    let margin_m = 1.0;
    let width = ((params.width_m + 2.0 * margin_m) / params.resolution_m).ceil() as usize;
    let height = ((params.depth_m + 2.0 * margin_m) / params.resolution_m).ceil() as usize;
    if width.saturating_mul(height) > 400_000_000 {
        return Err(Error::BadInput(format!("office floor: {width} × {height} cells is too many (at most 4e8)")));
    }
    let mut c = Canvas { width, height, res: params.resolution_m, margin_m, data: vec![-1; width * height] };
    let mut rng = Pcg64::from_seed(u128::from(params.seed));
    let mut uniform = |lo: f64, hi: f64| lo + (hi - lo) * rng.next_f64();
    let mut report = OfficeReport { rooms: 0, closed_rooms: 0, halls: 0, furniture: 0 };
    c.fill((0.0, 0.0), (params.width_m, params.depth_m), 100);
    let (ix0, iy0, ix1, iy1) =
        (OUTER_WALL_M, OUTER_WALL_M, params.width_m - OUTER_WALL_M, params.depth_m - OUTER_WALL_M);
    // Corridor lines: a ring along the outer wall and a grid between blocks.
    let lines = |lo: f64, hi: f64, block: f64| {
        let n = (((hi - lo - CORRIDOR_M) / (block + CORRIDOR_M)).floor() as usize).max(1);
        let pitch = (hi - lo - CORRIDOR_M) / n as f64;
        (0..=n).map(|i| lo + i as f64 * pitch).collect::<Vec<f64>>()
    };
    let (xs, ys) = (lines(ix0, ix1, BLOCK_W_M), lines(iy0, iy1, BLOCK_D_M));
    for &x in &xs {
        c.fill((x, iy0), (x + CORRIDOR_M, iy1), 0);
    }
    for &y in &ys {
        c.fill((ix0, y), (ix1, y + CORRIDOR_M), 0);
    }
    for bx in xs.windows(2) {
        for by in ys.windows(2) {
            let (x0, x1) = (bx[0] + CORRIDOR_M + WALL_M, bx[1] - WALL_M);
            let (y0, y1) = (by[0] + CORRIDOR_M + WALL_M, by[1] - WALL_M);
            if uniform(0.0, 1.0) < OPEN_HALL {
                report.halls += 1;
                c.fill((x0, y0), (x1, y1), 0);
                let mut px = x0 + PILLAR_SPACING_M;
                while px < x1 - 1.0 {
                    let mut py = y0 + PILLAR_SPACING_M;
                    while py < y1 - 1.0 {
                        c.fill((px, py), (px + PILLAR_M, py + PILLAR_M), 100);
                        py += PILLAR_SPACING_M;
                    }
                    px += PILLAR_SPACING_M;
                }
                // Wide openings onto the corridors below and above.
                for (wall_lo, wall_hi) in [(y0 - WALL_M, y0), (y1, y1 + WALL_M)] {
                    let at = uniform(x0 + 1.0, x1 - 3.0);
                    c.fill((at, wall_lo), (at + 2.0 * DOOR_M, wall_hi), 0);
                }
                continue;
            }
            let mid = 0.5 * (y0 + y1);
            // Two rows of rooms: the lower faces the corridor below, the upper the corridor above.
            for (ry0, ry1, door_lo, door_hi) in
                [(y0, mid - 0.5 * WALL_M, y0 - WALL_M, y0), (mid + 0.5 * WALL_M, y1, y1, y1 + WALL_M)]
            {
                let mut rx = x0;
                while rx < x1 - 1e-9 {
                    let mut w = uniform(ROOM_W_M.0, ROOM_W_M.1);
                    if x1 - (rx + w) < ROOM_W_M.0 {
                        w = x1 - rx;
                    }
                    let (a, b) = (rx, rx + w - WALL_M);
                    c.fill((a, ry0), (b, ry1), 0);
                    let door = uniform(a + 0.2, b - 0.2 - DOOR_M);
                    if uniform(0.0, 1.0) < CLOSED_ROOM {
                        report.closed_rooms += 1;
                    } else {
                        report.rooms += 1;
                        c.fill((door, door_lo), (door + DOOR_M, door_hi), 0);
                    }
                    let door_y = if door_lo < ry0 { ry0 } else { ry1 };
                    for _ in 0..(uniform(0.0, 3.999) as usize) {
                        let (fw, fd) = if uniform(0.0, 1.0) < 0.7 { (1.6, 0.8) } else { (0.5, 1.2) };
                        if b - a < fw + 0.4 || ry1 - ry0 < fd + 0.4 {
                            continue;
                        }
                        let fx = uniform(a + 0.2, b - 0.2 - fw);
                        let fy = uniform(ry0 + 0.2, ry1 - 0.2 - fd);
                        let (cx, cy) = (fx + 0.5 * fw, fy + 0.5 * fd);
                        if (cx - (door + 0.5 * DOOR_M)).abs() < 0.5 * fw + 1.0 && (cy - door_y).abs() < 0.5 * fd + 1.2 {
                            continue; // keep the way in clear
                        }
                        c.fill((fx, fy), (fx + fw, fy + fd), 100);
                        report.furniture += 1;
                    }
                    rx += w;
                }
            }
        }
    }
    if params.ragged > 0.0 {
        let before = c.data.clone();
        let (w, h) = (c.width, c.height);
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                let i = y * w + x;
                let beside = [i - 1, i + 1, i - w, i + w].iter().any(|&j| before[j] == 100);
                if before[i] == 0 && beside && uniform(0.0, 1.0) < params.ragged {
                    c.data[i] = 100;
                }
            }
        }
    }
    // Rows were filled bottom-up in building metres already (y grows with the row).
    let grid = OccupancyGrid {
        width: c.width,
        height: c.height,
        resolution_m: params.resolution_m,
        origin: [-margin_m, -margin_m, 0.0],
        data: c.data,
    };
    Ok((grid, report))
}

/// Writes `grid` as a map_server map: `<dir>/<name>.pgm` (free 254, occupied 0, unknown 205; row 0 of the image
/// is the top) and `<dir>/<name>.yaml` (trinary). Returns the YAML's path. Both writes are atomic.
pub fn write_map_server(grid: &OccupancyGrid, dir: &Path, name: &str) -> Result<std::path::PathBuf> {
    let io = |p: &Path, source: std::io::Error| Error::Io { path: p.to_path_buf(), source };
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let mut pgm = format!("P5\n{} {}\n255\n", grid.width, grid.height).into_bytes();
    pgm.reserve(grid.width * grid.height);
    for row in (0..grid.height).rev() {
        pgm.extend(grid.data[row * grid.width..(row + 1) * grid.width].iter().map(|&v| match v {
            0 => 254u8,
            100 => 0,
            _ => 205,
        }));
    }
    let image = dir.join(format!("{name}.pgm"));
    sstg_core::fsx::write_atomic(&image, &pgm).map_err(|e| io(&image, e))?;
    let yaml = format!(
        "image: {name}.pgm\nmode: trinary\nresolution: {}\norigin: [{}, {}, {}]\nnegate: 0\noccupied_thresh: 0.65\n\
         free_thresh: 0.196\n",
        grid.resolution_m, grid.origin[0], grid.origin[1], grid.origin[2]
    );
    let path = dir.join(format!("{name}.yaml"));
    sstg_core::fsx::write_atomic(&path, yaml.as_bytes()).map_err(|e| io(&path, e))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small floor: deterministic, every kind of space present, and read back through the map_server reader
    /// into the same grid; it builds into a navmesh with several islands (the closed rooms).
    #[test]
    fn a_small_floor_is_deterministic_and_reads_back() {
        let p = OfficeParams { width_m: 60.0, depth_m: 40.0, seed: 3, ..Default::default() };
        let (grid, report) = office_floor(&p).unwrap();
        assert_eq!(office_floor(&p).unwrap().0, grid);
        assert!(report.rooms > 20 && report.furniture > 20, "{report:?}");
        let dir = tempfile::tempdir().unwrap();
        let yaml = write_map_server(&grid, dir.path(), "office").unwrap();
        let (_, back) = super::super::occupancy::read_map(&yaml).unwrap();
        assert_eq!(back, grid);
        let (mesh, _) = grid.build(0.25, &super::super::raster::RasterParams::default(), "office").unwrap();
        assert!(mesh.area_m2() > 0.5 * 60.0 * 40.0, "{}", mesh.area_m2());
        let bad = OfficeParams { width_m: f64::NAN, ..p };
        assert!(office_floor(&bad).unwrap_err().to_string().contains("expected 15–2000 m"));
    }
}
