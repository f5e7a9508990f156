//! Depth sampling, exactly as the authors' code does it.
//!
//! * [`patch_median`]: the mapping stage's 7×7 median at a box centre (REFERENCE.md §2.3).
//! * [`central_box_median`]: the arrival verifier's median over the central half of a box (§8).
//!
//! Medians are computed in `f32` as NumPy does on the `float32` depth arrays, so values match bit for bit.

use crate::camera::NormBox;
use crate::error::{Error, Result, finite};

/// Half the side of the mapping patch: 7×7 pixels.
pub const PATCH_HALF_PX: usize = 3;
/// Depths must be strictly above this to count in the mapping patch, metres.
pub const PATCH_MIN_DEPTH_M: f32 = 0.2;
/// The authors' `max_depth` for the mapping patch (strict), metres.
pub const PATCH_MAX_DEPTH_M: f32 = 6.0;
/// Depths must be strictly above this to count in the verifier's box median, metres.
pub const VERIFIER_MIN_DEPTH_M: f32 = 0.05;

/// A borrowed depth image: row-major z-depth in metres (not ranges along the ray).
#[derive(Debug, Clone, Copy)]
pub struct DepthView<'a> {
    width: usize,
    height: usize,
    data: &'a [f32],
}

impl<'a> DepthView<'a> {
    /// Wraps `data`, which must hold exactly `width × height` values.
    pub fn new(width: usize, height: usize, data: &'a [f32]) -> Result<Self> {
        if width == 0 || height == 0 || data.len() != width * height {
            return Err(Error::ImageSize { width, height, len: data.len() });
        }
        Ok(Self { width, height, data })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The depth at column `x`, row `y`.
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    fn median_of_window(
        &self,
        xs: std::ops::Range<usize>,
        ys: std::ops::Range<usize>,
        keep: impl Fn(f32) -> bool,
    ) -> Option<f32> {
        let mut valid: Vec<f32> =
            ys.flat_map(|y| xs.clone().map(move |x| (x, y))).map(|(x, y)| self.at(x, y)).filter(|z| keep(*z)).collect();
        median_f32(&mut valid)
    }
}

/// Converts 16UC1 depth (millimetres, 0 = no return) to metres. Zeros stay 0.0, which every rule rejects.
pub fn millimetres_to_metres(mm: &[u16]) -> Vec<f32> {
    mm.iter().map(|&d| f32::from(d) / 1000.0).collect()
}

/// The median NumPy computes on `float32` data: the middle value, or the `f32` mean of the two middle
/// values for an even count. `None` when empty. NaNs must be filtered out beforehand.
#[allow(clippy::manual_midpoint, reason = "NumPy's f32 (a + b) / 2; f32::midpoint rounds through f64")]
pub fn median_f32(values: &mut [f32]) -> Option<f32> {
    if values.is_empty() {
        return None;
    }
    values.sort_unstable_by(f32::total_cmp);
    let n = values.len();
    Some(if n % 2 == 1 { values[n / 2] } else { (values[n / 2 - 1] + values[n / 2]) / 2.0 })
}

/// The mapping stage's depth at normalised (u, v): the median of the valid depths in the 7×7 window around
/// the centre pixel (REFERENCE.md §2.3).
///
/// The centre pixel is `round_half_even(u·(W−1))`, `round_half_even(v·(H−1))` (Python's `round`); the window
/// is clipped at the borders; valid means finite and strictly inside (0.2, `max_depth_m`). `Ok(None)` when
/// no pixel is valid; an error when (u, v) is not a finite point of [0, 1]².
pub fn patch_median(depth: &DepthView<'_>, u: f64, v: f64, max_depth_m: f32) -> Result<Option<f32>> {
    let x = centre_pixel("u", u, depth.width)?;
    let y = centre_pixel("v", v, depth.height)?;
    let xs = x.saturating_sub(PATCH_HALF_PX)..(x + PATCH_HALF_PX + 1).min(depth.width);
    let ys = y.saturating_sub(PATCH_HALF_PX)..(y + PATCH_HALF_PX + 1).min(depth.height);
    Ok(depth.median_of_window(xs, ys, |z| z.is_finite() && z > PATCH_MIN_DEPTH_M && z < max_depth_m))
}

fn centre_pixel(what: &'static str, t: f64, size: usize) -> Result<usize> {
    let t = finite(what, t)?;
    if !(0.0..=1.0).contains(&t) {
        return Err(Error::OutOfRange { what, value: t, expected: "[0, 1]" });
    }
    Ok((t * (size as f64 - 1.0)).round_ties_even() as usize)
}

/// The arrival verifier's depth: the median of depths > 0.05 m over the central half of `bbox`
/// (REFERENCE.md §8).
///
/// Columns `[int(clip((0.75·x1 + 0.25·x2)·W, 0, W−1)), int(clip((0.25·x1 + 0.75·x2)·W, px1+1, W)))`, rows the
/// same with y and H. `None` when no pixel is valid.
pub fn central_box_median(depth: &DepthView<'_>, bbox: &NormBox) -> Option<f32> {
    let [x1, y1, x2, y2] = bbox.corners();
    let (w, h) = (depth.width as f64, depth.height as f64);
    let px1 = ((0.75 * x1 + 0.25 * x2) * w).clamp(0.0, w - 1.0) as usize;
    let px2 = ((0.25 * x1 + 0.75 * x2) * w).clamp(px1 as f64 + 1.0, w) as usize;
    let py1 = ((0.75 * y1 + 0.25 * y2) * h).clamp(0.0, h - 1.0) as usize;
    let py2 = ((0.25 * y1 + 0.75 * y2) * h).clamp(py1 as f64 + 1.0, h) as usize;
    depth.median_of_window(px1..px2, py1..py2, |z| z.is_finite() && z > VERIFIER_MIN_DEPTH_M)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(width: usize, height: usize, fill: f32) -> Vec<f32> {
        vec![fill; width * height]
    }

    /// Centre of a 10×10 image at u = v = 0.5: 0.5·9 = 4.5 rounds half-to-even to 4, so the window is
    /// columns and rows 1..=7. Writing 1.0 in that window and 5.0 elsewhere gives median 1.0.
    #[test]
    fn patch_centre_rounds_half_to_even() {
        let mut d = image(10, 10, 5.0);
        for y in 1..=7 {
            for x in 1..=7 {
                d[y * 10 + x] = 1.0;
            }
        }
        let view = DepthView::new(10, 10, &d).unwrap();
        assert_eq!(patch_median(&view, 0.5, 0.5, 6.0).unwrap(), Some(1.0));
        // Column 8 is outside the window: changing it changes nothing.
        d[5 * 10 + 8] = 0.5;
        let view = DepthView::new(10, 10, &d).unwrap();
        assert_eq!(patch_median(&view, 0.5, 0.5, 6.0).unwrap(), Some(1.0));
    }

    /// At the corner u = v = 0 the window is clipped to 4×4 = 16 pixels. With 8 at 1.0 and 8 at 3.0 the median
    /// of an even count is the mean of the two middle values, (1 + 3)/2 = 2.
    #[test]
    fn clipped_window_and_even_median() {
        let mut d = image(20, 20, 9.0);
        for y in 0..4 {
            for x in 0..4 {
                d[y * 20 + x] = if (x + y * 4) % 2 == 0 { 1.0 } else { 3.0 };
            }
        }
        let view = DepthView::new(20, 20, &d).unwrap();
        assert_eq!(patch_median(&view, 0.0, 0.0, 6.0).unwrap(), Some(2.0));
    }

    /// Bounds are strict: exactly 0.2 and exactly 6.0 are invalid, NaN and inf are skipped.
    #[test]
    fn validity_bounds_are_strict() {
        let mut d = image(7, 7, 0.2);
        d[0] = 6.0;
        d[1] = f32::NAN;
        d[2] = f32::INFINITY;
        let view = DepthView::new(7, 7, &d).unwrap();
        assert_eq!(patch_median(&view, 0.5, 0.5, 6.0).unwrap(), None);
        d[3] = 0.200_001;
        let view = DepthView::new(7, 7, &d).unwrap();
        assert_eq!(patch_median(&view, 0.5, 0.5, 6.0).unwrap(), Some(0.200_001));
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(DepthView::new(4, 4, &[0.0; 15]).is_err());
        let d = image(4, 4, 1.0);
        let view = DepthView::new(4, 4, &d).unwrap();
        assert!(patch_median(&view, f64::NAN, 0.5, 6.0).is_err());
        assert!(patch_median(&view, 1.5, 0.5, 6.0).is_err());
    }

    /// The authors' `test_depth_median_uses_box_center`: a 20×20 image of 8.0 with [7:13, 7:13] = 0.9 and box
    /// [0.2, 0.2, 0.8, 0.8]: the window is (0.75·0.2 + 0.25·0.8)·20 = 7 to (0.25·0.2 + 0.75·0.8)·20 = 13, so 0.9.
    #[test]
    fn verifier_depth_uses_the_box_centre() {
        let mut d = image(20, 20, 8.0);
        for y in 7..13 {
            for x in 7..13 {
                d[y * 20 + x] = 0.9;
            }
        }
        let view = DepthView::new(20, 20, &d).unwrap();
        let bbox = NormBox::new(0.2, 0.2, 0.8, 0.8).unwrap();
        assert_eq!(central_box_median(&view, &bbox), Some(0.9_f32));
    }

    /// A box thinner than a pixel still samples one column: px2 is clipped up to px1 + 1.
    #[test]
    fn verifier_window_is_never_empty() {
        let d = image(10, 10, 2.0);
        let view = DepthView::new(10, 10, &d).unwrap();
        let bbox = NormBox::new(0.5, 0.5, 0.51, 0.51).unwrap();
        assert_eq!(central_box_median(&view, &bbox), Some(2.0));
        let zeros = image(10, 10, 0.05);
        let view = DepthView::new(10, 10, &zeros).unwrap();
        assert_eq!(central_box_median(&view, &bbox), None);
    }

    #[test]
    fn millimetres_convert_to_metres() {
        assert_eq!(millimetres_to_metres(&[0, 1000, 2327]), vec![0.0, 1.0, 2.327]);
    }
}
