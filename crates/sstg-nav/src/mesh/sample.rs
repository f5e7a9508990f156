//! Sampling navigable space by area, and its boundary edges.

use std::collections::HashMap;

use nalgebra::Point3;

use super::{Location, NavMesh};

impl NavMesh {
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
