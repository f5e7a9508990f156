//! The pinhole camera model and normalised boxes.
//!
//! Pixel coordinates follow ROS `CameraInfo`: the centre of pixel (0, 0) is at (0, 0), so a W-pixel-wide image
//! spans [−0.5, W − 0.5]. Normalised coordinates follow the authors' code: (u, v) ∈ [0, 1]² with u = 0 the
//! left edge and v = 0 the top edge of the field of view, so `x_pixel = u·W − 0.5`.
//!
//! The paper's camera is described by (W, H, hfov) with square pixels and the principal point at the image
//! centre; its vertical field of view is `vfov = 2·atan((H/W)·tan(hfov/2))` (58.7155° for 640×360 at 90°).

use nalgebra::{Point3, Vector3};

use crate::error::{Error, Result, finite};

/// A pinhole camera: image size and the K-matrix entries, in ROS pixel coordinates.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CameraModel {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length along x, pixels (K[0]).
    pub fx: f64,
    /// Focal length along y, pixels (K[4]).
    pub fy: f64,
    /// Principal point x, pixels (K[2]).
    pub cx: f64,
    /// Principal point y, pixels (K[5]).
    pub cy: f64,
}

/// The paper's vertical field of view for an image of `width`×`height` with horizontal FoV `hfov_deg`.
pub fn vertical_fov_deg(width: u32, height: u32, hfov_deg: f64) -> f64 {
    let half = (hfov_deg.to_radians() / 2.0).tan();
    (2.0 * ((f64::from(height) / f64::from(width)) * half).atan()).to_degrees()
}

impl CameraModel {
    /// A centred square-pixel camera of `width`×`height` pixels with horizontal FoV `hfov_deg` (0 < hfov < 180).
    pub fn from_hfov(width: u32, height: u32, hfov_deg: f64) -> Result<Self> {
        check_size(width, height)?;
        let hfov = finite("hfov_deg", hfov_deg)?;
        if hfov <= 0.0 || hfov >= 180.0 {
            return Err(Error::OutOfRange { what: "hfov_deg", value: hfov, expected: "(0, 180) degrees" });
        }
        let f = f64::from(width) / (2.0 * (hfov.to_radians() / 2.0).tan());
        Ok(Self {
            width,
            height,
            fx: f,
            fy: f,
            cx: (f64::from(width) - 1.0) / 2.0,
            cy: (f64::from(height) - 1.0) / 2.0,
        })
    }

    /// A camera from a ROS `CameraInfo`: its size and row-major K matrix `[fx 0 cx; 0 fy cy; 0 0 1]`.
    pub fn from_k(width: u32, height: u32, k: [f64; 9]) -> Result<Self> {
        check_size(width, height)?;
        // A focal length below a pixel (or beyond ten million) is no camera: a broken CameraInfo.
        for (what, value) in [("K[0] (fx)", k[0]), ("K[4] (fy)", k[4])] {
            if !(1.0..=1e7).contains(&finite(what, value)?) {
                return Err(Error::OutOfRange { what, value, expected: "[1, 1e7] pixels" });
            }
        }
        let cx = finite("K[2] (cx)", k[2])?;
        let cy = finite("K[5] (cy)", k[5])?;
        Ok(Self { width, height, fx: k[0], fy: k[4], cx, cy })
    }

    /// The row-major K matrix, as `CameraInfo.k`.
    pub fn k(&self) -> [f64; 9] {
        [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0]
    }

    /// Horizontal field of view, degrees (from the focal length and width).
    pub fn hfov_deg(&self) -> f64 {
        (2.0 * (f64::from(self.width) / (2.0 * self.fx)).atan()).to_degrees()
    }

    /// Vertical field of view, degrees (from the focal length and height).
    pub fn vfov_deg(&self) -> f64 {
        (2.0 * (f64::from(self.height) / (2.0 * self.fy)).atan()).to_degrees()
    }

    /// Normalised (u, v) to ROS pixel coordinates: `(u·W − 0.5, v·H − 0.5)`.
    pub fn normalized_to_pixel(&self, u: f64, v: f64) -> (f64, f64) {
        (u * f64::from(self.width) - 0.5, v * f64::from(self.height) - 0.5)
    }

    /// ROS pixel coordinates to normalised (u, v): the inverse of [`Self::normalized_to_pixel`].
    pub fn pixel_to_normalized(&self, x: f64, y: f64) -> (f64, f64) {
        ((x + 0.5) / f64::from(self.width), (y + 0.5) / f64::from(self.height))
    }

    /// The ray through normalised (u, v) in the optical frame, scaled so its z component is 1.
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        let (x, y) = self.normalized_to_pixel(u, v);
        Vector3::new((x - self.cx) / self.fx, (y - self.cy) / self.fy, 1.0)
    }

    /// The optical-frame point at z-depth `depth_m` along the ray through (u, v).
    ///
    /// With a centred camera this is the authors' `x_c = (u − ½)·2·tan(hfov/2)·z`, `y_c = (v − ½)·2·tan(vfov/2)·z`
    /// (y down here, where Habitat's y is up).
    pub fn point_at_depth(&self, u: f64, v: f64, depth_m: f64) -> Result<Point3<f64>> {
        let u = finite("u", u)?;
        let v = finite("v", v)?;
        let z = finite("depth_m", depth_m)?;
        if z <= 0.0 {
            return Err(Error::OutOfRange { what: "depth_m", value: z, expected: "(0, inf) metres" });
        }
        Ok(Point3::from(self.ray(u, v) * z))
    }
}

fn check_size(width: u32, height: u32) -> Result<()> {
    for (what, value) in [("image width", width), ("image height", height)] {
        if value == 0 {
            return Err(Error::OutOfRange { what, value: 0.0, expected: "at least 1 pixel" });
        }
    }
    Ok(())
}

/// A detection box in normalised coordinates, always valid: `0 ≤ x1 < x2 ≤ 1` and `0 ≤ y1 < y2 ≤ 1`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NormBox {
    x1: f64,
    y1: f64,
    x2: f64,
    y2: f64,
}

impl NormBox {
    /// A box, rejected (never clamped, REFERENCE.md §3.6) unless `0 ≤ x1 < x2 ≤ 1` and `0 ≤ y1 < y2 ≤ 1`.
    pub fn new(x1: f64, y1: f64, x2: f64, y2: f64) -> Result<Self> {
        let ok = (0.0..=1.0).contains(&x1)
            && (0.0..=1.0).contains(&x2)
            && (0.0..=1.0).contains(&y1)
            && (0.0..=1.0).contains(&y2)
            && x1 < x2
            && y1 < y2;
        if ok { Ok(Self { x1, y1, x2, y2 }) } else { Err(Error::InvalidBox { x1, y1, x2, y2 }) }
    }

    /// A box from pixel edges (left, top, right, bottom) in an image of `width`×`height`.
    pub fn from_pixel_edges(left: f64, top: f64, right: f64, bottom: f64, width: u32, height: u32) -> Result<Self> {
        let (w, h) = (f64::from(width), f64::from(height));
        Self::new(left / w, top / h, right / w, bottom / h)
    }

    /// `[x1, y1, x2, y2]`.
    pub fn corners(&self) -> [f64; 4] {
        [self.x1, self.y1, self.x2, self.y2]
    }

    /// The box centre `((x1 + x2)/2, (y1 + y2)/2)`: the pixel the mapping stage samples depth at.
    #[allow(clippy::manual_midpoint, reason = "the authors' (x1 + x2) / 2, bit for bit")]
    pub fn center(&self) -> (f64, f64) {
        ((self.x1 + self.x2) / 2.0, (self.y1 + self.y2) / 2.0)
    }

    /// Pixel edges (left, top, right, bottom) in an image of `width`×`height`.
    pub fn pixel_edges(&self, width: u32, height: u32) -> [f64; 4] {
        let (w, h) = (f64::from(width), f64::from(height));
        [self.x1 * w, self.y1 * h, self.x2 * w, self.y2 * h]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// vfov = 2·atan((360/640)·tan 45°) = 2·atan(0.5625) = 58.7155°; 640×640 at 120° stays 120°.
    #[test]
    fn vertical_fov_matches_the_paper() {
        assert!((vertical_fov_deg(640, 360, 90.0) - 58.715_5).abs() < 1e-4);
        assert!((vertical_fov_deg(640, 640, 120.0) - 120.0).abs() < 1e-9);
        let cam = CameraModel::from_hfov(640, 360, 90.0).unwrap();
        assert!((cam.vfov_deg() - 58.715_5).abs() < 1e-4);
        assert!((cam.hfov_deg() - 90.0).abs() < 1e-9);
    }

    /// fx = W / (2·tan(hfov/2)) = 640 / 2 = 320 at 90°; principal point (319.5, 179.5).
    #[test]
    fn intrinsics_of_the_standard_camera() {
        let cam = CameraModel::from_hfov(640, 360, 90.0).unwrap();
        assert!((cam.fx - 320.0).abs() < 1e-9 && (cam.fy - 320.0).abs() < 1e-9);
        assert_eq!((cam.cx, cam.cy), (319.5, 179.5));
        assert_eq!(CameraModel::from_k(640, 360, cam.k()).unwrap(), cam);
    }

    /// The authors' x_c = (u − 0.5)·2·tan(hfov/2)·z: u = 1 at 90° and z = 2 gives x = 2 (right), v = 0 gives
    /// y = −(0.5)·2·tan(vfov/2)·2 = −2·0.5625 = −1.125 (up, so negative in the optical frame).
    #[test]
    fn point_at_depth_matches_the_authors_formula() {
        let cam = CameraModel::from_hfov(640, 360, 90.0).unwrap();
        let p = cam.point_at_depth(1.0, 0.0, 2.0).unwrap();
        assert!((p.x - 2.0).abs() < 1e-12 && (p.y + 1.125).abs() < 1e-12 && (p.z - 2.0).abs() < 1e-12);
    }

    #[test]
    fn bad_cameras_are_errors() {
        assert!(CameraModel::from_hfov(0, 360, 90.0).is_err());
        assert!(CameraModel::from_hfov(640, 360, 180.0).is_err());
        assert!(CameraModel::from_hfov(640, 360, f64::NAN).is_err());
        assert!(CameraModel::from_k(640, 360, [0.0; 9]).is_err());
        let cam = CameraModel::from_hfov(640, 360, 90.0).unwrap();
        assert!(cam.point_at_depth(0.5, 0.5, f64::NAN).is_err());
        assert!(cam.point_at_depth(0.5, 0.5, -1.0).is_err());
    }

    #[test]
    fn boxes_outside_the_unit_square_are_rejected_not_clamped() {
        assert!(NormBox::new(0.1, 0.2, 0.9, 0.8).is_ok());
        for (x1, y1, x2, y2) in [
            (0.5, 0.5, 1.2, 0.9),
            (-0.1, 0.0, 0.5, 0.5),
            (0.5, 0.1, 0.5, 0.9),
            (0.6, 0.1, 0.5, 0.9),
            (0.1, f64::NAN, 0.5, 0.9),
        ] {
            assert!(matches!(NormBox::new(x1, y1, x2, y2), Err(Error::InvalidBox { .. })));
        }
    }

    proptest! {
        #[test]
        fn normalized_pixel_round_trip(u in 0.0f64..1.0, v in 0.0f64..1.0, w in 1u32..4000, h in 1u32..4000) {
            let cam = CameraModel::from_hfov(w, h, 90.0).unwrap();
            let (x, y) = cam.normalized_to_pixel(u, v);
            let (u2, v2) = cam.pixel_to_normalized(x, y);
            prop_assert!((u - u2).abs() < 1e-12 && (v - v2).abs() < 1e-12);
        }

        #[test]
        fn box_pixel_round_trip(x1 in 0.0f64..0.5, y1 in 0.0f64..0.5, dx in 0.01f64..0.5, dy in 0.01f64..0.5) {
            let b = NormBox::new(x1, y1, x1 + dx, y1 + dy).unwrap();
            let [l, t, r, bo] = b.pixel_edges(640, 360);
            let back = NormBox::from_pixel_edges(l, t, r, bo, 640, 360).unwrap();
            for (a, c) in b.corners().iter().zip(back.corners()) {
                prop_assert!((a - c).abs() < 1e-12);
            }
        }
    }
}
