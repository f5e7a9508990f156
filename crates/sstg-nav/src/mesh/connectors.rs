//! Paths between layers: Dijkstra over connector ends, with the in-layer geodesics between ends precomputed.

use nalgebra::Point3;

use std::ops::Range;

use super::layer::Layer;
use super::{Connector, DEFAULT_VERTICAL_TOLERANCE_M, Location, NavMesh, polyline_length};
use crate::error::{Error, Result};

/// Points user connectors, which name input layers, at the part of that layer their end lies on
/// (`parts_of[input layer]` are the parts a folded surface was split into).
pub(super) fn to_parts(layers: &[Layer], connectors: &mut [Connector], parts_of: &[Range<usize>]) -> Result<()> {
    // User connectors name input layers: point them at the part of that layer their end lies on.
    for (ci, c) in connectors.iter_mut().enumerate() {
        for (layer, p) in [(&mut c.layer_a, c.a), (&mut c.layer_b, c.b)] {
            let Some(range) = parts_of.get(*layer) else {
                return Err(Error::BadInput(format!("connector {ci} names layer {layer}, which does not exist")));
            };
            let found = range.clone().find(|&part| {
                layers[part].locate([p.x, p.y]).iter().any(|(_, h)| (h - p.z).abs() <= DEFAULT_VERTICAL_TOLERANCE_M)
            });
            *layer = found.ok_or_else(|| {
                Error::BadInput(format!(
                    "connector {ci} ({}) end ({:.3}, {:.3}, {:.3}) is not on layer {layer}",
                    c.kind, p.x, p.y, p.z
                ))
            })?;
        }
    }
    Ok(())
}

impl NavMesh {
    /// Locates the connector ends and measures the in-layer geodesics between them, once.
    pub(super) fn link_connector_ends(&mut self) -> Result<()> {
        // Connector ends and the in-layer geodesics between them, once.
        let mut nodes = Vec::new();
        for c in &self.connectors {
            for (layer, p) in [(c.layer_a, c.a), (c.layer_b, c.b)] {
                let loc = self.locate_in(layer, &self.layers[layer], &p).ok_or_else(|| {
                    Error::BadInput(format!(
                        "connector end ({:.3}, {:.3}, {:.3}) is not on layer {layer}",
                        p.x, p.y, p.z
                    ))
                })?;
                nodes.push(loc);
            }
        }
        let n = nodes.len();
        let mut node_dist = vec![vec![f64::INFINITY; n]; n];
        for i in 0..n {
            node_dist[i][i] = 0.0;
            for j in (i + 1)..n {
                if nodes[i].layer == nodes[j].layer
                    && self.island_of(&nodes[i]) == self.island_of(&nodes[j])
                    && let Some(p) = self.layers[nodes[i].layer].path(&nodes[i], &nodes[j])
                {
                    let d = polyline_length(&p);
                    node_dist[i][j] = d;
                    node_dist[j][i] = d;
                }
            }
        }
        self.nodes = nodes;
        self.node_dist = node_dist;
        Ok(())
    }

    /// Dijkstra over {a, b, connector ends}: in-layer geodesics (precomputed between connector ends) and the
    /// connectors themselves as edges; the winning hops are then expanded into polylines.
    pub(super) fn path_via_connectors(&self, a: &Location, b: &Location) -> Option<Vec<Point3<f64>>> {
        let m = self.nodes.len();
        // Graph nodes: 0..m connector ends, m = a, m + 1 = b.
        let (ia, ib) = (m, m + 1);
        let all: Vec<&Location> = self.nodes.iter().chain([a, b]).collect();
        let in_layer = |i: usize, j: usize| -> f64 {
            if i < m && j < m {
                return self.node_dist[i][j];
            }
            let (x, y) = (all[i], all[j]);
            if x.layer != y.layer || self.island_of(x) != self.island_of(y) {
                return f64::INFINITY;
            }
            self.layers[x.layer].path(x, y).map_or(f64::INFINITY, |p| polyline_length(&p))
        };
        let mut to_b = vec![f64::INFINITY; m + 2];
        for (j, slot) in to_b.iter_mut().enumerate().take(m) {
            *slot = in_layer(j, ib);
        }
        let n = m + 2;
        let mut dist = vec![f64::INFINITY; n];
        let mut prev: Vec<Option<usize>> = vec![None; n];
        let mut done = vec![false; n];
        dist[ia] = 0.0;
        for _ in 0..n {
            let Some(u) =
                (0..n).filter(|&i| !done[i] && dist[i].is_finite()).min_by(|&x, &y| dist[x].total_cmp(&dist[y]))
            else {
                break;
            };
            done[u] = true;
            if u == ib {
                break;
            }
            for v in 0..n {
                if done[v] || v == ia {
                    continue;
                }
                let mut w = if v == ib {
                    if u == ia { in_layer(ia, ib) } else { to_b[u] }
                } else if u == ia {
                    in_layer(ia, v)
                } else {
                    self.node_dist[u][v]
                };
                // The connector itself: its two ends are nodes 2k and 2k + 1.
                if u < m && v < m && u / 2 == v / 2 && u != v {
                    w = w.min(self.connectors[u / 2].length_m);
                }
                if dist[u] + w < dist[v] {
                    dist[v] = dist[u] + w;
                    prev[v] = Some(u);
                }
            }
        }
        if !dist[ib].is_finite() {
            return None;
        }
        let mut hops = vec![ib];
        while let Some(u) = prev[*hops.last()?] {
            hops.push(u);
        }
        hops.reverse();
        let mut out = vec![a.point];
        for w in hops.windows(2) {
            let (x, y) = (all[w[0]], all[w[1]]);
            let connector_hop = w[0] < m && w[1] < m && w[0] / 2 == w[1] / 2;
            let same = x.layer == y.layer
                && !(connector_hop && self.connectors[w[0] / 2].length_m < self.node_dist[w[0]][w[1]]);
            if same {
                out.extend(self.layers[x.layer].path(x, y)?.into_iter().skip(1));
            } else {
                out.push(y.point);
            }
        }
        Some(out)
    }
}
