//! Surfaces that fold over themselves (a switchback stair in a Habitat navmesh) split into parts that never
//! overlap in plan view, joined by zero-length seam connectors.

use std::collections::HashMap;

use nalgebra::Point3;

use super::grid::tri_bounds;
use super::{Connector, LayerInput};
use crate::error::{Error, Result};

/// Whether two triangles overlap in plan view (interiors intersect; touching does not count).
pub(super) fn triangles_overlap(a: [[f64; 2]; 3], b: [[f64; 2]; 3]) -> bool {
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

/// The most crossing points along one seam edge: an edge longer than 3.2 m gets a coarser spacing (a path
/// through it gains at most (spacing/2)²/d). Real folds are stair switchbacks, a few metres long.
pub const MAX_POINTS_PER_SEAM: usize = 32;

/// The most crossing points of a whole surface. Every pair of connector ends on one part is joined by a
/// geodesic when the mesh is built, so this bounds the build at about a million searches; a surface that folds
/// over itself along more seam than that is refused rather than built for hours.
pub const MAX_SEAM_POINTS: usize = 1024;

/// Splits a surface whose parts may lie above one another (floors in a Habitat navmesh) into parts that never
/// overlap in plan view, by flood fill over shared edges, and joins the parts with zero-length connectors at
/// points along their shared edges. A 2-D path engine cannot search a surface that folds over itself (a
/// switchback stair), so the parts are searched separately and joined through the connectors.
pub(super) fn split_overlapping(input: LayerInput, first_layer: usize) -> Result<(Vec<LayerInput>, Vec<Connector>)> {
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
        let pieces = ((pb - pa).norm() / SEAM_SPACING_M).ceil().clamp(1.0, MAX_POINTS_PER_SEAM as f64) as usize;
        for k in 0..=pieces {
            let q = pa + (pb - pa) * (k as f64 / pieces as f64);
            let key = [(q.x * 1e6).round() as i64, (q.y * 1e6).round() as i64, (q.z * 1e6).round() as i64];
            if !seen.insert(key) {
                continue;
            }
            if seen.len() > MAX_SEAM_POINTS {
                return Err(Error::BadInput(format!(
                    "floor {floor} folds over itself along more seam than sstg joins ({MAX_SEAM_POINTS} crossing \
                     points): is a vertex displaced, or do floors overlap everywhere?"
                )));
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
    Ok((layers, connectors))
}
