//! A z-buffer rasteriser over the scene's boxes: how views are rendered.
//!
//! Every part of the world is an axis-aligned box, so what a pixel sees is the nearest of at most three
//! camera-facing rectangles per box. Each rectangle is clipped to the near plane and projected; the rows of its
//! projection, each widened to the pixel band it touches, bound the pixels it can cover. Each of those pixels is
//! then tested exactly, as a ray cast would be: the ray through the pixel centre meets the face's plane at z-depth
//! `t` (the ray is scaled so its optical z is 1), inside the rectangle, nearer than what the pixel holds and within
//! [`MAX_RANGE_M`] along the ray. So depth is the ray caster's to floating point, and ids differ from it only
//! where two faces tie at a shared edge (`tests/render.rs` compares the two on whole surveys).
//!
//! Boxes are culled against the view frustum (bounding spheres) before their faces are set up. A camera inside a
//! box sees that box at depth 0 everywhere, as a solid ray cast does.

use nalgebra::Vector3;
use sstg_core::camera::CameraModel;
use sstg_core::frames::Pose;

use crate::house::Material;
use crate::render::{MAX_RANGE_M, View};
use crate::scene::Scene;

/// Faces nearer than this (metres of optical z) are clipped away for the spans; the exact per-pixel test decides.
const NEAR_M: f64 = 1e-4;

/// No face at a pixel.
const EMPTY: u32 = u32::MAX;

/// The camera of one view: its centre, the map-frame images of the optical axes, and the pixel rays.
struct Eye {
    o: [f64; 3],
    /// Columns of map ← optical: `axes[0]` = x (right), `axes[1]` = y (down), `axes[2]` = z (forward).
    axes: [[f64; 3]; 3],
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    /// Optical-frame ray x of each column, y of each row (the ray is `(rx, ry, 1)`).
    rx: Vec<f64>,
    ry: Vec<f64>,
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl Eye {
    fn new(camera: &CameraModel, map_from_camera: &Pose) -> Self {
        let r = map_from_camera.rotation.to_rotation_matrix();
        let m = r.matrix();
        let axes = std::array::from_fn(|j| [m[(0, j)], m[(1, j)], m[(2, j)]]);
        let t = map_from_camera.translation.vector;
        // The same rays the ray caster casts: CameraModel::ray through each pixel centre.
        let rx = (0..camera.width)
            .map(|x| {
                let (u, v) = camera.pixel_to_normalized(f64::from(x), 0.0);
                camera.ray(u, v).x
            })
            .collect();
        let ry = (0..camera.height)
            .map(|y| {
                let (u, v) = camera.pixel_to_normalized(0.0, f64::from(y));
                camera.ray(u, v).y
            })
            .collect();
        Self { o: [t.x, t.y, t.z], axes, fx: camera.fx, fy: camera.fy, cx: camera.cx, cy: camera.cy, rx, ry }
    }

    /// A map point in the optical frame.
    fn to_optical(&self, p: &[f64; 3]) -> [f64; 3] {
        let d = [p[0] - self.o[0], p[1] - self.o[1], p[2] - self.o[2]];
        [dot(&self.axes[0], &d), dot(&self.axes[1], &d), dot(&self.axes[2], &d)]
    }

    /// The map-frame direction through row `y`'s centre at column ray x = 0: add `rx · axes[0]` for a pixel.
    fn row_base(&self, y: usize) -> [f64; 3] {
        let (a, b) = (&self.axes[1], &self.axes[2]);
        let ry = self.ry[y];
        [ry * a[0] + b[0], ry * a[1] + b[1], ry * a[2] + b[2]]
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
        let (x_lo, x_hi) = (self.rx[0], self.rx[self.rx.len() - 1]);
        let (y_lo, y_hi) = (self.ry[0], self.ry[self.ry.len() - 1]);
        outside(x, x_lo, x_hi) || outside(y, y_lo, y_hi)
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

/// Renders the view of `camera` at `map_from_camera` (ROS optical frame) by rasterising the scene's boxes.
pub fn rasterise(scene: &Scene, camera: &CameraModel, map_from_camera: &Pose) -> View {
    let eye = Eye::new(camera, map_from_camera);
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut zbuf = vec![f64::INFINITY; w * h];
    let mut face = vec![EMPTY; w * h];
    let rows: Vec<[f64; 3]> = (0..h).map(|y| eye.row_base(y)).collect();
    let mut inside = None;
    for i in 0..scene.part_count() {
        let [lo, hi] = scene.part(i).aabb;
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
                    let f = Face { a, plane, lo, hi, id: (i * 6 + a * 2 + side) as u32 };
                    f.draw(&eye, &rows, &mut zbuf, &mut face, w, h);
                }
            }
        }
    }
    if let Some(i) = inside {
        zbuf.fill(0.0);
        face.fill((i * 6) as u32 | INSIDE);
    }
    shade(scene, &eye, camera, &rows, &zbuf, &face)
}

/// Marks the face code of a camera inside a box (no normal; the ray caster's solid hit at 0).
const INSIDE: u32 = 1 << 31;

/// One camera-facing rectangle of a box: the plane `x[a] = plane`, bounded by the box on the other two axes.
struct Face {
    a: usize,
    plane: f64,
    lo: [f64; 3],
    hi: [f64; 3],
    id: u32,
}

impl Face {
    fn draw(&self, eye: &Eye, rows: &[[f64; 3]], zbuf: &mut [f64], face: &mut [u32], w: usize, h: usize) {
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
        let mut px = [[0.0f64; 2]; 8];
        let (mut ymin, mut ymax) = (f64::INFINITY, f64::NEG_INFINITY);
        for (k, v) in poly.v[..poly.n].iter().enumerate() {
            px[k] = [eye.cx + eye.fx * v[0] / v[2], eye.cy + eye.fy * v[1] / v[2]];
            ymin = ymin.min(px[k][1]);
            ymax = ymax.max(px[k][1]);
        }
        let px = &px[..poly.n];
        // Row y's band is [y − ½, y + ½]; a row whose band meets [ymin, ymax] may hold covered pixel centres.
        let y0 = (ymin - 0.5).ceil().max(0.0);
        let y1 = (ymax + 0.5).floor().min(h as f64 - 1.0);
        if y0.is_nan() || y1.is_nan() || y0 > y1 {
            return;
        }
        let range2 = MAX_RANGE_M * MAX_RANGE_M;
        let ax0 = &eye.axes[0];
        for (y, base) in rows.iter().enumerate().take(y1 as usize + 1).skip(y0 as usize) {
            let Some((xl, xr)) = band_span(px, y as f64 - 0.5, y as f64 + 0.5) else { continue };
            let x0 = xl.floor().max(0.0);
            let x1 = xr.ceil().min(w as f64 - 1.0);
            if x0.is_nan() || x1.is_nan() || x0 > x1 {
                continue;
            }
            let row = y * w;
            for x in x0 as usize..=x1 as usize {
                let rx = eye.rx[x];
                let d = [base[0] + rx * ax0[0], base[1] + rx * ax0[1], base[2] + rx * ax0[2]];
                let t = (self.plane - eye.o[a]) / d[a];
                let i = row + x;
                // NaN (a ray along the plane) fails every comparison and is skipped.
                if !(t > 0.0 && t < zbuf[i]) {
                    continue;
                }
                let (pb, pe) = (eye.o[b] + t * d[b], eye.o[e] + t * d[e]);
                if pb < self.lo[b] || pb > self.hi[b] || pe < self.lo[e] || pe > self.hi[e] {
                    continue;
                }
                if t * t * dot(&d, &d) > range2 {
                    continue;
                }
                zbuf[i] = t;
                face[i] = self.id;
            }
        }
    }
}

/// The x extent of the polygon `px` (pixel coordinates, convex) within the horizontal band `[yl, yh]`.
fn band_span(px: &[[f64; 2]], yl: f64, yh: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut take = |x: f64| {
        lo = lo.min(x);
        hi = hi.max(x);
    };
    for (k, p) in px.iter().enumerate() {
        if (yl..=yh).contains(&p[1]) {
            take(p[0]);
        }
        let q = px[(k + 1) % px.len()];
        for line in [yl, yh] {
            if (p[1] < line) != (q[1] < line) {
                take(p[0] + (line - p[1]) / (q[1] - p[1]) * (q[0] - p[0]));
            }
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// The view from the z-buffer: depth, flat colour with the ray caster's Lambertian shading, ids, materials and
/// incidence, exactly as [`crate::render::render_raycast`] forms them from a hit.
fn shade(scene: &Scene, eye: &Eye, camera: &CameraModel, rows: &[[f64; 3]], zbuf: &[f64], face: &[u32]) -> View {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let forward = Vector3::from(eye.axes[2]);
    let light = (-Vector3::from(eye.axes[1]) * 0.6 - forward * 0.8).normalize();
    let mut view = View::with_capacity(camera);
    for (y, base) in rows.iter().enumerate().take(h) {
        for x in 0..w {
            let i = y * w + x;
            let code = face[i];
            if code == EMPTY {
                view.depth_m.push(f32::NAN);
                view.rgb.extend([0, 0, 0]);
                view.semantic.push(0);
                view.material.push(Material::Matte);
                view.cos_incidence.push(1.0);
                continue;
            }
            let part = scene.part(((code & !INSIDE) / 6) as usize);
            // The unit normal's one non-zero component, and that component of the unit ray.
            let (normal_light, cos) = if code & INSIDE != 0 {
                (0.0, 0.0)
            } else {
                let a = ((code % 6) / 2) as usize;
                let rx = eye.rx[x];
                let ax0 = &eye.axes[0];
                let d = [base[0] + rx * ax0[0], base[1] + rx * ax0[1], base[2] + rx * ax0[2]];
                (light[a].abs(), d[a].abs() / dot(&d, &d).sqrt())
            };
            view.depth_m.push(zbuf[i] as f32);
            let s = 0.55 + 0.45 * normal_light;
            view.rgb.extend(part.colour.map(|c| (f64::from(c) * s).round().min(255.0) as u8));
            view.semantic.push(part.object_id as i32);
            view.material.push(part.material);
            view.cos_incidence.push(cos as f32);
        }
    }
    view
}
