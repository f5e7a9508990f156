//! The corner graph: exact one-to-many geodesics on flat layers.
//!
//! A shortest path among polygonal obstacles is a polyline that bends only at the obstacles' convex corners,
//! which are the reflex vertices of the free space (the classic visibility-graph construction). The graph's
//! nodes are those vertices on every layer (and every vertex that is not a plain convex boundary vertex, so
//! meshes with interior or pinched vertices stay exact) plus the connector ends; its edges join nodes that see
//! each other and are tangent at both ends (a shortest path never bends the other way round a corner), and
//! each connector. Node-to-node distances are computed once, when the mesh is built: an all-pairs table up to
//! [`MAX_CORNER_NODES`] nodes, hub labels above it ([`super::hubs`]), which hold the same distances in a few
//! hundred entries a node, where a table would grow with the square of the corners.
//!
//! A query from `a` to `b` is then: the straight line when `a` sees `b`, else the minimum over the corners `a`
//! sees and the corners `b` sees of `|a c| + D[c][c'] + |c' b|` (with labels: the best distance from `a` to
//! each hub of the corners it sees, against the hubs of the corners `b` sees). One source to many targets
//! computes the source's field over all nodes once (`D` rows, or the labels, against the source's visible
//! corners) and each target costs only its own visible corners. A path through labels is a Dijkstra over the
//! graph's edges (paths are few, lengths many). Visible-corner sets are found by triangular expansion (the
//! visible part of the mesh only) and cached for fixed points.
//!
//! Vertices are taken at the path engine's single-precision positions, so a length here is the same sum of the
//! same segments polyanya's path gives, up to the order of the additions (the last bits).

use std::collections::BinaryHeap;
use std::sync::Mutex;

use super::Location;
use super::hubs::{Entry, HubLabels};
use super::kept::{Generations, Hubs, Sight, key_of};
use super::layer::Layer;
use super::store::{Reader, Writer, damaged};
use super::visibility::{NONE, Plane, Reach, SLACK_M, Step, dist, orient};
use crate::Connector;
use crate::error::Result;

mod labelled;

/// The largest graph whose all-pairs table is kept (8,192 nodes: 512 MiB of distances). A graph with more
/// nodes keeps hub labels instead.
pub const MAX_CORNER_NODES: usize = 8192;

/// The largest graph built at all (a million corners, about 50 million edges); a mesh with more answers
/// through the path engine, as does one whose hub labels would pass [`super::hubs::MAX_ENTRIES`].
pub const MAX_GRAPH_NODES: usize = 1 << 20;

/// How many fixed points' visible corners one generation of a mesh's cache holds (two are kept).
/// 16 Ki points: a house's candidates, viewpoints, nodes and starts are a few thousand; at a few dozen corners
/// a point that is a few MiB a mesh.
const MAX_CACHED_POINTS: usize = 1 << 14;

/// How many hub entries one generation of a labelled mesh's kept virtual labels holds (two are kept): 4 Mi
/// entries, 48 MiB. A point on a campus floor reaches a few hundred hubs through the corners it sees.
const MAX_CACHED_HUB_ENTRIES: usize = 1 << 22;

/// A node of the graph.
#[derive(Debug, Clone, Copy)]
struct Node {
    layer: usize,
    /// The layer vertex it sits on (`NONE` for a connector end).
    vertex: u32,
    point: [f64; 2],
    /// The boundary neighbours (previous, next) of a corner with one fan, for the tangency test.
    tangent: Option<([f64; 2], [f64; 2])>,
}

/// What gives the distance between two nodes.
#[derive(Debug)]
enum Distances {
    /// Row-major all-pairs distances (infinite when unreachable), up to [`MAX_CORNER_NODES`] nodes.
    Table(Vec<f64>),
    /// Hub labels, above it.
    Labels(HubLabels),
}

/// Exact all-pairs distances between obstacle corners and connector ends, for meshes of flat layers.
#[derive(Debug)]
pub struct CornerGraph {
    planes: Vec<Plane>,
    nodes: Vec<Node>,
    /// The node of each vertex of each layer (`NONE` when the vertex is not a node).
    node_of: Vec<Vec<u32>>,
    /// Connector-end nodes per layer.
    ends_on: Vec<Vec<u32>>,
    distances: Distances,
    /// Each node's edges (node, length), sorted by node.
    adjacency: Vec<Vec<(u32, f64)>>,
    edges: usize,
    /// Whether no edge is shorter than the straight line between its ends ([`labelled::no_shortcuts`]).
    bounded: bool,
    build_s: f64,
    /// What fixed points see, each with the radius it was found within (infinite: everything).
    sights: Mutex<Generations<Sight>>,
    /// With labels: fixed points' virtual labels, each with the radius of the sight it was made from.
    hubs: Mutex<Generations<Hubs>>,
    /// With labels: the points asked about once (whose sight is found for that query alone).
    asked: Mutex<Generations<()>>,
}

thread_local! {
    /// A sight's expansion stack and the corners it found, reused from one sight to the next.
    static SIGHT_SCRATCH: std::cell::RefCell<(Vec<Step>, Vec<u32>)> = std::cell::RefCell::default();
}

/// Whether the segment from corner `c` toward `other` is tangent at `c` (does not cut into the obstacle): both
/// boundary neighbours on one side of the line. A neighbour counts as on the line when it, or `other`, lies
/// within [`SLACK_M`] of the line through `c` and the other one: a point on a wall in double precision is that
/// far from the single-precision wall, which tilts a short segment along the wall by a large angle. Only a
/// pruning: a segment kept here still has to be seen.
fn tangent_at(node: &Node, other: [f64; 2]) -> bool {
    node.tangent.is_none_or(|(prev, next)| {
        let span = dist(node.point, other);
        let side = |x: [f64; 2]| {
            let o = orient(node.point, other, x);
            if o.abs() <= SLACK_M * span.max(dist(node.point, x)) { 0.0 } else { o }
        };
        side(prev) * side(next) >= 0.0
    })
}

impl CornerGraph {
    /// Builds the graph for flat layers; `None` when a layer has heights or the graph would be too large.
    pub(super) fn build(layers: &[Layer], connectors: &[Connector], ends: &[Location]) -> Option<Self> {
        Self::build_with(layers, connectors, ends, MAX_CORNER_NODES)
    }

    /// [`Self::build`], with an all-pairs table up to `table_limit` nodes and hub labels above it.
    pub(super) fn build_with(
        layers: &[Layer],
        connectors: &[Connector],
        ends: &[Location],
        table_limit: usize,
    ) -> Option<Self> {
        if layers.iter().any(|l| l.has_heights) {
            return None;
        }
        let started = std::time::Instant::now();
        let planes: Vec<Plane> = layers.iter().map(|l| Plane::new(&l.vertices, &l.triangles)).collect();
        let mut nodes = Vec::new();
        let mut node_of = Vec::new();
        for (li, plane) in planes.iter().enumerate() {
            let mut of = vec![NONE; plane.points.len()];
            for (v, slot) in of.iter_mut().enumerate() {
                let tangent = match corner_kind(plane, v as u32) {
                    Kind::Convex => continue,
                    Kind::Corner(prev, next) => Some((prev, next)),
                    Kind::Other => None,
                };
                {
                    *slot = nodes.len() as u32;
                    nodes.push(Node { layer: li, vertex: v as u32, point: plane.points[v], tangent });
                }
            }
            node_of.push(of);
        }
        let mut ends_on = vec![Vec::new(); planes.len()];
        for end in ends {
            ends_on[end.layer].push(nodes.len() as u32);
            nodes.push(Node { layer: end.layer, vertex: NONE, point: [end.point.x, end.point.y], tangent: None });
        }
        if nodes.len() > MAX_GRAPH_NODES {
            return None;
        }
        let mut graph = Self {
            planes,
            nodes,
            node_of,
            ends_on,
            distances: Distances::Table(Vec::new()),
            adjacency: Vec::new(),
            edges: 0,
            bounded: false,
            build_s: 0.0,
            sights: Mutex::new(Generations::new(MAX_CACHED_POINTS)),
            hubs: Mutex::new(Generations::new(MAX_CACHED_HUB_ENTRIES)),
            asked: Mutex::new(Generations::new(MAX_CACHED_POINTS)),
        };
        let adjacency = graph.adjacency(layers, connectors, ends);
        graph.edges = adjacency.iter().map(Vec::len).sum::<usize>() / 2;
        graph.distances = if graph.nodes.len() <= table_limit {
            Distances::Table(all_pairs(&adjacency))
        } else {
            Distances::Labels(HubLabels::build(&adjacency)?)
        };
        graph.bounded = labelled::no_shortcuts(&graph.nodes, &adjacency);
        graph.adjacency = adjacency;
        graph.build_s = started.elapsed().as_secs_f64();
        Some(graph)
    }

    /// Writes what [`Self::read`] needs beside the layers (the kept navmesh, `store.rs`).
    pub(super) fn write(&self, w: &mut Writer) {
        w.len(self.nodes.len());
        for n in &self.nodes {
            w.len(n.layer);
            w.u32(n.vertex);
            w.f64(n.point[0]);
            w.f64(n.point[1]);
            match n.tangent {
                Some((prev, next)) => {
                    w.u8(1);
                    for c in prev.iter().chain(&next) {
                        w.f64(*c);
                    }
                }
                None => w.u8(0),
            }
        }
        for rows in [&self.node_of, &self.ends_on] {
            w.len(rows.len());
            for row in rows {
                w.u32s(row);
            }
        }
        // Labels go after the edges, so a table graph's bytes are what they were before labels existed.
        w.f64s(match &self.distances {
            Distances::Table(table) => table,
            Distances::Labels(_) => &[],
        });
        for list in &self.adjacency {
            w.len(list.len());
            for (j, d) in list {
                w.u32(*j);
                w.f64(*d);
            }
        }
        // Not the build time: the bytes are a function of the mesh alone (a read-back graph reports 0 s).
        w.len(self.edges);
        if let Distances::Labels(labels) = &self.distances {
            let (offsets, hubs, dists) = labels.parts();
            w.u32s(offsets);
            w.u32s(hubs);
            w.f64s(dists);
        }
    }

    /// The graph [`Self::write`] wrote for `layers`, its planes derived again from them; every index checked.
    pub(super) fn read(r: &mut Reader<'_>, layers: &[Layer]) -> Result<Self> {
        let planes: Vec<Plane> = layers.iter().map(|l| Plane::new(&l.vertices, &l.triangles)).collect();
        let n = r.len(29)?;
        if n > MAX_GRAPH_NODES {
            return Err(damaged(format!("{n} corner nodes (at most {MAX_GRAPH_NODES} are kept)")));
        }
        let mut nodes = Vec::with_capacity(n);
        for _ in 0..n {
            let layer = r.index(planes.len(), "corner layer")?;
            let vertex = r.u32()?;
            if vertex != NONE && vertex as usize >= planes[layer].points.len() {
                return Err(damaged(format!("corner vertex {vertex} is out of range")));
            }
            let point = [r.f64()?, r.f64()?];
            let tangent = match r.u8()? {
                0 => None,
                _ => Some(([r.f64()?, r.f64()?], [r.f64()?, r.f64()?])),
            };
            nodes.push(Node { layer, vertex, point, tangent });
        }
        let mut per_layer = || -> Result<Vec<Vec<u32>>> {
            r.len_of(8, planes.len(), "corner rows per layer")?;
            let rows = (0..planes.len()).map(|_| r.u32s()).collect::<Result<Vec<_>>>()?;
            if rows.iter().flatten().any(|i| *i != NONE && *i as usize >= n) {
                return Err(damaged("a corner node index is out of range"));
            }
            Ok(rows)
        };
        let node_of = per_layer()?;
        let ends_on = per_layer()?;
        if node_of.iter().zip(&planes).any(|(row, p)| row.len() != p.points.len()) {
            return Err(damaged("a layer's corner index does not cover its vertices"));
        }
        if ends_on.iter().flatten().any(|i| *i == NONE) {
            return Err(damaged("a connector end names no node"));
        }
        // A graph with labels wrote an empty table (and has nodes: an empty graph's table is empty too).
        let table = r.f64s()?;
        let labelled = n > 0 && table.is_empty();
        if !labelled && table.len() != n * n {
            return Err(damaged(format!("an all-pairs table of {} for {n} nodes", table.len())));
        }
        let mut adjacency = Vec::with_capacity(n);
        for _ in 0..n {
            let m = r.len(12)?;
            let mut list = Vec::with_capacity(m);
            for _ in 0..m {
                let j = r.u32()?;
                if j as usize >= n {
                    return Err(damaged(format!("corner edge to node {j} of {n}")));
                }
                list.push((j, r.f64()?));
            }
            adjacency.push(list);
        }
        let edges = r.u64()? as usize;
        let distances = if labelled {
            let (offsets, hubs, dists) = (r.u32s()?, r.u32s()?, r.f64s()?);
            if offsets.len() != n + 1 {
                return Err(damaged(format!("hub label offsets for {} nodes, expected {n}", offsets.len().max(1) - 1)));
            }
            Distances::Labels(
                HubLabels::from_parts(offsets, hubs, dists)
                    .ok_or_else(|| damaged("hub labels out of order or naming a hub out of range"))?,
            )
        } else {
            Distances::Table(table)
        };
        Ok(Self {
            planes,
            bounded: labelled::no_shortcuts(&nodes, &adjacency),
            nodes,
            node_of,
            ends_on,
            distances,
            adjacency,
            edges,
            build_s: 0.0,
            sights: Mutex::new(Generations::new(MAX_CACHED_POINTS)),
            hubs: Mutex::new(Generations::new(MAX_CACHED_HUB_ENTRIES)),
            asked: Mutex::new(Generations::new(MAX_CACHED_POINTS)),
        })
    }

    /// Edges: visible, tangent node pairs on each layer, and the connectors.
    fn adjacency(&self, layers: &[Layer], connectors: &[Connector], ends: &[Location]) -> Vec<Vec<(u32, f64)>> {
        let n = self.nodes.len();
        let mut adjacency: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
        let first_end = n - ends.len();
        for i in 0..first_end {
            let node = self.nodes[i];
            let plane = &self.planes[node.layer];
            let sight =
                self.sight_from(node.layer, node.point, &plane.fans[node.vertex as usize], Reach::disk(f64::INFINITY));
            for (j, d) in sight.iter() {
                if (*j as usize) > i && (*j as usize) < first_end && tangent_at(&node, self.nodes[*j as usize].point) {
                    adjacency[i].push((*j, *d));
                    adjacency[*j as usize].push((i as u32, *d));
                }
            }
        }
        for (e, end) in ends.iter().enumerate() {
            let i = first_end + e;
            let starts = starts_of(&layers[end.layer], end);
            let p = [end.point.x, end.point.y];
            for (j, d) in self.sight_from(end.layer, p, &starts, Reach::disk(f64::INFINITY)).iter() {
                if (*j as usize) < first_end {
                    adjacency[i].push((*j, *d));
                    adjacency[*j as usize].push((i as u32, *d));
                }
            }
            for (f, other) in ends.iter().enumerate().skip(e + 1) {
                let q = [other.point.x, other.point.y];
                if other.layer == end.layer && self.planes[end.layer].sees(p, &starts, q) {
                    let d = dist(p, q);
                    adjacency[i].push(((first_end + f) as u32, d));
                    adjacency[first_end + f].push((i as u32, d));
                }
            }
        }
        for (k, c) in connectors.iter().enumerate() {
            let (a, b) = (first_end + 2 * k, first_end + 2 * k + 1);
            adjacency[a].push((b as u32, c.length_m));
            adjacency[b].push((a as u32, c.length_m));
        }
        for list in &mut adjacency {
            list.sort_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)));
        }
        adjacency
    }

    /// Nodes in the graph.
    pub fn nodes(&self) -> usize {
        self.nodes.len()
    }

    /// Edges in the graph (connectors included).
    pub fn edges(&self) -> usize {
        self.edges
    }

    /// Seconds the graph took to build (visibility, then the distances); 0 for one read back from bytes.
    pub fn build_seconds(&self) -> f64 {
        self.build_s
    }

    /// The mean hub-label size when the graph keeps labels (above [`MAX_CORNER_NODES`] nodes), else `None`
    /// (an all-pairs table).
    pub fn mean_label(&self) -> Option<f64> {
        match &self.distances {
            Distances::Table(_) => None,
            Distances::Labels(l) => Some(l.entries() as f64 / l.nodes().max(1) as f64),
        }
    }

    /// Bytes held by the distances (table or labels) and the graph.
    pub fn bytes(&self) -> usize {
        let distances = match &self.distances {
            Distances::Table(table) => table.len() * 8,
            Distances::Labels(labels) => labels.bytes(),
        };
        distances
            + self.edges * 2 * 16
            + self.nodes.len() * std::mem::size_of::<Node>()
            + self.planes.iter().map(|p| p.triangles.len() * 24 + p.points.len() * 40).sum::<usize>()
    }

    /// The corners (and connector ends) on `layer` that `p`, in triangles `starts`, sees, tangent at each
    /// corner: all of those within `reach` of it, and perhaps some beyond.
    fn sight_from(&self, layer: usize, p: [f64; 2], starts: &[u32], reach: Reach) -> Sight {
        SIGHT_SCRATCH.with_borrow_mut(|(stack, ids)| {
            ids.clear();
            let of = &self.node_of[layer];
            self.planes[layer].visible_vertices(p, starts, reach, stack, |v| {
                if of[v as usize] != NONE {
                    ids.push(of[v as usize]);
                }
            });
            // A corner seen through several windows comes once; its distance only for those kept.
            ids.sort_unstable();
            ids.dedup();
            let mut seen: Vec<(u32, f64)> = ids
                .iter()
                .map(|&n| &self.nodes[n as usize])
                .zip(ids.iter())
                .filter(|(node, _)| tangent_at(node, p))
                .map(|(node, &n)| (n, dist(p, node.point)))
                .collect();
            self.visible_ends(layer, p, starts, |e, d| seen.push((e, d)));
            seen.into()
        })
    }

    /// Each corner node `p` (in triangles `starts` of `layer`) sees, with its straight-line distance; a corner
    /// seen through several windows comes more than once, and whether a path can turn there is the caller's
    /// test. `stack` is the expansion's working space, and `reach` its bound ([`Plane::visible_vertices`]).
    fn visible_corners(
        &self,
        layer: usize,
        p: [f64; 2],
        starts: &[u32],
        reach: Reach,
        stack: &mut Vec<Step>,
        mut visit: impl FnMut(u32, f64),
    ) {
        let plane = &self.planes[layer];
        plane.visible_vertices(p, starts, reach, stack, |v| {
            let node = self.node_of[layer][v as usize];
            if node != NONE {
                visit(node, dist(p, plane.points[v as usize]));
            }
        });
    }

    /// Each path end of `layer` that `p` (in triangles `starts`) sees, with its straight-line distance.
    fn visible_ends(&self, layer: usize, p: [f64; 2], starts: &[u32], mut visit: impl FnMut(u32, f64)) {
        for &e in &self.ends_on[layer] {
            let q = self.nodes[e as usize].point;
            if self.planes[layer].sees(p, starts, q) {
                visit(e, dist(p, q));
            }
        }
    }

    /// What a located point sees, cached.
    fn sight(&self, layer: &Layer, loc: &Location) -> Sight {
        self.sight_within(layer, loc, f64::INFINITY)
    }

    /// What a located point sees within `radius` (and perhaps beyond), cached: a point kept with a radius at
    /// least as large answers from the cache.
    fn sight_within(&self, layer: &Layer, loc: &Location, radius: f64) -> Sight {
        let key = key_of(loc);
        if let Some(s) = self.sights.lock().ok().and_then(|mut c| c.get(key, radius)) {
            return s;
        }
        let starts = starts_of(layer, loc);
        let s = self.sight_from(loc.layer, [loc.point.x, loc.point.y], &starts, Reach::disk(radius));
        if let Ok(mut c) = self.sights.lock() {
            c.put(key, radius, s.clone(), 1);
        }
        s
    }

    /// Whether `a` sees `b` (same layer): the straight-line length if so.
    fn direct(&self, layer: &Layer, a: &Location, b: &Location) -> Option<f64> {
        if a.layer != b.layer {
            return None;
        }
        let (p, q) = ([a.point.x, a.point.y], [b.point.x, b.point.y]);
        self.planes[a.layer].sees(p, &starts_of(layer, a), q).then(|| dist(p, q))
    }

    /// The geodesic between two located points of the same island, `None` when unreachable or longer than
    /// `limit` (pass infinity for no limit).
    pub(super) fn geodesic(&self, layers: &[Layer], a: &Location, b: &Location, limit: f64) -> Option<f64> {
        let straight = if a.layer == b.layer { dist([a.point.x, a.point.y], [b.point.x, b.point.y]) } else { 0.0 };
        if straight > limit {
            return None;
        }
        if let Some(d) = self.direct(&layers[a.layer], a, b) {
            return Some(d);
        }
        if let Distances::Labels(labels) = &self.distances {
            let best = self.through_labels(labels, layers, (a, b), straight, limit);
            return (best.is_finite() && best <= limit).then_some(best);
        }
        let (sa, sb) = (self.sight(&layers[a.layer], a), self.sight(&layers[b.layer], b));
        let Distances::Table(table) = &self.distances else { return None };
        let n = self.nodes.len();
        let mut best = f64::INFINITY;
        for &(i, da) in sa.iter().filter(|s| s.1 <= limit) {
            let row = &table[i as usize * n..(i as usize + 1) * n];
            for &(j, db) in sb.iter() {
                let d = da + row[j as usize] + db;
                if d < best {
                    best = d;
                }
            }
        }
        (best <= limit).then_some(best)
    }

    /// The shortest path between two located points as plan-view points with their layers, from `a` to `b`
    /// (consecutive points on different layers are a connector's two ends).
    pub(super) fn path(&self, layers: &[Layer], a: &Location, b: &Location) -> Option<Vec<(usize, [f64; 2])>> {
        let (p, q) = ([a.point.x, a.point.y], [b.point.x, b.point.y]);
        if self.direct(&layers[a.layer], a, b).is_some() {
            return Some(vec![(a.layer, p), (b.layer, q)]);
        }
        let (sa, sb) = (self.sight(&layers[a.layer], a), self.sight(&layers[b.layer], b));
        let table = match &self.distances {
            Distances::Table(table) => table,
            Distances::Labels(_) => {
                let mut out = vec![(a.layer, p)];
                let at = |u: u32| (self.nodes[u as usize].layer, self.nodes[u as usize].point);
                out.extend(self.search(&sa, &sb)?.into_iter().map(at));
                out.push((b.layer, q));
                return Some(out);
            }
        };
        let n = self.nodes.len();
        let mut best = (f64::INFINITY, 0, 0);
        for &(i, da) in sa.iter() {
            for &(j, db) in sb.iter() {
                let d = da + table[i as usize * n + j as usize] + db;
                if d < best.0 {
                    best = (d, i, j);
                }
            }
        }
        if !best.0.is_finite() {
            return None;
        }
        let (_, mut u, j) = best;
        let mut out = vec![(a.layer, p)];
        out.push((self.nodes[u as usize].layer, self.nodes[u as usize].point));
        // Follow, from each node, the edge that keeps to the shortest path to `j` (the one whose length plus
        // the rest matches the table best), always strictly nearer `j`: no cycles, at most n hops.
        for _ in 0..n {
            if u == j {
                out.push((b.layer, q));
                return Some(out);
            }
            let rest = table[u as usize * n + j as usize];
            let miss = |&(k, w): &(u32, f64)| (w + table[k as usize * n + j as usize] - rest).abs();
            u = self.adjacency[u as usize]
                .iter()
                .filter(|(k, _)| *k == j || table[*k as usize * n + j as usize] < rest)
                .min_by(|x, y| miss(x).total_cmp(&miss(y)))?
                .0;
            out.push((self.nodes[u as usize].layer, self.nodes[u as usize].point));
        }
        None
    }

    /// The field of a set of sources: the geodesic from the nearest source to every node, with the triangles
    /// each source lies in (for [`Self::geodesic_from`]'s straight lines).
    pub(super) fn field(&self, layers: &[Layer], sources: &[Location]) -> (Vec<f64>, Vec<Vec<u32>>) {
        let n = self.nodes.len();
        // The nearest source's distance to each corner first, so each corner's row is read once however many
        // sources see it: rounding is monotonic, so min over sources of (da + d) is (min da) + d to the bit.
        // A source's corners are what [`Self::sight_from`] finds, taken straight into the minimum: a field's
        // sources (a goal's thousands of viewpoints) are each seen once, so they bypass the cache, and one
        // expansion stack and one stamp per node (the last source that saw it) serve them all.
        let mut via_corner = vec![f64::INFINITY; n];
        let mut stack: Vec<Step> = Vec::new();
        let mut stamp = vec![u32::MAX; n];
        let mut all_starts = Vec::with_capacity(sources.len());
        for (s, a) in sources.iter().enumerate() {
            let p = [a.point.x, a.point.y];
            let starts = starts_of(&layers[a.layer], a);
            let mut take = |node: u32, d: f64| {
                let slot = &mut via_corner[node as usize];
                if d < *slot {
                    *slot = d;
                }
            };
            self.visible_corners(a.layer, p, &starts, Reach::disk(f64::INFINITY), &mut stack, |node, d| {
                if stamp[node as usize] != s as u32 {
                    stamp[node as usize] = s as u32;
                    if tangent_at(&self.nodes[node as usize], p) {
                        take(node, d);
                    }
                }
            });
            self.visible_ends(a.layer, p, &starts, &mut take);
            all_starts.push(starts);
        }
        let mut to = vec![f64::INFINITY; n];
        match &self.distances {
            Distances::Table(table) => {
                for (i, &da) in via_corner.iter().enumerate().filter(|(_, da)| da.is_finite()) {
                    let row = &table[i * n..(i + 1) * n];
                    for (slot, &d) in to.iter_mut().zip(row) {
                        let via = da + d;
                        if via < *slot {
                            *slot = via;
                        }
                    }
                }
            }
            Distances::Labels(labels) => {
                // The sources' distance to every hub, then every node's through its own hubs.
                let mut hub = vec![f64::INFINITY; n];
                for (i, &da) in via_corner.iter().enumerate().filter(|(_, da)| da.is_finite()) {
                    labels.relax(i as u32, da, &mut hub);
                }
                for (j, slot) in to.iter_mut().enumerate() {
                    *slot = labels.through(j as u32, &hub);
                }
            }
        }
        (to, all_starts)
    }

    /// The geodesic from the nearest of a field's sources (in triangles `starts`) to `b`.
    pub(super) fn geodesic_from(
        &self,
        layers: &[Layer],
        (sources, starts): (&[Location], &[Vec<u32>]),
        to: &[f64],
        b: &Location,
    ) -> Option<f64> {
        let mut best =
            self.sight(&layers[b.layer], b).iter().map(|&(j, db)| to[j as usize] + db).fold(f64::INFINITY, f64::min);
        // A source that sees `b` directly: only those nearer in a straight line than the best so far.
        let q = [b.point.x, b.point.y];
        for (a, starts) in sources.iter().zip(starts).filter(|(a, _)| a.layer == b.layer) {
            let p = [a.point.x, a.point.y];
            let straight = dist(p, q);
            if straight < best && self.planes[a.layer].sees(p, starts, q) {
                best = straight;
            }
        }
        best.is_finite().then_some(best)
    }
}

impl CornerGraph {
    /// The nodes of a shortest path from the corners `sa` sees to those `sb` sees: a Dijkstra over the edges,
    /// from each corner of `sa` at its distance, until the best exit is settled.
    fn search(&self, sa: &[(u32, f64)], sb: &[(u32, f64)]) -> Option<Vec<u32>> {
        let n = self.nodes.len();
        let (mut dist, mut parent, mut exit) = (vec![f64::INFINITY; n], vec![NONE; n], vec![f64::INFINITY; n]);
        for &(j, db) in sb {
            exit[j as usize] = exit[j as usize].min(db);
        }
        let mut heap = BinaryHeap::new();
        for &(i, da) in sa {
            if da < dist[i as usize] {
                dist[i as usize] = da;
                heap.push(Entry(da, i));
            }
        }
        let mut best = (f64::INFINITY, NONE);
        while let Some(Entry(d, u)) = heap.pop() {
            if d >= best.0 {
                break;
            }
            if d > dist[u as usize] {
                continue;
            }
            if d + exit[u as usize] < best.0 {
                best = (d + exit[u as usize], u);
            }
            for &(v, w) in &self.adjacency[u as usize] {
                if d + w < dist[v as usize] {
                    dist[v as usize] = d + w;
                    parent[v as usize] = u;
                    heap.push(Entry(d + w, v));
                }
            }
        }
        let mut chain = Vec::new();
        let mut u = best.1;
        while u != NONE && chain.len() <= n {
            chain.push(u);
            u = parent[u as usize];
        }
        chain.reverse();
        (!chain.is_empty()).then_some(chain)
    }
}

/// The triangles of a layer that contain a located point (several on an edge or a vertex).
fn starts_of(layer: &Layer, loc: &Location) -> Vec<u32> {
    let mut starts: Vec<u32> = layer.locate([loc.point.x, loc.point.y]).into_iter().map(|(t, _)| t).collect();
    if starts.is_empty() {
        starts.push(loc.triangle);
    }
    starts
}

/// What a vertex is to the graph.
enum Kind {
    /// A plain convex boundary vertex: a shortest path never bends there.
    Convex,
    /// A reflex or straight boundary vertex with one fan, with its boundary neighbours (previous, next).
    Corner([f64; 2], [f64; 2]),
    /// An interior or pinched vertex: a node, with no tangency test.
    Other,
}

/// Whether vertex `v` is a node, and its tangency neighbours.
fn corner_kind(plane: &Plane, v: u32) -> Kind {
    let fan = &plane.fans[v as usize];
    if fan.is_empty() {
        return Kind::Convex;
    }
    let p = plane.points[v as usize];
    let mut angle = 0.0;
    let (mut prev, mut next, mut outgoing) = (None, None, 0);
    for &t in fan {
        let tri = plane.triangles[t as usize];
        let k = tri.iter().position(|&x| x == v).unwrap_or(0);
        let (b, c) = (tri[(k + 1) % 3], tri[(k + 2) % 3]);
        let (pb, pc) = (plane.points[b as usize], plane.points[c as usize]);
        let (ub, uc) = ([pb[0] - p[0], pb[1] - p[1]], [pc[0] - p[0], pc[1] - p[1]]);
        angle += (ub[0] * uc[1] - ub[1] * uc[0]).atan2(ub[0] * uc[0] + ub[1] * uc[1]);
        // Edge k (v → b) on the boundary: b is the next boundary vertex; edge k + 2 (c → v): c the previous.
        if plane.neighbours[t as usize][k] == NONE {
            next = Some(pb);
            outgoing += 1;
        }
        if plane.neighbours[t as usize][(k + 2) % 3] == NONE {
            prev = Some(pc);
        }
    }
    match (outgoing, prev, next) {
        (1, Some(prev), Some(next)) if angle > std::f64::consts::PI - 1e-9 => Kind::Corner(prev, next),
        (1, Some(_), Some(_)) => Kind::Convex,
        _ => Kind::Other,
    }
}

/// Dijkstra from every node. The rows are shared among plain threads, one a core: not rayon's, because the
/// graph is built inside a `OnceLock` that rayon workers wait on, and a worker stealing work inside the build
/// could ask for the same graph again. Each row is computed alone, so the table does not depend on the split.
fn all_pairs(adjacency: &[Vec<(u32, f64)>]) -> Vec<f64> {
    let n = adjacency.len();
    let mut table = vec![f64::INFINITY; n * n];
    if n == 0 {
        return table;
    }
    let threads = std::thread::available_parallelism().map_or(1, std::num::NonZero::get).min(n / 256 + 1);
    let rows = n.div_ceil(threads);
    std::thread::scope(|scope| {
        for (c, chunk) in table.chunks_mut(rows * n).enumerate() {
            scope.spawn(move || {
                let mut heap = BinaryHeap::new();
                for (r, row) in chunk.chunks_mut(n).enumerate() {
                    dijkstra(adjacency, (c * rows + r) as u32, row, &mut heap);
                }
            });
        }
    });
    table
}

/// Shortest distances from `source` into `row` (all infinite on entry).
pub(super) fn dijkstra(adjacency: &[Vec<(u32, f64)>], source: u32, row: &mut [f64], heap: &mut BinaryHeap<Entry>) {
    row[source as usize] = 0.0;
    heap.push(Entry(0.0, source));
    while let Some(Entry(d, u)) = heap.pop() {
        if d > row[u as usize] {
            continue;
        }
        for &(v, w) in &adjacency[u as usize] {
            let nd = d + w;
            if nd < row[v as usize] {
                row[v as usize] = nd;
                heap.push(Entry(nd, v));
            }
        }
    }
}
