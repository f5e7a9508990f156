//! Hub labels: exact distances between the nodes of a corner graph too large for an all-pairs table.
//!
//! Pruned landmark labelling (Akiba, Iwata and Yoshida, SIGMOD 2013). Nodes are ranked, and each node `u` keeps
//! a label: hubs `h` with the exact distance `d(u, h)`, such that for every pair `u, v` some hub on a shortest
//! path between them is in both labels. Then `d(u, v) = min over common hubs h of d(u, h) + d(h, v)`. The labels
//! are built by one Dijkstra per node in rank order, each pruned where the labels so far already give a
//! distance no longer than its own: a node reached that way needs no entry for this hub, and nor does anything
//! beyond it on that branch.
//!
//! The rank decides the labels' size, never their exactness. It is the number of shortest-path-tree
//! descendants summed over a few trees from spread-out roots in each connected part (a node many shortest
//! paths pass through, such as a corner at a door or a corridor's junction, comes first), then the degree, then
//! the index; every tie is broken by index, so the labels are a function of the graph alone.
//!
//! Memory is the labels, 12 bytes an entry (hub and distance), and the build refuses to pass [`MAX_ENTRIES`].

use std::collections::BinaryHeap;
use std::sync::Arc;

/// The most label entries kept (12 bytes each: 1.5 GiB; offsets are `u32`). A graph whose labels would pass it
/// gets none, and polyanya answers its queries.
pub const MAX_ENTRIES: usize = 128 << 20;

/// How many shortest-path trees vote for the rank, shared among the graph's parts by their size.
const RANK_TREES: usize = 64;

/// Hub labels of an undirected graph with non-negative edge lengths.
#[derive(Debug, Clone, PartialEq)]
pub struct HubLabels {
    /// Where each node's label starts in `hubs` and `dists` (`n + 1` offsets).
    offsets: Vec<u32>,
    /// Each entry's hub, as its rank (labels are sorted by it).
    hubs: Vec<u32>,
    /// Each entry's distance from the node to the hub.
    dists: Vec<f64>,
}

impl HubLabels {
    /// Labels for `adjacency` (each node's (neighbour, length) list), or `None` when they would pass
    /// [`MAX_ENTRIES`].
    pub fn build(adjacency: &[Vec<(u32, f64)>]) -> Option<Self> {
        let n = adjacency.len();
        let order = rank_order(adjacency);
        let mut labels: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
        let mut entries = 0usize;
        // `hub_dist[r]`: the distance from this round's root to the hub of rank r (its label, spread out).
        let mut hub_dist = vec![f64::INFINITY; n];
        let mut dist = vec![f64::INFINITY; n];
        let mut reached: Vec<u32> = Vec::new();
        let mut heap = BinaryHeap::new();
        for (rank, &root) in order.iter().enumerate() {
            for &(h, d) in &labels[root as usize] {
                hub_dist[h as usize] = d;
            }
            dist[root as usize] = 0.0;
            reached.push(root);
            heap.push(Entry(0.0, root));
            while let Some(Entry(d, u)) = heap.pop() {
                if d > dist[u as usize] {
                    continue;
                }
                let known = least_through(&labels[u as usize], &hub_dist);
                if known <= d {
                    continue;
                }
                labels[u as usize].push((rank as u32, d));
                entries += 1;
                if entries > MAX_ENTRIES {
                    return None;
                }
                for &(v, w) in &adjacency[u as usize] {
                    let nd = d + w;
                    if nd < dist[v as usize] {
                        if dist[v as usize].is_infinite() {
                            reached.push(v);
                        }
                        dist[v as usize] = nd;
                        heap.push(Entry(nd, v));
                    }
                }
            }
            for &(h, _) in &labels[root as usize] {
                hub_dist[h as usize] = f64::INFINITY;
            }
            for v in reached.drain(..) {
                dist[v as usize] = f64::INFINITY;
            }
        }
        let mut offsets = Vec::with_capacity(n + 1);
        let (mut hubs, mut dists) = (Vec::with_capacity(entries), Vec::with_capacity(entries));
        offsets.push(0);
        for label in labels {
            for (h, d) in label {
                hubs.push(h);
                dists.push(d);
            }
            offsets.push(hubs.len() as u32);
        }
        Some(Self { offsets, hubs, dists })
    }

    /// Labels from their parts, every offset and hub checked (a kept graph read back).
    pub(super) fn from_parts(offsets: Vec<u32>, hubs: Vec<u32>, dists: Vec<f64>) -> Option<Self> {
        let n = offsets.len().checked_sub(1)?;
        let ordered = offsets.first() == Some(&0)
            && offsets.windows(2).all(|w| w[0] <= w[1])
            && offsets.last().is_some_and(|&e| e as usize == hubs.len())
            && hubs.len() == dists.len()
            && hubs.iter().all(|&h| (h as usize) < n)
            && offsets.windows(2).all(|w| hubs[w[0] as usize..w[1] as usize].windows(2).all(|p| p[0] < p[1]));
        ordered.then_some(Self { offsets, hubs, dists })
    }

    /// The parts [`Self::from_parts`] takes.
    pub(super) fn parts(&self) -> (&[u32], &[u32], &[f64]) {
        (&self.offsets, &self.hubs, &self.dists)
    }

    /// Nodes labelled.
    pub fn nodes(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Entries in all labels.
    pub fn entries(&self) -> usize {
        self.hubs.len()
    }

    /// Bytes the labels hold.
    pub fn bytes(&self) -> usize {
        self.offsets.len() * 4 + self.hubs.len() * 12
    }

    /// Node `u`'s label: (hub rank, distance) pairs, by rank.
    pub fn label(&self, u: u32) -> impl Iterator<Item = (u32, f64)> + '_ {
        let (a, b) = (self.offsets[u as usize] as usize, self.offsets[u as usize + 1] as usize);
        self.hubs[a..b].iter().copied().zip(self.dists[a..b].iter().copied())
    }

    /// The least `via[h] + d(u, h)` over the hubs `h` of `u`'s label, where `via` holds a query's distance to
    /// each hub by rank. Four running minima, so each comparison does not wait on the one before it; a minimum
    /// rounds nothing, so the order changes no bit of the answer.
    pub fn through(&self, u: u32, via: &[f64]) -> f64 {
        let (a, b) = (self.offsets[u as usize] as usize, self.offsets[u as usize + 1] as usize);
        let (hubs, dists) = (&self.hubs[a..b], &self.dists[a..b]);
        let (hub_quads, hub_rest) = hubs.as_chunks::<4>();
        let (dist_quads, dist_rest) = dists.as_chunks::<4>();
        let mut m = [f64::INFINITY; 4];
        for (h, d) in hub_quads.iter().zip(dist_quads) {
            for k in 0..4 {
                let x = via[h[k] as usize] + d[k];
                m[k] = if x < m[k] { x } else { m[k] };
            }
        }
        for (h, d) in hub_rest.iter().zip(dist_rest) {
            let x = via[*h as usize] + d;
            m[0] = if x < m[0] { x } else { m[0] };
        }
        let (x, y) = (if m[1] < m[0] { m[1] } else { m[0] }, if m[3] < m[2] { m[3] } else { m[2] });
        if y < x { y } else { x }
    }

    /// Lowers `via[h]` to `base + d(u, h)` for each hub `h` of `u`'s label.
    pub fn relax(&self, u: u32, base: f64, via: &mut [f64]) {
        for (h, dh) in self.label(u) {
            let (slot, d) = (&mut via[h as usize], base + dh);
            *slot = if d < *slot { d } else { *slot };
        }
    }

    /// The virtual label of a point that sees the nodes `sight` (node, distance): for each hub of their
    /// labels, the least `d + d(node, h)`. A few hundred hubs where the labels hold tens of thousands of
    /// entries, since nearby nodes share their hubs. Hubs in the order they were first reached, so the label
    /// is a function of the sight.
    pub fn virtual_label(&self, sight: &[(u32, f64)]) -> Arc<[(u32, f64)]> {
        SCRATCH.with_borrow_mut(|(via, touched)| {
            if via.len() < self.nodes() {
                via.resize(self.nodes(), f64::INFINITY);
            }
            for &(u, base) in sight {
                self.relax(u, base, via);
            }
            // Each hub set, once: listed the first time it is met finite, then marked by its sign bit (every
            // distance is at least zero, so a negated one is a listed one).
            touched.clear();
            for &(u, _) in sight {
                let (a, b) = (self.offsets[u as usize] as usize, self.offsets[u as usize + 1] as usize);
                for &h in &self.hubs[a..b] {
                    let slot = &mut via[h as usize];
                    if slot.is_sign_positive() {
                        touched.push(h);
                        *slot = -*slot;
                    }
                }
            }
            let set = touched.len();
            for &h in &touched[..set] {
                via[h as usize] = -via[h as usize];
            }
            let out: Arc<[(u32, f64)]> = touched[..set].iter().map(|&h| (h, via[h as usize])).collect();
            for &h in &touched[..set] {
                via[h as usize] = f64::INFINITY;
            }
            out
        })
    }

    /// The number of hubs in `u`'s label.
    fn len(&self, u: u32) -> usize {
        (self.offsets[u as usize + 1] - self.offsets[u as usize]) as usize
    }

    /// Sets `via[h]` back to infinity for each hub `h` of `u`'s label.
    fn clear(&self, u: u32, via: &mut [f64]) {
        let (a, b) = (self.offsets[u as usize] as usize, self.offsets[u as usize + 1] as usize);
        for &h in &self.hubs[a..b] {
            via[h as usize] = f64::INFINITY;
        }
    }

    /// The distance between two points, each given by its virtual label or by the nodes it sees: the least
    /// `d(a, h) + d(h, b)` over their hubs (infinite when they share none). A virtual label is spread over
    /// the scratch and the other end read against it; two sights are the first's nodes' labels spread, then
    /// the second's read.
    pub fn between(&self, a: End<'_>, b: End<'_>) -> f64 {
        let least = |x: f64, y: f64| if y < x { y } else { x };
        SCRATCH.with_borrow_mut(|(via, _)| {
            if via.len() < self.nodes() {
                via.resize(self.nodes(), f64::INFINITY);
            }
            match (a, b) {
                (End::Hubs(spread), other) | (other, End::Hubs(spread)) => {
                    for &(h, d) in spread {
                        via[h as usize] = d;
                    }
                    let best = match other {
                        End::Hubs(hubs) => hubs.iter().map(|&(h, d)| via[h as usize] + d).fold(f64::INFINITY, least),
                        End::Sees(sight) => {
                            sight.iter().map(|&(u, d)| self.through(u, via) + d).fold(f64::INFINITY, least)
                        }
                    };
                    for &(h, _) in spread {
                        via[h as usize] = f64::INFINITY;
                    }
                    best
                }
                (End::Sees(a), End::Sees(b)) => {
                    // The side with fewer entries is spread (and cleared), the other read once.
                    let entries = |s: &[(u32, f64)]| s.iter().map(|&(u, _)| self.len(u)).sum::<usize>();
                    let (first, second) = if entries(a) <= entries(b) { (a, b) } else { (b, a) };
                    for &(u, d) in first {
                        self.relax(u, d, via);
                    }
                    let best = second.iter().map(|&(u, d)| self.through(u, via) + d).fold(f64::INFINITY, least);
                    for &(u, _) in first {
                        self.clear(u, via);
                    }
                    best
                }
            }
        })
    }

    /// The distance between two nodes (infinite when no hub joins them).
    pub fn distance(&self, u: u32, v: u32) -> f64 {
        let (mut a, mut b) = (self.label(u).peekable(), self.label(v).peekable());
        let mut best = f64::INFINITY;
        while let (Some(&(ha, da)), Some(&(hb, db))) = (a.peek(), b.peek()) {
            match ha.cmp(&hb) {
                std::cmp::Ordering::Less => {
                    a.next();
                }
                std::cmp::Ordering::Greater => {
                    b.next();
                }
                std::cmp::Ordering::Equal => {
                    best = best.min(da + db);
                    a.next();
                    b.next();
                }
            }
        }
        best
    }
}

/// One end of a query between two points: its virtual label ([`HubLabels::virtual_label`]), or the nodes it
/// sees with the distance to each.
#[derive(Debug, Clone, Copy)]
pub enum End<'a> {
    /// Its virtual label: (hub, distance).
    Hubs(&'a [(u32, f64)]),
    /// What it sees: (node, distance).
    Sees(&'a [(u32, f64)]),
}

thread_local! {
    /// A virtual label's best distance to each hub (infinite between uses), and the hubs it has set.
    static SCRATCH: std::cell::RefCell<(Vec<f64>, Vec<u32>)> = std::cell::RefCell::default();
}

/// The least `hub_dist[h] + d` over a label being built ([`HubLabels::through`] on its entries).
fn least_through(label: &[(u32, f64)], hub_dist: &[f64]) -> f64 {
    let (quads, rest) = label.as_chunks::<4>();
    let mut m = [f64::INFINITY; 4];
    for quad in quads {
        for k in 0..4 {
            let x = hub_dist[quad[k].0 as usize] + quad[k].1;
            m[k] = if x < m[k] { x } else { m[k] };
        }
    }
    for &(h, d) in rest {
        let x = hub_dist[h as usize] + d;
        m[0] = if x < m[0] { x } else { m[0] };
    }
    m.into_iter().fold(f64::INFINITY, |a, b| if b < a { b } else { a })
}

/// Nodes, most important first: descendants over shortest-path trees, then degree, then index. Each connected
/// part gets trees in proportion to its nodes ([`RANK_TREES`] in all, at least one a part), from spread-out
/// roots: its first node, then each time the node farthest from the roots so far. Labels never join two parts,
/// so only the order within a part matters; a map with many small islands (closed rooms) would otherwise
/// spend its trees on them.
fn rank_order(adjacency: &[Vec<(u32, f64)>]) -> Vec<u32> {
    let n = adjacency.len();
    let parts = components(adjacency);
    let mut score = vec![0u64; n];
    let mut dist = vec![f64::INFINITY; n];
    let mut parent = vec![u32::MAX; n];
    let mut settled: Vec<u32> = Vec::with_capacity(n);
    let mut below = vec![0u64; n];
    let mut from_roots = vec![f64::INFINITY; n];
    let mut heap = BinaryHeap::new();
    for part in &parts {
        let trees = (RANK_TREES * part.len()).div_ceil(n.max(1)).clamp(1, part.len());
        let mut root = part[0];
        for _ in 0..trees {
            settled.clear();
            dist[root as usize] = 0.0;
            heap.push(Entry(0.0, root));
            while let Some(Entry(d, u)) = heap.pop() {
                if d > dist[u as usize] {
                    continue;
                }
                settled.push(u);
                for &(v, w) in &adjacency[u as usize] {
                    let nd = d + w;
                    if nd < dist[v as usize] {
                        dist[v as usize] = nd;
                        parent[v as usize] = u;
                        heap.push(Entry(nd, v));
                    }
                }
            }
            // Settled nodes in reverse order: every child before its parent.
            for &u in &settled {
                below[u as usize] = 1;
            }
            for &u in settled.iter().rev() {
                score[u as usize] += below[u as usize];
                let p = parent[u as usize];
                if p != u32::MAX {
                    below[p as usize] += below[u as usize];
                }
            }
            for &u in &settled {
                from_roots[u as usize] = from_roots[u as usize].min(dist[u as usize]);
                dist[u as usize] = f64::INFINITY;
                parent[u as usize] = u32::MAX;
            }
            root = part
                .iter()
                .copied()
                .max_by(|&a, &b| from_roots[a as usize].total_cmp(&from_roots[b as usize]).then(b.cmp(&a)))
                .unwrap_or(root);
        }
    }
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.sort_by(|&a, &b| {
        score[b as usize]
            .cmp(&score[a as usize])
            .then(adjacency[b as usize].len().cmp(&adjacency[a as usize].len()))
            .then(a.cmp(&b))
    });
    order
}

/// The connected parts of the graph, each as its nodes in index order, parts in order of their first node.
fn components(adjacency: &[Vec<(u32, f64)>]) -> Vec<Vec<u32>> {
    let n = adjacency.len();
    let mut part_of = vec![u32::MAX; n];
    let mut parts: Vec<Vec<u32>> = Vec::new();
    let mut stack = Vec::new();
    for s in 0..n {
        if part_of[s] != u32::MAX {
            continue;
        }
        let id = parts.len() as u32;
        let mut members = vec![s as u32];
        part_of[s] = id;
        stack.push(s as u32);
        while let Some(u) = stack.pop() {
            for &(v, _) in &adjacency[u as usize] {
                if part_of[v as usize] == u32::MAX {
                    part_of[v as usize] = id;
                    members.push(v);
                    stack.push(v);
                }
            }
        }
        members.sort_unstable();
        parts.push(members);
    }
    parts
}

/// A heap entry ordered by smallest distance first, then node.
#[derive(PartialEq)]
pub(super) struct Entry(pub(super) f64, pub(super) u32);

impl Eq for Entry {}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A random graph of `n` nodes in two components (even and odd nodes never meet), lengths 0.5–10.5.
    fn graph(n: usize, seed: u64) -> Vec<Vec<(u32, f64)>> {
        let mut state = seed;
        let mut next = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            state >> 33
        };
        let mut adjacency = vec![Vec::new(); n];
        for _ in 0..4 * n {
            let u = next() as usize % n;
            let v = (u + 2 * (1 + next() as usize % (n / 2 - 1))) % n;
            let w = 0.5 + (next() % 1000) as f64 / 100.0;
            adjacency[u].push((v as u32, w));
            adjacency[v].push((u as u32, w));
        }
        adjacency
    }

    fn dijkstra(adjacency: &[Vec<(u32, f64)>], s: u32) -> Vec<f64> {
        let mut dist = vec![f64::INFINITY; adjacency.len()];
        crate::mesh::corners::dijkstra(adjacency, s, &mut dist, &mut BinaryHeap::new());
        dist
    }

    #[test]
    fn labels_give_every_pairs_shortest_distance() {
        for seed in 1..4 {
            let adjacency = graph(300, seed);
            let labels = HubLabels::build(&adjacency).unwrap();
            assert!(labels.entries() < 300 * 300 / 4, "labels are smaller than a table: {}", labels.entries());
            for s in (0..300).step_by(7) {
                let want = dijkstra(&adjacency, s);
                for (t, &d) in want.iter().enumerate() {
                    let got = labels.distance(s, t as u32);
                    assert!(
                        (d.is_infinite() && got.is_infinite()) || (got - d).abs() <= 1e-12 * d.max(1.0),
                        "seed {seed}: {s} -> {t}: labels {got}, Dijkstra {d}"
                    );
                }
            }
        }
    }

    #[test]
    fn labels_are_a_function_of_the_graph_and_damaged_parts_are_refused() {
        let adjacency = graph(120, 9);
        let labels = HubLabels::build(&adjacency).unwrap();
        assert_eq!(HubLabels::build(&adjacency).unwrap(), labels);
        let (offsets, hubs, dists) = labels.parts();
        let again = HubLabels::from_parts(offsets.to_vec(), hubs.to_vec(), dists.to_vec()).unwrap();
        assert_eq!(again, labels);
        let mut bad_hub = hubs.to_vec();
        bad_hub[3] = 120;
        assert!(HubLabels::from_parts(offsets.to_vec(), bad_hub, dists.to_vec()).is_none());
        let mut unsorted = hubs.to_vec();
        let (a, b) = (offsets[5] as usize, offsets[6] as usize);
        assert!(b - a >= 2, "node 5 has a label of two entries or more");
        unsorted.swap(a, a + 1);
        assert!(HubLabels::from_parts(offsets.to_vec(), unsorted, dists.to_vec()).is_none());
        let mut short = offsets.to_vec();
        *short.last_mut().unwrap() -= 1;
        assert!(HubLabels::from_parts(short, hubs.to_vec(), dists.to_vec()).is_none());
    }
}
