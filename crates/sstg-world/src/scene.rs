//! The house as boxes: every wall, slab, step and furniture part one axis-aligned box, under a bounding volume
//! hierarchy, so one ray cast returns the part hit, hence its object id and material.
//!
//! The boxes are the f32 centre ± f32 half extents the first (parry3d) ray caster held, widened to f64, so the
//! rasteriser and the ray caster see the same surfaces; the slab tests run in f64. This replaced parry3d, whose
//! compile (about 50 s on the newcomer's 2-core build, on its critical path) bought nothing a box scene needs.

use nalgebra::{Point3, Vector3};

use crate::house::{Aabb, House, Material, StructureKind, feature_id};

/// What a ray hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray, metres.
    pub distance_m: f64,
    /// Object id (≥ 1) for furniture, 0 for structure, a wall feature's [`feature_id`] (as `u32`) for a window,
    /// mirror or picture.
    pub object_id: u32,
    /// Surface colour before shading.
    pub colour: [u8; 3],
    /// Surface normal (unit).
    pub normal: Vector3<f64>,
    /// The surface's material.
    pub material: Material,
}

#[derive(Debug, Clone, Copy)]
struct PartInfo {
    object_id: u32,
    colour: [u8; 3],
    material: Material,
}

/// The ray-castable scene of a house.
pub struct Scene {
    bvh: Bvh,
    parts: Vec<PartInfo>,
    /// Every part's box as the ray caster sees it (its f32 centre ± f32 half extents), for the rasteriser.
    boxes: Vec<[[f64; 3]; 2]>,
}

/// A part's box as the scene holds it: an f32 centre and f32 half extents (what the first ray caster, parry3d,
/// held; kept so captures did not change with the ray caster).
fn as_cast(a: &Aabb) -> [[f64; 3]; 2] {
    let (c, h) = (a.centre(), a.half());
    let lo = std::array::from_fn(|i| f64::from(c[i] as f32) - f64::from(h[i] as f32));
    let hi = std::array::from_fn(|i| f64::from(c[i] as f32) + f64::from(h[i] as f32));
    [lo, hi]
}

/// What the rasteriser needs of one part.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PartView {
    /// Its box, `[min, max]`.
    pub aabb: [[f64; 3]; 2],
    /// Object id (0 for structure).
    pub object_id: u32,
    /// Colour before shading.
    pub colour: [u8; 3],
    /// Material.
    pub material: Material,
}

impl std::fmt::Debug for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene").field("parts", &self.parts.len()).finish_non_exhaustive()
    }
}

impl Scene {
    /// Builds the boxes and their hierarchy.
    pub fn new(house: &House) -> Self {
        let mut parts = Vec::new();
        let mut boxes = Vec::new();
        for (i, s) in house.structure.iter().enumerate() {
            boxes.push(as_cast(&s.aabb));
            let (colour, material) = match s.kind {
                StructureKind::Floor => ([176, 150, 118], Material::Matte),
                StructureKind::Ceiling => ([235, 235, 230], Material::Matte),
                StructureKind::Wall => ([214, 208, 196], Material::Matte),
                StructureKind::Step => ([150, 120, 90], Material::Matte),
                StructureKind::Window => ([168, 200, 226], Material::Glass),
                StructureKind::Mirror => ([205, 212, 216], Material::Mirror),
                StructureKind::Picture => ([122, 84, 60], Material::Matte),
            };
            // A wall feature's id is negative in the semantic image (`feature_id`); `as` keeps the bits.
            let object_id = if s.kind.is_feature() { feature_id(i) as u32 } else { 0 };
            parts.push(PartInfo { object_id, colour, material });
        }
        for o in &house.objects {
            for p in o.solid_parts() {
                boxes.push(as_cast(&p.aabb));
                parts.push(PartInfo { object_id: o.id, colour: p.colour, material: p.material });
            }
        }
        Self { bvh: Bvh::new(&boxes), parts, boxes }
    }

    /// Part `i` for the rasteriser.
    pub(crate) fn part(&self, i: usize) -> PartView {
        let info = self.parts[i];
        PartView { aabb: self.boxes[i], object_id: info.object_id, colour: info.colour, material: info.material }
    }

    /// Number of parts (rays are cast against all of them through the hierarchy).
    pub fn part_count(&self) -> usize {
        self.parts.len()
    }

    /// The first surface along `dir` (unit) from `origin` within `max_m`. A ray that starts inside a part hits
    /// it at distance 0 with a zero normal (the part is solid). Of parts hit at the same distance, the first
    /// listed wins.
    pub fn cast(&self, origin: &Point3<f64>, dir: &Vector3<f64>, max_m: f64) -> Option<Hit> {
        let ray = RayIn::new(origin, dir);
        let (part, t, axis) = self.bvh.first_hit(&self.boxes, &ray, max_m)?;
        let info = self.parts.get(part)?;
        let mut normal = Vector3::zeros();
        if let Some(a) = axis {
            normal[a] = -dir[a].signum();
        }
        Some(Hit { distance_m: t, object_id: info.object_id, colour: info.colour, normal, material: info.material })
    }
}

/// A ray set up for slab tests: its origin, direction and the direction's reciprocals.
struct RayIn {
    o: [f64; 3],
    d: [f64; 3],
    inv: [f64; 3],
}

impl RayIn {
    fn new(origin: &Point3<f64>, dir: &Vector3<f64>) -> Self {
        let d = [dir.x, dir.y, dir.z];
        Self { o: [origin.x, origin.y, origin.z], d, inv: d.map(|c| 1.0 / c) }
    }

    /// Where the ray enters and leaves `[lo, hi]` (entry clamped to 0 when the origin is inside), and the axis
    /// of the entry face (`None` when the origin is inside); `None` when it misses within `[0, max]`.
    #[allow(clippy::needless_range_loop)] // one axis of four arrays at a time
    fn slab(&self, b: &[[f64; 3]; 2], max: f64) -> Option<(f64, Option<usize>)> {
        let (mut near, mut far, mut axis) = (f64::NEG_INFINITY, f64::INFINITY, None);
        for i in 0..3 {
            if self.d[i] == 0.0 {
                // Parallel to this pair of faces: inside the slab or never.
                if self.o[i] < b[0][i] || self.o[i] > b[1][i] {
                    return None;
                }
                continue;
            }
            let (mut t0, mut t1) = ((b[0][i] - self.o[i]) * self.inv[i], (b[1][i] - self.o[i]) * self.inv[i]);
            if t0 > t1 {
                std::mem::swap(&mut t0, &mut t1);
            }
            if t0 > near {
                near = t0;
                axis = Some(i);
            }
            far = far.min(t1);
        }
        if near > far || far < 0.0 || near > max {
            return None;
        }
        if near < 0.0 { Some((0.0, None)) } else { Some((near, axis)) }
    }
}

/// A node of the hierarchy: its bounds, and either its two children (`count == 0`: `first` and `first + 1`) or a
/// run of `count` parts from `first` in [`Bvh::order`].
#[derive(Debug, Clone, Copy)]
struct Node {
    bounds: [[f64; 3]; 2],
    first: u32,
    count: u32,
}

/// A bounding volume hierarchy over boxes: median splits on the longest axis of the centres, up to
/// [`Bvh::LEAF`] boxes a leaf. Built in a fixed order, so the same boxes give the same tree.
#[derive(Debug, Clone, Default)]
struct Bvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
}

impl Bvh {
    const LEAF: usize = 4;

    fn new(boxes: &[[[f64; 3]; 2]]) -> Self {
        let mut bvh = Self { nodes: Vec::new(), order: (0..boxes.len() as u32).collect() };
        if !boxes.is_empty() {
            bvh.nodes.push(Node { bounds: [[0.0; 3]; 2], first: 0, count: 0 });
            bvh.build(boxes, 0, 0, boxes.len());
        }
        bvh
    }

    /// Fills node `at` with the boxes `order[lo..hi]`.
    fn build(&mut self, boxes: &[[[f64; 3]; 2]], at: usize, lo: usize, hi: usize) {
        let mut bounds = [[f64::INFINITY; 3], [f64::NEG_INFINITY; 3]];
        let (mut clo, mut chi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for &i in &self.order[lo..hi] {
            let b = &boxes[i as usize];
            for a in 0..3 {
                bounds[0][a] = bounds[0][a].min(b[0][a]);
                bounds[1][a] = bounds[1][a].max(b[1][a]);
                let c = 0.5 * (b[0][a] + b[1][a]);
                clo[a] = clo[a].min(c);
                chi[a] = chi[a].max(c);
            }
        }
        if hi - lo <= Self::LEAF {
            self.nodes[at] = Node { bounds, first: lo as u32, count: (hi - lo) as u32 };
            return;
        }
        let axis = (0..3).max_by(|&a, &b| (chi[a] - clo[a]).total_cmp(&(chi[b] - clo[b]))).unwrap_or(0);
        let centre = |i: u32| boxes[i as usize][0][axis] + boxes[i as usize][1][axis];
        let mid = lo + (hi - lo) / 2;
        self.order[lo..hi].select_nth_unstable_by(mid - lo, |&a, &b| centre(a).total_cmp(&centre(b)).then(a.cmp(&b)));
        let left = self.nodes.len();
        self.nodes.push(Node { bounds: [[0.0; 3]; 2], first: 0, count: 0 });
        self.nodes.push(Node { bounds: [[0.0; 3]; 2], first: 0, count: 0 });
        self.nodes[at] = Node { bounds, first: left as u32, count: 0 };
        self.build(boxes, left, lo, mid);
        self.build(boxes, left + 1, mid, hi);
    }

    /// The nearest box the ray hits within `max`: its index, distance and entry axis. Ties go to the lower index.
    fn first_hit(&self, boxes: &[[[f64; 3]; 2]], ray: &RayIn, max: f64) -> Option<(usize, f64, Option<usize>)> {
        let mut best: Option<(usize, f64, Option<usize>)> = None;
        let mut stack: Vec<u32> = Vec::with_capacity(64);
        if !self.nodes.is_empty() {
            stack.push(0);
        }
        while let Some(n) = stack.pop() {
            let node = self.nodes[n as usize];
            let limit = best.map_or(max, |b| b.1);
            if ray.slab(&node.bounds, limit).is_none() {
                continue;
            }
            if node.count == 0 {
                stack.push(node.first + 1);
                stack.push(node.first);
                continue;
            }
            for &i in &self.order[node.first as usize..(node.first + node.count) as usize] {
                let i = i as usize;
                let limit = best.map_or(max, |b| b.1);
                if let Some((t, axis)) = ray.slab(&boxes[i], limit) {
                    let better = match best {
                        None => true,
                        Some((j, bt, _)) => t < bt || (t == bt && i < j),
                    };
                    if better {
                        best = Some((i, t, axis));
                    }
                }
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// Every box of a random pile, against a brute force over all of them: same part, same distance.
    #[test]
    fn the_hierarchy_finds_what_a_brute_force_finds() {
        let mut rng = crate::rng::Rng::new(7, "bvh");
        let boxes: Vec<[[f64; 3]; 2]> = (0..300)
            .map(|_| {
                let c = [rng.range(-10.0, 10.0), rng.range(-10.0, 10.0), rng.range(0.0, 3.0)];
                let h = [rng.range(0.05, 1.5), rng.range(0.05, 1.5), rng.range(0.05, 0.8)];
                [std::array::from_fn(|i| c[i] - h[i]), std::array::from_fn(|i| c[i] + h[i])]
            })
            .collect();
        let bvh = Bvh::new(&boxes);
        let mut hits = 0;
        for _ in 0..4000 {
            let o = Point3::new(rng.range(-12.0, 12.0), rng.range(-12.0, 12.0), rng.range(-1.0, 4.0));
            let d = Vector3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-0.3, 0.3)).normalize();
            let ray = RayIn::new(&o, &d);
            let brute = boxes
                .iter()
                .enumerate()
                .filter_map(|(i, b)| ray.slab(b, 15.0).map(|(t, _)| (i, t)))
                .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
            let got = bvh.first_hit(&boxes, &ray, 15.0).map(|(i, t, _)| (i, t));
            assert_eq!(got, brute, "ray from {o:?} along {d:?}");
            hits += usize::from(got.is_some());
        }
        assert!(hits > 1000 && hits < 4000, "{hits} of 4000 rays hit: the test should see both");
    }

    /// A ray along an axis enters the face it meets, with that face's outward normal; one parallel to a face
    /// pair misses unless it starts between them; one that starts inside hits at 0.
    #[test]
    fn faces_normals_and_the_inside() {
        let boxes = vec![[[1.0, -1.0, -1.0], [2.0, 1.0, 1.0]]];
        let bvh = Bvh::new(&boxes);
        let east = RayIn::new(&Point3::origin(), &Vector3::x());
        assert_eq!(bvh.first_hit(&boxes, &east, 10.0), Some((0, 1.0, Some(0))));
        assert_eq!(bvh.first_hit(&boxes, &east, 0.5), None, "beyond the range");
        let above = RayIn::new(&Point3::new(0.0, 0.0, 1.5), &Vector3::x());
        assert_eq!(bvh.first_hit(&boxes, &above, 10.0), None);
        let inside = RayIn::new(&Point3::new(1.5, 0.0, 0.0), &Vector3::y());
        assert_eq!(bvh.first_hit(&boxes, &inside, 10.0), Some((0, 0.0, None)));
        assert!(Bvh::new(&[]).first_hit(&[], &east, 10.0).is_none());
    }
}
