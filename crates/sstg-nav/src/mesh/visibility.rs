//! Visibility inside one flat layer by triangular expansion: which vertices a point sees, and whether it sees
//! another point. Both walk the triangulation from the point's triangles, narrowing an angular window at every
//! edge crossed; boundary edges (no neighbour) stop the walk. The cost is the number of triangles the point
//! sees, never the size of the map.

/// A flat layer's triangles with their neighbours, in the coordinates the path engine uses.
#[derive(Debug)]
pub(super) struct Plane {
    /// Vertex positions (each coordinate rounded to `f32` and back, as the path engine stores them).
    pub(super) points: Vec<[f64; 2]>,
    /// Counter-clockwise triangles.
    pub(super) triangles: Vec<[u32; 3]>,
    /// The triangle across edge k (vertices k and k + 1) of each triangle, `NONE` on the boundary.
    pub(super) neighbours: Vec<[u32; 3]>,
    /// The triangles around each vertex.
    pub(super) fans: Vec<Vec<u32>>,
}

/// How far outside a triangle a point may lie and still be in it, metres: a few single-precision ulps at
/// 100 m from the origin, the distance between a vertex and its rounded copy.
pub(super) const SLACK_M: f64 = 1e-5;

/// No neighbour: a boundary edge.
pub(super) const NONE: u32 = u32::MAX;

/// Twice the signed area of (a, b, c): positive when c is to the left of a → b.
pub(super) fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Plan-view distance.
pub(super) fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    (dx * dx + dy * dy).sqrt()
}

/// Plan-view distance from `p` to the segment `a b`.
fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    dist(p, [a[0] + t * dx, a[1] + t * dy])
}

/// How far an expansion from a point `p` reaches: it visits every visible vertex `x` within a radius of `p`
/// (a disk), or with `|p x| + |x q| <= sum` (an ellipse with foci `p` and `q`), and perhaps some beyond.
#[derive(Debug, Clone, Copy)]
pub(super) struct Reach {
    /// The second focus (`None`: a disk around `p`).
    focus: Option<[f64; 2]>,
    /// The radius of a disk, or the sum of an ellipse; infinite for everything.
    bound: f64,
}

impl Reach {
    /// What lies within `radius` of the point (everything when infinite).
    pub(super) fn disk(radius: f64) -> Self {
        Self { focus: None, bound: radius }
    }

    /// What lies on a path of at most `sum` from the point to `focus`.
    pub(super) fn ellipse(focus: [f64; 2], sum: f64) -> Self {
        Self { focus: Some(focus), bound: sum }
    }

    /// Whether no point of the segment `a b` is within reach of `p`: its distance from `p`, plus its distance
    /// from the focus (no point of it is nearer either), passes the bound.
    fn beyond(&self, p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> bool {
        self.bound.is_finite()
            && segment_distance(p, a, b) + self.focus.map_or(0.0, |q| segment_distance(q, a, b)) > self.bound
    }
}

/// How a walk along a segment ended.
enum Walk {
    Reached,
    Blocked,
    /// The segment passes exactly through this vertex.
    Through(u32),
}

/// A window of the expansion: the triangle entered, the edge it was entered by, and the window's right
/// (clockwise) and left bounds as vertices.
#[derive(Debug, Clone, Copy)]
pub(super) struct Step {
    triangle: u32,
    edge: usize,
    right: u32,
    left: u32,
}

impl Plane {
    pub(super) fn new(vertices: &[[f64; 3]], triangles: &[[u32; 3]]) -> Self {
        let points: Vec<[f64; 2]> = vertices.iter().map(|v| [f64::from(v[0] as f32), f64::from(v[1] as f32)]).collect();
        let mut edges: std::collections::HashMap<(u32, u32), (u32, usize)> =
            std::collections::HashMap::with_capacity(triangles.len() * 3);
        let mut neighbours = vec![[NONE; 3]; triangles.len()];
        let mut fans = vec![Vec::new(); points.len()];
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                fans[tri[k] as usize].push(t as u32);
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                // The neighbour lists this edge the other way round.
                if let Some((u, j)) = edges.remove(&(b, a)) {
                    neighbours[t][k] = u;
                    neighbours[u as usize][j] = t as u32;
                } else {
                    edges.insert((a, b), (t as u32, k));
                }
            }
        }
        Self { points, triangles: triangles.to_vec(), neighbours, fans }
    }

    fn corner(&self, t: u32, k: usize) -> u32 {
        self.triangles[t as usize][k % 3]
    }

    fn at(&self, v: u32) -> [f64; 2] {
        self.points[v as usize]
    }

    /// The edge of triangle `n` that borders triangle `from`.
    fn edge_back(&self, n: u32, from: u32) -> usize {
        (0..3).find(|&j| self.neighbours[n as usize][j] == from).unwrap_or(0)
    }

    /// Pushes the windows through the edges of the start triangles that `p` looks through.
    fn seed(&self, p: [f64; 2], starts: &[u32], stack: &mut Vec<Step>) {
        for &t in starts {
            for k in 0..3 {
                let n = self.neighbours[t as usize][k];
                let (a, b) = (self.corner(t, k), self.corner(t, k + 1));
                if n == NONE || orient(p, self.at(a), self.at(b)) <= 0.0 {
                    continue;
                }
                let j = self.edge_back(n, t);
                stack.push(Step { triangle: n, edge: j, right: a, left: b });
            }
        }
    }

    /// The vertices `p` sees, given the triangles that contain it (several when it lies on an edge or a
    /// vertex): `visit` is called once per visible vertex (a vertex seen through several windows may be
    /// reported more than once; the caller deduplicates).
    ///
    /// `stack` is the expansion's working space, empty on return: a caller walking from many points passes
    /// the same one, so the walk allocates nothing once it has grown.
    ///
    /// The walk does not cross an edge out of `reach`: every vertex within reach is still visited (each point
    /// of its line of sight is within reach too, so that line crosses only edges within reach), and some
    /// beyond it.
    pub(super) fn visible_vertices(
        &self,
        p: [f64; 2],
        starts: &[u32],
        reach: Reach,
        stack: &mut Vec<Step>,
        mut visit: impl FnMut(u32),
    ) {
        stack.clear();
        for &t in starts {
            for k in 0..3 {
                visit(self.corner(t, k));
            }
        }
        self.seed(p, starts, stack);
        while let Some(s) = stack.pop() {
            let w = self.corner(s.triangle, s.edge + 2);
            let (r, l, pw) = (self.at(s.right), self.at(s.left), self.at(w));
            let (o_r, o_l) = (orient(p, r, pw), orient(p, pw, l));
            if o_r >= 0.0 && o_l >= 0.0 {
                visit(w);
            }
            // Edge (a, w) is edge + 1 of the triangle; edge (w, b) is edge + 2.
            let right_part = (s.right, if o_l > 0.0 { w } else { s.left });
            let left_part = (if o_r > 0.0 { w } else { s.right }, s.left);
            for (k, (wr, wl)) in [(s.edge + 1, right_part), (s.edge + 2, left_part)] {
                let n = self.neighbours[s.triangle as usize][k % 3];
                if n == NONE || orient(p, self.at(wr), self.at(wl)) <= 0.0 {
                    continue;
                }
                let edge = (self.corner(s.triangle, k), self.corner(s.triangle, k + 1));
                if reach.beyond(p, self.at(edge.0), self.at(edge.1)) {
                    continue;
                }
                let j = self.edge_back(n, s.triangle);
                stack.push(Step { triangle: n, edge: j, right: wr, left: wl });
            }
        }
    }

    /// Whether the segment from `p` (in the triangles `starts`) to `q` stays in the layer: a walk along the
    /// segment through the edges it crosses. Where it passes exactly through a vertex, the walk starts again
    /// from that vertex's triangles, so a segment grazing a corner or running along a wall is seen, and one
    /// leaving through a convex corner is not.
    pub(super) fn sees(&self, p: [f64; 2], starts: &[u32], q: [f64; 2]) -> bool {
        let (mut p, mut starts) = (p, starts.to_vec());
        // Every restart moves to a vertex strictly nearer q, so there are at most as many as vertices.
        for _ in 0..=self.points.len() {
            if starts.iter().any(|&t| self.contains(t, q)) {
                return true;
            }
            let span = dist(p, q);
            let ahead = |v: [f64; 2]| {
                orient(p, q, v) == 0.0
                    && (v[0] - p[0]) * (q[0] - p[0]) + (v[1] - p[1]) * (q[1] - p[1]) > 0.0
                    && dist(p, v) < span
            };
            let mut exit = None;
            let mut through = None;
            for &t in &starts {
                for k in 0..3 {
                    let (a, b) = (self.corner(t, k), self.corner(t, k + 1));
                    let (pa, pb) = (self.at(a), self.at(b));
                    if ahead(pa) {
                        through = Some(a);
                    }
                    if orient(p, pa, pb) > 0.0 && orient(p, pa, q) > 0.0 && orient(p, q, pb) > 0.0 {
                        exit = Some((t, k));
                    }
                }
            }
            if let Some((t, k)) = exit {
                match self.walk(p, q, t, k) {
                    Walk::Reached => return true,
                    Walk::Blocked => return false,
                    Walk::Through(w) => through = Some(w),
                }
            }
            let Some(w) = through else { return false };
            p = self.at(w);
            starts.clone_from(&self.fans[w as usize]);
        }
        false
    }

    /// Walks from triangle `t` through its edge `k` along the ray p → q.
    fn walk(&self, p: [f64; 2], q: [f64; 2], t: u32, k: usize) -> Walk {
        let (mut from, mut edge) = (t, k);
        loop {
            let n = self.neighbours[from as usize][edge];
            if n == NONE {
                return Walk::Blocked;
            }
            if self.contains(n, q) {
                return Walk::Reached;
            }
            let j = self.edge_back(n, from);
            let w = self.corner(n, j + 2);
            let o = orient(p, q, self.at(w));
            if o == 0.0 {
                return Walk::Through(w);
            }
            // Edge j + 1 runs from the right end of the entry edge to w, edge j + 2 from w to its left end.
            edge = if o > 0.0 { (j + 1) % 3 } else { (j + 2) % 3 };
            from = n;
        }
    }

    /// Whether triangle `t` contains `p`, boundary included with [`SLACK_M`] of slack: a point on the mesh's
    /// boundary in double precision (a stair's foot on a wall) may lie just outside the single-precision
    /// triangles.
    pub(super) fn contains(&self, t: u32, p: [f64; 2]) -> bool {
        let tri = self.triangles[t as usize];
        let (a, b, c) = (self.at(tri[0]), self.at(tri[1]), self.at(tri[2]));
        let inside = |u: [f64; 2], v: [f64; 2]| orient(u, v, p) >= -SLACK_M * dist(u, v);
        inside(a, b) && inside(b, c) && inside(c, a)
    }
}
