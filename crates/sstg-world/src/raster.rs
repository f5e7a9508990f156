//! A z-buffer rasteriser over the scene's boxes: how views are rendered.
//!
//! Every part of the world is an axis-aligned box, so what a pixel sees is the nearest of at most three
//! camera-facing rectangles per box. Each rectangle is clipped to the near plane and projected onto the plane
//! of ray slopes (optical x/z, y/z), where the rays of the pixel centres lie on a grid ([`Lens`]). For each row
//! of rays the polygon covers, its edges give the exact interval of covered ray slopes, hence the columns; along
//! it the inverse depth of a plane is affine in the ray's x slope (`1/z = α + β·rx`), so each covered pixel costs
//! one multiply-add and a comparison against the inverse-depth buffer, with no division. Depth is the reciprocal
//! taken once per pixel at the end; it agrees with the ray caster's to floating point, and ids differ from it
//! only where two faces tie at a shared edge (`tests/render.rs` compares the two on whole surveys).
//!
//! Boxes are culled against the view frustum (bounding spheres) before their faces are set up. A camera inside a
//! box sees that box at depth 0 everywhere, as a solid ray cast does.

use sstg_core::camera::CameraModel;
use sstg_core::frames::Pose;

use crate::house::Material;
use crate::render::{MAX_RANGE_M, View};
use crate::scene::Scene;

/// Faces nearer than this (metres of optical z) are clipped away.
const NEAR_M: f64 = 1e-4;

/// No face at a pixel (every other value indexes the view's [`Slot`]s).
const EMPTY: u32 = u32::MAX;

/// The pixel rays of a camera, computed once and shared by every view it renders (a survey renders thousands).
#[derive(Debug, Clone)]
pub struct Lens {
    width: usize,
    height: usize,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    /// Optical-frame ray x of each column, y of each row (the ray of pixel (x, y) is `(rx[x], ry[y], 1)`).
    rx: Vec<f64>,
    ry: Vec<f64>,
    /// `rx²`, per column.
    rx2: Vec<f64>,
    /// `1 / |(rx, ry, 1)|`, per pixel, row-major.
    inv_norm: Vec<f64>,
}

impl Lens {
    /// The rays of `camera`: the same rays the ray caster casts ([`CameraModel::ray`] through each pixel centre).
    pub fn new(camera: &CameraModel) -> Self {
        let rx: Vec<f64> = (0..camera.width)
            .map(|x| {
                let (u, v) = camera.pixel_to_normalized(f64::from(x), 0.0);
                camera.ray(u, v).x
            })
            .collect();
        let ry: Vec<f64> = (0..camera.height)
            .map(|y| {
                let (u, v) = camera.pixel_to_normalized(0.0, f64::from(y));
                camera.ray(u, v).y
            })
            .collect();
        let rx2: Vec<f64> = rx.iter().map(|x| x * x).collect();
        let inv_norm = ry.iter().flat_map(|y| rx2.iter().map(move |x2| 1.0 / (x2 + y * y + 1.0).sqrt())).collect();
        Self {
            width: camera.width as usize,
            height: camera.height as usize,
            fx: camera.fx,
            fy: camera.fy,
            cx: camera.cx,
            cy: camera.cy,
            rx,
            ry,
            rx2,
            inv_norm,
        }
    }

    /// The optical-frame ray of pixel (`x`, `y`), z = 1.
    pub(crate) fn ray(&self, x: usize, y: usize) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(self.rx[x], self.ry[y], 1.0)
    }

    /// The first index of the increasing `slopes` at or after `s` (`slopes.len()` if none), starting from the
    /// pinhole guess `c + f·s`.
    fn first_at_or_after(slopes: &[f64], s: f64, c: f64, f: f64) -> usize {
        let n = slopes.len();
        // The guess need not be exact (the steps below settle it); `as` saturates and takes NaN to 0.
        let mut i = ((c + f * s) as usize).min(n);
        while i > 0 && slopes[i - 1] >= s {
            i -= 1;
        }
        while i < n && slopes[i] < s {
            i += 1;
        }
        i
    }

    /// The index range of the increasing `slopes` within `[lo, hi]` (empty when none are).
    fn within(slopes: &[f64], lo: f64, hi: f64, c: f64, f: f64) -> std::ops::Range<usize> {
        let start = Self::first_at_or_after(slopes, lo, c, f);
        let mut end = Self::first_at_or_after(slopes, hi, c, f);
        if end < slopes.len() && slopes[end] == hi {
            end += 1;
        }
        start..end.max(start)
    }
}

/// The camera of one view: its centre and the map-frame images of the optical axes.
struct Eye<'a> {
    lens: &'a Lens,
    o: [f64; 3],
    /// Columns of map ← optical: `axes[0]` = x (right), `axes[1]` = y (down), `axes[2]` = z (forward).
    axes: [[f64; 3]; 3],
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl<'a> Eye<'a> {
    fn new(lens: &'a Lens, map_from_camera: &Pose) -> Self {
        let r = map_from_camera.rotation.to_rotation_matrix();
        let m = r.matrix();
        let axes = std::array::from_fn(|j| [m[(0, j)], m[(1, j)], m[(2, j)]]);
        let t = map_from_camera.translation.vector;
        Self { lens, o: [t.x, t.y, t.z], axes }
    }

    /// A map point in the optical frame.
    fn to_optical(&self, p: &[f64; 3]) -> [f64; 3] {
        let d = [p[0] - self.o[0], p[1] - self.o[1], p[2] - self.o[2]];
        [dot(&self.axes[0], &d), dot(&self.axes[1], &d), dot(&self.axes[2], &d)]
    }

    /// Whether a sphere lies wholly outside the view (behind, beyond the range, or beside the frustum).
    fn culls(&self, centre: &[f64; 3], radius: f64) -> bool {
        let [x, y, z] = self.to_optical(centre);
        if z + radius < NEAR_M || (x * x + y * y + z * z).sqrt() - radius > MAX_RANGE_M {
            return true;
        }
        let outside = |s: f64, lo: f64, hi: f64| {
            // The frustum's side planes s = lo·z and s = hi·z, as signed distances.
            (s - hi * z) / hi.hypot(1.0) > radius || (lo * z - s) / lo.hypot(1.0) > radius
        };
        let l = self.lens;
        outside(x, l.rx[0], l.rx[l.rx.len() - 1]) || outside(y, l.ry[0], l.ry[l.ry.len() - 1])
    }
}

/// A convex polygon of at most eight vertices (a rectangle clipped by one plane has at most five).
struct Poly {
    v: [[f64; 3]; 8],
    n: usize,
}

impl Poly {
    /// The part of `ring` with optical z ≥ [`NEAR_M`] (Sutherland–Hodgman against one plane).
    fn clip_near(ring: &[[f64; 3]; 4]) -> Self {
        let mut out = Self { v: [[0.0; 3]; 8], n: 0 };
        for i in 0..4 {
            let (p, q) = (ring[i], ring[(i + 1) % 4]);
            let (pin, qin) = (p[2] >= NEAR_M, q[2] >= NEAR_M);
            if pin {
                out.push(p);
            }
            if pin != qin {
                let s = (NEAR_M - p[2]) / (q[2] - p[2]);
                out.push([p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1]), NEAR_M]);
            }
        }
        out
    }

    fn push(&mut self, p: [f64; 3]) {
        self.v[self.n] = p;
        self.n += 1;
    }
}

/// The z-buffer of one view: inverse z-depth (0 = nothing) and the face slot of each pixel.
struct Buffers {
    inv_z: Vec<f64>,
    face: Vec<u32>,
}

/// Renders the view of `camera` at `map_from_camera` (ROS optical frame) by rasterising the scene's boxes.
pub fn rasterise(scene: &Scene, camera: &CameraModel, map_from_camera: &Pose) -> View {
    rasterise_with(scene, &Lens::new(camera), map_from_camera)
}

/// [`rasterise`] with the camera's rays already computed.
pub fn rasterise_with(scene: &Scene, lens: &Lens, map_from_camera: &Pose) -> View {
    let eye = Eye::new(lens, map_from_camera);
    let n = lens.width * lens.height;
    let mut buf = Buffers { inv_z: vec![0.0; n], face: vec![EMPTY; n] };
    // The light, from above and behind the camera, in the map frame; a face's shade depends on its axis only.
    let light: [f64; 3] = std::array::from_fn(|a| -0.6 * eye.axes[1][a] - 0.8 * eye.axes[2][a]);
    let norm = dot(&light, &light).sqrt();
    let shades: [f64; 3] = std::array::from_fn(|a| 0.55 + 0.45 * (light[a] / norm).abs());
    let shaded = |colour: [u8; 3], s: f64| colour.map(|c| (f64::from(c) * s).round().min(255.0) as u8);
    let mut slots: Vec<Slot> = Vec::new();
    let mut inside = None;
    for i in 0..scene.part_count() {
        let part = scene.part(i);
        let [lo, hi] = part.aabb;
        if (0..3).all(|a| lo[a] <= eye.o[a] && eye.o[a] <= hi[a]) {
            inside.get_or_insert(i);
            continue;
        }
        let centre = std::array::from_fn(|a| 0.5 * (lo[a] + hi[a]));
        let radius = 0.5 * ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2)).sqrt();
        if eye.culls(&centre, radius) {
            continue;
        }
        for a in 0..3 {
            for side in 0..2 {
                let plane = if side == 1 { hi[a] } else { lo[a] };
                let facing = if side == 1 { eye.o[a] > plane } else { eye.o[a] < plane };
                if facing {
                    let slot = slots.len() as u32;
                    slots.push(Slot {
                        object_id: part.object_id as i32,
                        material: part.material,
                        rgb: shaded(part.colour, shades[a]),
                        c: [eye.axes[0][a], eye.axes[1][a], eye.axes[2][a]],
                    });
                    Face { a, plane, lo, hi, slot }.draw(&eye, &mut buf);
                }
            }
        }
    }
    if let Some(i) = inside {
        let part = scene.part(i);
        buf.inv_z.fill(f64::INFINITY);
        buf.face.fill(slots.len() as u32);
        slots.push(Slot {
            object_id: part.object_id as i32,
            material: part.material,
            rgb: shaded(part.colour, 0.55),
            c: [0.0; 3],
        });
    }
    shade(&eye, &buf, &slots)
}

/// One camera-facing rectangle of a box: the plane `x[a] = plane`, bounded by the box on the other two axes.
struct Face {
    a: usize,
    plane: f64,
    lo: [f64; 3],
    hi: [f64; 3],
    /// The face's index in the view's [`Slot`]s.
    slot: u32,
}

/// What shading needs of a drawn face: its part's id, material and shaded colour, and the map-frame axis of its
/// normal as the coefficients of the ray's component along it (`c·(rx, ry, 1)`); all-zero inside a box.
#[derive(Debug, Clone, Copy)]
struct Slot {
    object_id: i32,
    material: Material,
    rgb: [u8; 3],
    c: [f64; 3],
}

impl Face {
    fn draw(&self, eye: &Eye<'_>, buf: &mut Buffers) {
        let (a, b, e) = (self.a, (self.a + 1) % 3, (self.a + 2) % 3);
        let corner = |sb: usize, se: usize| {
            let mut p = [0.0; 3];
            p[a] = self.plane;
            p[b] = if sb == 0 { self.lo[b] } else { self.hi[b] };
            p[e] = if se == 0 { self.lo[e] } else { self.hi[e] };
            eye.to_optical(&p)
        };
        let poly = Poly::clip_near(&[corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)]);
        if poly.n < 3 {
            return;
        }
        // The polygon on the plane of ray slopes, and its edges as x = x0 + (y − y0)·dxdy over [ylo, yhi].
        let mut q = [[0.0f64; 2]; 8];
        let (mut smin, mut smax) = (f64::INFINITY, f64::NEG_INFINITY);
        for (k, v) in poly.v[..poly.n].iter().enumerate() {
            q[k] = [v[0] / v[2], v[1] / v[2]];
            smin = smin.min(q[k][1]);
            smax = smax.max(q[k][1]);
        }
        let mut edges = [Edge::default(); 8];
        for k in 0..poly.n {
            let (p, r) = (q[k], q[(k + 1) % poly.n]);
            let (lo, hi) = if p[1] <= r[1] { (p, r) } else { (r, p) };
            let dxdy = if hi[1] > lo[1] { (hi[0] - lo[0]) / (hi[1] - lo[1]) } else { 0.0 };
            edges[k] = Edge { ylo: lo[1], yhi: hi[1], x0: lo[0], y0: lo[1], dxdy, x1: hi[0] };
        }
        let edges = &edges[..poly.n];
        let lens = eye.lens;
        let rows = Lens::within(&lens.ry, smin, smax, lens.cy, lens.fy);
        // Inverse depth of the plane along the ray (rx, ry, 1): (A0·rx + A1·ry + A2) / (plane − o[a]).
        let k = 1.0 / (self.plane - eye.o[a]);
        let (a0, a1, a2) = (eye.axes[0][a] * k, eye.axes[1][a] * k, eye.axes[2][a] * k);
        let range2 = MAX_RANGE_M * MAX_RANGE_M;
        let w = lens.width;
        for y in rows {
            let ry = lens.ry[y];
            let Some((sl, sr)) = row_span(edges, ry) else { continue };
            let cols = Lens::within(&lens.rx, sl, sr, lens.cx, lens.fx);
            let base = a1 * ry + a2;
            let rr = ry * ry + 1.0;
            let row = y * w;
            let span = row + cols.start..row + cols.end;
            let held = buf.inv_z[span.clone()].iter_mut().zip(&mut buf.face[span]);
            for ((held_inv, held_face), (rx, rx2)) in held.zip(lens.rx[cols.clone()].iter().zip(&lens.rx2[cols])) {
                let inv = base + a0 * rx;
                // Nearer than what the pixel holds (inverse depth 0 = nothing; NaN fails), and within the range
                // along the ray: t²·|r|² ≤ R², with t = 1 / inv.
                if inv > *held_inv && rr + rx2 <= range2 * inv * inv {
                    *held_inv = inv;
                    *held_face = self.slot;
                }
            }
        }
    }
}

/// One edge of a projected polygon, from its lower end (`y0` = `ylo`) to its upper.
#[derive(Debug, Clone, Copy, Default)]
struct Edge {
    ylo: f64,
    yhi: f64,
    x0: f64,
    y0: f64,
    dxdy: f64,
    /// x at `yhi`.
    x1: f64,
}

/// The x extent of a convex polygon (its `edges`, ray slopes) on the line y = `s` (`None` when it misses it).
fn row_span(edges: &[Edge], s: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for e in edges {
        if s < e.ylo || s > e.yhi {
            continue;
        }
        // A horizontal edge on the line contributes both ends.
        let x = if e.yhi == e.ylo { e.x0 } else { e.x0 + (s - e.y0) * e.dxdy };
        lo = lo.min(x);
        hi = hi.max(x);
        if e.yhi == e.ylo {
            lo = lo.min(e.x1);
            hi = hi.max(e.x1);
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// The view from the z-buffer: depth, flat colour with the ray caster's Lambertian shading, ids, materials and
/// incidence, exactly as [`crate::render::render_raycast`] forms them from a hit.
fn shade(eye: &Eye<'_>, buf: &Buffers, slots: &[Slot]) -> View {
    let lens = eye.lens;
    let (w, h) = (lens.width, lens.height);
    let n = w * h;
    let mut view = View {
        width: w as u32,
        height: h as u32,
        depth_m: vec![f32::NAN; n],
        rgb: vec![0; 3 * n],
        semantic: vec![0; n],
        material: vec![Material::Matte; n],
        cos_incidence: vec![1.0; n],
    };
    for (d, inv) in view.depth_m.iter_mut().zip(&buf.inv_z) {
        if *inv > 0.0 {
            *d = (1.0 / inv) as f32;
        }
    }
    for y in 0..h {
        let ry = lens.ry[y];
        let row = y * w..(y + 1) * w;
        let pixels = buf.face[row.clone()].iter().zip(&lens.rx).zip(&lens.inv_norm[row.clone()]);
        let out = view.semantic[row.clone()]
            .iter_mut()
            .zip(&mut view.material[row.clone()])
            .zip(&mut view.cos_incidence[row.clone()])
            .zip(view.rgb[3 * row.start..3 * row.end].chunks_exact_mut(3));
        for (((&code, rx), inv_norm), (((semantic, material), cos), rgb)) in pixels.zip(out) {
            let Some(slot) = slots.get(code as usize) else { continue };
            *semantic = slot.object_id;
            *material = slot.material;
            *cos = ((slot.c[0] * rx + slot.c[1] * ry + slot.c[2]).abs() * inv_norm) as f32;
            rgb.copy_from_slice(&slot.rgb);
        }
    }
    view
}
