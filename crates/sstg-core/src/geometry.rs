//! The paper's geometry: back-projection (Eq. 2) and the standoff (Eq. 3).

use nalgebra::Point3;

use crate::camera::CameraModel;
use crate::error::{Error, Result, finite};
use crate::frames::Pose;

/// Camera height above the robot base in the paper's capture, metres.
pub const CAMERA_HEIGHT_M: f64 = 1.25;

/// Back-projects the normalised box centre (u, v) with z-depth `depth_m` through the camera pose
/// (paper Eq. 2): `o = T_map_from_camera · (z·K⁻¹·[x, y, 1])`.
pub fn back_project(map_from_camera: &Pose, camera: &CameraModel, u: f64, v: f64, depth_m: f64) -> Result<Point3<f64>> {
    Ok(map_from_camera * camera.point_at_depth(u, v, depth_m)?)
}

/// The parameters of the standoff rule.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StandoffParams {
    /// ρ: distance from the object estimate to the STOP pose, toward the source base, metres.
    pub standoff_m: f64,
    /// The authors' rejection: below this horizontal object–source distance there is no direction, metres.
    pub min_direction_m: f64,
}

impl Default for StandoffParams {
    fn default() -> Self {
        Self { standoff_m: 0.8, min_direction_m: 0.2 }
    }
}

/// The STOP position before snapping (paper Eq. 3, REFERENCE.md §4): from the object estimate, ρ toward the
/// source base position in the ground plane, at the source base height.
///
/// Rejected with [`Error::DegenerateDirection`] when the horizontal distance is below `min_direction_m`.
/// When the object is closer than ρ, the STOP lands behind the source, as in the authors' code.
pub fn standoff(object: &Point3<f64>, source_base: &Point3<f64>, params: &StandoffParams) -> Result<Point3<f64>> {
    for (what, value) in [("object estimate", object.coords.sum()), ("source base", source_base.coords.sum())] {
        finite(what, value)?;
    }
    let (dx, dy) = (source_base.x - object.x, source_base.y - object.y);
    let n = dx.hypot(dy);
    if n < params.min_direction_m {
        return Err(Error::DegenerateDirection { distance_m: n, min_m: params.min_direction_m });
    }
    Ok(Point3::new(object.x + dx / n * params.standoff_m, object.y + dy / n * params.standoff_m, source_base.z))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::{habitat, map_from_camera, pose_from_xyz_yaw};
    use proptest::prelude::*;
    use std::f64::consts::FRAC_PI_2;

    /// The authors' `project` in Habitat coordinates (REFERENCE.md §2.4), transcribed argument for argument.
    #[allow(clippy::too_many_arguments)]
    fn authors_project(
        node_hab: [f64; 3],
        yaw: f64,
        hfov_deg: f64,
        w: f64,
        h: f64,
        u: f64,
        v: f64,
        z: f64,
    ) -> [f64; 3] {
        let hfov = hfov_deg.to_radians();
        let vfov = 2.0 * ((h / w) * (hfov / 2.0).tan()).atan();
        let x_c = (u - 0.5) * 2.0 * (hfov / 2.0).tan() * z;
        let y_c = -(v - 0.5) * 2.0 * (vfov / 2.0).tan() * z;
        let z_c = -z;
        let (c, s) = (yaw.cos(), yaw.sin());
        [node_hab[0] + c * x_c + s * z_c, node_hab[1] + 1.25 + y_c, node_hab[2] - s * x_c + c * z_c]
    }

    /// One detection in each of the four view directions: base at the origin, box centre (0.5, 0.5), depth 2 m.
    /// View yaw 0/90/180/270° faces +x/+y/−x/−y, so the object is 2 m that way at 1.25 m, and the STOP is
    /// 0.8 m back toward the base: 1.2 m out, on the floor.
    #[test]
    fn back_projection_and_standoff_in_each_view_direction() {
        let camera = CameraModel::from_hfov(640, 360, 90.0).unwrap();
        let base = Point3::origin();
        for (k, (ex, ey)) in [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)].into_iter().enumerate() {
            let yaw = FRAC_PI_2 * k as f64;
            let cam = map_from_camera(&pose_from_xyz_yaw(0.0, 0.0, 0.0, yaw), CAMERA_HEIGHT_M);
            let o = back_project(&cam, &camera, 0.5, 0.5, 2.0).unwrap();
            assert!((o - Point3::new(2.0 * ex, 2.0 * ey, 1.25)).norm() < 1e-12, "view {k}: {o}");
            let stop = standoff(&o, &base, &StandoffParams::default()).unwrap();
            assert!((stop - Point3::new(1.2 * ex, 1.2 * ey, 0.0)).norm() < 1e-12, "view {k}: {stop}");
        }
    }

    /// Off-centre: u = 0.75 at 90° is tan(atan(0.5)) → x_c = 0.25·2·1·z = 1 m right of the axis at z = 2 m.
    /// Facing +x, right is −y: object (2, −1, 1.25).
    #[test]
    fn off_centre_pixel_goes_right_of_the_heading() {
        let camera = CameraModel::from_hfov(640, 360, 90.0).unwrap();
        let cam = map_from_camera(&pose_from_xyz_yaw(0.0, 0.0, 0.0, 0.0), CAMERA_HEIGHT_M);
        let o = back_project(&cam, &camera, 0.75, 0.5, 2.0).unwrap();
        assert!((o - Point3::new(2.0, -1.0, 1.25)).norm() < 1e-12);
    }

    /// The standoff keeps the source base height and rejects directions under 0.2 m (0.19 m here).
    #[test]
    fn standoff_faces_the_source_camera() {
        let p = StandoffParams::default();
        let stop = standoff(&Point3::new(3.0, 4.0, 0.7), &Point3::new(0.0, 0.0, 0.1), &p).unwrap();
        // direction (−3, −4)/5 · 0.8 = (−0.48, −0.64)
        assert!((stop - Point3::new(2.52, 3.36, 0.1)).norm() < 1e-12);
        let err = standoff(&Point3::new(0.19, 0.0, 1.0), &Point3::origin(), &p).unwrap_err();
        assert!(matches!(err, Error::DegenerateDirection { .. }));
        // An object 0.5 m away: the STOP is 0.3 m behind the base, as in the authors' code.
        let behind = standoff(&Point3::new(0.5, 0.0, 1.0), &Point3::origin(), &p).unwrap();
        assert!((behind - Point3::new(-0.3, 0.0, 0.0)).norm() < 1e-12);
        assert!(standoff(&Point3::new(f64::NAN, 0.0, 1.0), &Point3::origin(), &p).is_err());
    }

    proptest! {
        /// Our REP-103 back-projection equals the authors' Habitat formula through the frame conversion.
        #[test]
        fn back_projection_equals_the_authors_habitat_formula(
            hx in -20.0f64..20.0, hy in -2.0f64..5.0, hz in -20.0f64..20.0,
            yaw in -3.2f64..3.2, u in 0.0f64..1.0, v in 0.0f64..1.0, z in 0.21f64..6.0, wide in proptest::bool::ANY,
        ) {
            let (w, h, hfov) = if wide { (640u32, 640u32, 120.0) } else { (640, 360, 90.0) };
            let expected = habitat::position_to_map(authors_project([hx, hy, hz], yaw, hfov, f64::from(w), f64::from(h), u, v, z));
            let base = habitat::position_to_map([hx, hy, hz]);
            let cam = map_from_camera(&pose_from_xyz_yaw(base.x, base.y, base.z, yaw), CAMERA_HEIGHT_M);
            let camera = CameraModel::from_hfov(w, h, hfov).unwrap();
            let ours = back_project(&cam, &camera, u, v, z).unwrap();
            prop_assert!((ours - expected).norm() < 1e-9, "{ours} vs {expected}");
        }

        /// The STOP is exactly ρ from the object in the ground plane whenever it is accepted.
        #[test]
        fn standoff_is_rho_from_the_object(ox in -10.0f64..10.0, oy in -10.0f64..10.0, sx in -10.0f64..10.0, sy in -10.0f64..10.0) {
            let o = Point3::new(ox, oy, 1.0);
            if let Ok(stop) = standoff(&o, &Point3::new(sx, sy, 0.0), &StandoffParams::default()) {
                prop_assert!(((stop.x - ox).hypot(stop.y - oy) - 0.8).abs() < 1e-9);
            }
        }
    }
}
