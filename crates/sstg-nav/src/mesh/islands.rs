//! Islands: connected components of navigable space, over triangles that share an edge and connectors.

use std::collections::HashMap;

use super::{Connector, NavMesh};
use crate::error::{Error, Result};

/// One island (connected component of navigable space).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Island {
    /// Island id, in order of first appearance (layer, then triangle).
    pub id: u32,
    /// Plan-view area, m².
    pub area_m2: f64,
}

pub(super) struct UnionFind(pub(super) Vec<u32>);

impl UnionFind {
    pub(super) fn find(&mut self, mut i: u32) -> u32 {
        while self.0[i as usize] != i {
            self.0[i as usize] = self.0[self.0[i as usize] as usize];
            i = self.0[i as usize];
        }
        i
    }
    pub(super) fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.0[rb as usize] = ra;
        }
    }
}

impl NavMesh {
    /// Labels every triangle with its island (triangles sharing an edge, then connectors), and each island
    /// with its area; checks each connector's ends lie on its layers.
    pub(super) fn find_islands(&mut self, connectors: &[Connector]) -> Result<()> {
        // Islands: triangles sharing an edge, then connectors.
        let offsets: Vec<u32> = self
            .layers
            .iter()
            .scan(0u32, |acc, l| {
                let o = *acc;
                *acc += l.triangles.len() as u32;
                Some(o)
            })
            .collect();
        let total: u32 = self.layers.iter().map(|l| l.triangles.len() as u32).sum();
        let mut uf = UnionFind((0..total).collect());
        for (li, layer) in self.layers.iter().enumerate() {
            let mut edge_owner: HashMap<(u32, u32), u32> = HashMap::new();
            for (t, tri) in layer.triangles.iter().enumerate() {
                for k in 0..3 {
                    let (a, b) = (tri[k], tri[(k + 1) % 3]);
                    let key = (a.min(b), a.max(b));
                    let g = offsets[li] + t as u32;
                    if let Some(&other) = edge_owner.get(&key) {
                        uf.union(other, g);
                    } else {
                        edge_owner.insert(key, g);
                    }
                }
            }
        }
        for (ci, c) in connectors.iter().enumerate() {
            let ends = [(c.layer_a, c.a), (c.layer_b, c.b)];
            let mut ids = Vec::new();
            for (layer, p) in ends {
                let Some(l) = self.layers.get(layer) else {
                    return Err(Error::BadInput(format!("connector {ci} names layer {layer}, which does not exist")));
                };
                let Some(loc) = self.locate_in(layer, l, &p) else {
                    return Err(Error::BadInput(format!(
                        "connector {ci} ({}) end ({:.3}, {:.3}, {:.3}) is not on layer {layer}",
                        c.kind, p.x, p.y, p.z
                    )));
                };
                ids.push(offsets[layer] + loc.triangle);
            }
            if !(c.length_m.is_finite() && c.length_m >= 0.0) {
                return Err(Error::BadInput(format!("connector {ci} has length {}", c.length_m)));
            }
            uf.union(ids[0], ids[1]);
        }
        let mut compact: HashMap<u32, u32> = HashMap::new();
        let mut areas = Vec::new();
        for (li, layer) in self.layers.iter().enumerate() {
            let mut ids = Vec::with_capacity(layer.triangles.len());
            for t in 0..layer.triangles.len() {
                let root = uf.find(offsets[li] + t as u32);
                let next = compact.len() as u32;
                let id = *compact.entry(root).or_insert(next);
                if id as usize == areas.len() {
                    areas.push(0.0);
                }
                areas[id as usize] += layer.areas[t];
                ids.push(id);
            }
            self.island_of.push(ids);
        }
        self.island_areas = areas;
        Ok(())
    }
}
