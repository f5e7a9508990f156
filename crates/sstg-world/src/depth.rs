//! The depth camera: what an active-stereo RGB-D sensor (RealSense D435-class) does to the ideal z-depth the
//! ray caster returns (PERCEPTION.md §3).
//!
//! [`DepthModel::D435`] applies, in this order, to every pixel of a view:
//!
//! 1. **Dark surfaces** (material [`Material::Dark`], e.g. a black TV screen) return nothing, over the whole
//!    surface at once: real holes are contiguous, not speckles a 7×7 patch could see through. In a share
//!    `dark_return` of views a surface is lit or textured enough (a reflection, the picture on a screen) to
//!    return depth over all of it.
//!    **Glass** (material [`Material::Glass`], a window in an outer wall) returns nothing: the projector's
//!    pattern passes through it, and what is behind is outside, beyond the range. **Mirrors** need no step
//!    here: the renderer already gives a mirror pixel the depth of the mirror image ([`crate::render`]), which
//!    is what the camera measures, and noise and limits apply to it as to any surface.
//! 2. **Grazing surfaces** return nothing with probability `grazing_dropout · (1 − |cos θ|)^4`, θ the angle
//!    between the ray and the surface normal (no draw below 1e-9).
//! 3. **Occlusion band**: left of every depth step where a foreground surface begins (the reference imager sees
//!    background the other imager cannot), `f · b · (1/z_fg − 1/z_bg)` native pixels, scaled to the image's
//!    focal length and rounded stochastically, are invalid.
//! 4. **Flying pixels**: a pixel beside a depth step (> `edge_jump_m` to a 4-neighbour) takes, with probability
//!    `flying_pixels`, a value between the two sides.
//! 5. **Range noise**: `z + σ(z)·N(0, 1)` (ziggurat draws, [`PixelRng::normal`]) with `σ(z) = z² · σ_d / (f · b)` (disparity error σ_d in native pixels,
//!    focal length f in native pixels, baseline b).
//! 6. **Range limits**: below `min_range_m` or beyond `max_range_m` there is no depth.
//!
//! Quantisation to 1 mm happens where 16UC1 is written ([`crate::render::View::depth_16uc1`]). Invalid pixels
//! are NaN here and 0 in 16UC1. The draws come from one generator per view ([`PixelRng`]), seeded by the scene's
//! seed and the view's stamp, so a capture is byte-identical for the same world. [`DepthModel::Ideal`] leaves depth exact,
//! for tests that check geometry.

use serde::{Deserialize, Serialize};

use crate::house::Material;
use crate::render::View;
use crate::rng::{PixelRng, Rng};

/// The depth camera of a survey (`survey.depth_model`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DepthModel {
    /// A RealSense D435-like active-stereo camera ([`D435`]'s parameters).
    #[default]
    D435,
    /// Exact z-depth (every surface within 20 m returns).
    Ideal,
}

/// Parameters of an active-stereo depth camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoParams {
    /// Stereo baseline b, metres.
    pub baseline_m: f64,
    /// Focal length of the depth imager f, native pixels (640 px across ~80° ≈ 383 px).
    pub focal_px: f64,
    /// Subpixel disparity error σ_d, native pixels.
    pub subpixel_px: f64,
    /// Nearest valid depth, metres.
    pub min_range_m: f64,
    /// Farthest valid depth, metres.
    pub max_range_m: f64,
    /// Probability that a dark surface returns depth in one view (over all of it: holes are contiguous).
    pub dark_return: f64,
    /// Dropout at grazing incidence (scaled by (1 − |cos θ|)^4).
    pub grazing_dropout: f64,
    /// A depth step larger than this between 4-neighbours is an edge, metres.
    pub edge_jump_m: f64,
    /// Probability an edge pixel becomes a flying pixel.
    pub flying_pixels: f64,
}

/// The D435-like camera: b = 50 mm, f = 383 px (PERCEPTION.md §3), σ_d = 0.075 px, the middle of the published
/// 0.05–0.1 px (≈ 3.9 mm at 1 m, 1.6 cm at 2 m, 6.3 cm at 4 m; Intel's bound is 2 % at 2 m), 0.28–8 m; a black
/// screen returns depth in 10 % of views (free: no figure pins it; the valid-depth fraction of Table S4 is the
/// check).
pub const D435: StereoParams = StereoParams {
    baseline_m: 0.05,
    focal_px: 383.0,
    subpixel_px: 0.075,
    min_range_m: 0.28,
    max_range_m: 8.0,
    dark_return: 0.1,
    grazing_dropout: 0.6,
    edge_jump_m: 0.1,
    flying_pixels: 0.3,
};

impl StereoParams {
    /// The range noise σ(z) at depth `z_m`, metres.
    pub fn sigma_m(&self, z_m: f64) -> f64 {
        z_m * z_m * self.subpixel_px / (self.focal_px * self.baseline_m)
    }
}

impl DepthModel {
    /// Parses `d435` or `ideal`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "d435" => Some(Self::D435),
            "ideal" => Some(Self::Ideal),
            _ => None,
        }
    }

    /// Applies the camera to `view` (rendered with focal length `image_focal_px`), drawing from `rng`.
    pub fn apply(self, view: &mut View, image_focal_px: f64, rng: &mut Rng) {
        match self {
            Self::Ideal => {}
            Self::D435 => apply_stereo(&D435, view, image_focal_px, rng),
        }
    }
}

/// Below this a pixel's grazing-dropout probability is taken as 0 and no draw is made for it (within about 6°
/// of normal incidence): a change of at most 1e-9 per pixel in the chance it drops out, for one draw fewer.
const NEGLIGIBLE: f64 = 1e-9;

/// The depth of the neighbour among `neighbours` (left, right, up, down; NaN where the image ends or has no
/// depth) farthest from depth `z`, if that is more than `jump` away (the first on a tie; a NaN is never a step).
/// Straight-line code over four values, no index arithmetic: it runs for every valid pixel of every view.
#[inline]
fn farthest_step(neighbours: [f32; 4], z: f64, jump: f64) -> Option<f64> {
    let mut far: Option<f64> = None;
    let mut off = 0.0;
    for zn in neighbours {
        let zn = f64::from(zn);
        let d = (zn - z).abs();
        if d > jump && (far.is_none() || d > off) {
            (far, off) = (Some(zn), d);
        }
    }
    far
}

/// Applies `p` to `view`; see the module docs for the steps. One pass over the rows (the steps in order within
/// each row), so a 640×640 view's arrays are read once rather than once per step.
pub fn apply_stereo(p: &StereoParams, view: &mut View, image_focal_px: f64, rng: &mut Rng) {
    let rng = &mut PixelRng::from_rng(rng);
    let (w, h) = (view.width as usize, view.height as usize);
    let ideal = std::mem::take(&mut view.depth_m);
    let fb = p.focal_px * p.baseline_m;
    let scale = image_focal_px / p.focal_px;
    // σ(z) = z² · σ_d / (f b).
    let sigma_per_z2 = p.subpixel_px / fb;
    let mut out = ideal.clone();
    // Whether each dark surface (by object id) returns depth in this view, drawn when it is first met.
    let mut dark_returns: std::collections::BTreeMap<i32, bool> = std::collections::BTreeMap::new();
    for y in 0..h {
        let row = y * w..(y + 1) * w;
        // 1–2: dropouts on dark and grazing surfaces.
        let cos = view.cos_incidence.get(row.clone()).unwrap_or(&[]);
        let material = view.material.get(row.clone()).unwrap_or(&[]);
        let ids = view.semantic.get(row.clone()).unwrap_or(&[]);
        for (x, o) in out[row.clone()].iter_mut().enumerate() {
            if !o.is_finite() {
                continue;
            }
            if material.get(x) == Some(&Material::Glass) {
                *o = f32::NAN;
                continue;
            }
            if material.get(x) == Some(&Material::Dark) {
                let id = ids.get(x).copied().unwrap_or(0);
                let returns = *dark_returns.entry(id).or_insert_with(|| rng.chance(p.dark_return));
                if !returns {
                    *o = f32::NAN;
                    continue;
                }
            }
            let g = 1.0 - f64::from(cos.get(x).copied().unwrap_or(1.0)).abs();
            let grazing = p.grazing_dropout * (g * g) * (g * g);
            if grazing > NEGLIGIBLE && rng.chance(grazing) {
                *o = f32::NAN;
            }
        }
        // 3: the occlusion band, background pixels left of a foreground edge.
        let z_row = &ideal[row.clone()];
        for x in 1..w {
            let (zb, zf) = (f64::from(z_row[x - 1]), f64::from(z_row[x]));
            if !(zb.is_finite() && zf.is_finite()) || zb - zf <= p.edge_jump_m {
                continue;
            }
            let band = fb * (1.0 / zf - 1.0 / zb) * scale;
            let whole = band.floor();
            let width = (whole as usize + usize::from(rng.chance(band - whole))).min(x);
            out[row.start + x - width..row.start + x].fill(f32::NAN);
        }
        // 4–6: flying pixels beside depth steps (the farthest-off 4-neighbour beyond the edge jump, if any), then
        // range noise and the range limits.
        let up = y.checked_sub(1).map(|u| &ideal[u * w..(u + 1) * w]);
        let down = (y + 1 < h).then(|| &ideal[row.end..row.end + w]);
        for x in 0..w {
            let i = row.start + x;
            if !out[i].is_finite() {
                continue;
            }
            let mut z = f64::from(z_row[x]);
            let neighbours = [
                if x > 0 { z_row[x - 1] } else { f32::NAN },
                z_row.get(x + 1).copied().unwrap_or(f32::NAN),
                up.map_or(f32::NAN, |r| r[x]),
                down.map_or(f32::NAN, |r| r[x]),
            ];
            let far = farthest_step(neighbours, z, p.edge_jump_m);
            if let Some(zn) = far
                && rng.chance(p.flying_pixels)
            {
                let t = rng.f64();
                z = f64::from((z + t * (zn - z)) as f32);
            }
            let noisy = z + z * z * sigma_per_z2 * rng.normal();
            out[i] = if (p.min_range_m..=p.max_range_m).contains(&noisy) { noisy as f32 } else { f32::NAN };
        }
    }
    view.depth_m = out;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(w: u32, h: u32, z: f32) -> View {
        let n = (w * h) as usize;
        View {
            width: w,
            height: h,
            depth_m: vec![z; n],
            rgb: vec![0; 3 * n],
            semantic: vec![0; n],
            material: vec![Material::Matte; n],
            cos_incidence: vec![1.0; n],
        }
    }

    /// On a flat wall facing the camera the noise's standard deviation at 1, 2 and 4 m is within 10 % of
    /// σ(z) = z² σ_d / (f b), and nothing drops out inside the range.
    #[test]
    fn range_noise_follows_its_formula() {
        for z in [1.0_f32, 2.0, 4.0] {
            let mut v = flat(200, 200, z);
            DepthModel::D435.apply(&mut v, 100.0, &mut Rng::new(3, "wall"));
            let vals: Vec<f64> = v.depth_m.iter().map(|d| f64::from(*d)).collect();
            assert!(vals.iter().all(|d| d.is_finite()), "a wall at {z} m has holes");
            let mean = vals.iter().sum::<f64>() / vals.len() as f64;
            let sd = (vals.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (vals.len() - 1) as f64).sqrt();
            let want = D435.sigma_m(f64::from(z));
            assert!((sd / want - 1.0).abs() < 0.1, "z {z}: sd {sd:.5} vs formula {want:.5}");
            assert!((mean - f64::from(z)).abs() < 3.0 * want / 200.0 + 1e-6, "z {z}: biased mean {mean}");
        }
    }

    /// Left of a box standing 1.5 m in front of a wall at 4 m, a band of pixels has no depth; on a dark screen
    /// most pixels have none; beyond the range and too near, none at all.
    #[test]
    fn invalid_at_edges_on_screens_and_out_of_range() {
        let (w, h) = (200u32, 20u32);
        let mut v = flat(w, h, 4.0);
        for y in 0..h as usize {
            for x in 100..150 {
                v.depth_m[y * w as usize + x] = 1.5;
            }
        }
        // Image focal length 200 px: band ≈ 383 · 0.05 · (1/1.5 − 1/4) · (200/383) ≈ 4.2 px.
        DepthModel::D435.apply(&mut v, 200.0, &mut Rng::new(1, "edge"));
        for y in 0..h as usize {
            let row = &v.depth_m[y * w as usize..(y + 1) * w as usize];
            assert!(row[96..99].iter().all(|d| d.is_nan()), "row {y}: {:?}", &row[92..101]);
            assert!(row[60..90].iter().all(|d| d.is_finite()));
            assert!(row[151..190].iter().all(|d| d.is_finite()), "no band on the right side of the box");
        }
        // A black screen has no depth over all of it, or (lit, in about a tenth of views) depth over all of it.
        let mut returned = 0;
        for view in 0..200 {
            let mut screen = flat(50, 50, 2.0);
            screen.material = vec![Material::Dark; 2500];
            screen.semantic = vec![7; 2500];
            DepthModel::D435.apply(&mut screen, 100.0, &mut Rng::new(view, "tv"));
            let valid = screen.depth_m.iter().filter(|d| d.is_finite()).count();
            assert!(valid == 0 || valid > 2400, "view {view}: {valid} of 2500 screen pixels have depth");
            returned += usize::from(valid > 0);
        }
        assert!((8..=35).contains(&returned), "{returned} of 200 views of a black screen returned depth");
        for z in [0.1_f32, 12.0] {
            let mut v = flat(10, 10, z);
            DepthModel::D435.apply(&mut v, 10.0, &mut Rng::new(1, "range"));
            assert!(v.depth_m.iter().all(|d| d.is_nan()), "{z} m should be out of range");
        }
        let mut exact = flat(10, 10, 2.5);
        DepthModel::Ideal.apply(&mut exact, 10.0, &mut Rng::new(1, "ideal"));
        assert!(exact.depth_m.iter().all(|d| *d == 2.5));
    }
}
