//! Frames and poses.
//!
//! The world frame is ROS REP-103 `map`: x and y on the floor, z up, metres, right-handed. Poses are
//! [`Pose`] = `Isometry3<f64>`, named for what they map: `map_from_camera` takes camera coordinates to the
//! map. Cameras use the ROS optical frame (z forward, x right, y down). The robot base uses REP-103 body axes
//! (x forward, y left, z up), so a base with yaw 0 faces +x.
//!
//! Habitat data (y up, −z forward, quaternions xyzw) is converted at the boundary by [`habitat`]:
//! ROS (x, y, z) = Habitat (−z, −x, y), and a Habitat yaw θ about +y is the same θ about ROS +z.

use nalgebra::{Isometry3, Matrix3, Point3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};

/// A rigid transform in the `map` frame.
pub type Pose = Isometry3<f64>;

/// The base pose at `(x, y, z)` with heading `yaw_rad` about +z.
pub fn pose_from_xyz_yaw(x: f64, y: f64, z: f64, yaw_rad: f64) -> Pose {
    Isometry3::from_parts(Translation3::new(x, y, z), yaw_rotation(yaw_rad))
}

/// The rotation by `yaw_rad` about +z.
pub fn yaw_rotation(yaw_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad)
}

/// The heading of a pose: the angle of its x axis projected on the floor, in (−π, π].
pub fn yaw_of(pose: &Pose) -> f64 {
    let x_axis = pose.rotation * Vector3::x();
    x_axis.y.atan2(x_axis.x)
}

/// The heading that faces from `from` toward `to` in the floor plane, in (−π, π].
pub fn yaw_toward(from: &Point3<f64>, to: &Point3<f64>) -> f64 {
    (to.y - from.y).atan2(to.x - from.x)
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(angle_rad: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let wrapped = angle_rad - tau * (angle_rad / tau).round();
    if wrapped <= -std::f64::consts::PI { wrapped + tau } else { wrapped }
}

/// `base_from_optical`: the rotation from the ROS camera optical frame (z forward, x right, y down) to a
/// REP-103 body frame (x forward, y left, z up) looking the same way.
pub fn base_from_optical() -> UnitQuaternion<f64> {
    // Columns are the optical axes expressed in the body frame: x_opt = −y, y_opt = −z, z_opt = +x.
    let m = Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

/// `map_from_camera` for an optical frame `camera_height_m` above `map_from_base`, looking along the base's
/// heading (the paper's camera: 1.25 m above the base, level).
pub fn map_from_camera(map_from_base: &Pose, camera_height_m: f64) -> Pose {
    let base_from_camera = Isometry3::from_parts(Translation3::new(0.0, 0.0, camera_height_m), base_from_optical());
    map_from_base * base_from_camera
}

/// Conversions between Habitat's frame (y up, −z forward) and REP-103.
pub mod habitat {
    use super::{Point3, Quaternion, UnitQuaternion};

    /// A Habitat position `[x, y, z]` in the `map` frame: `(−z, −x, y)`.
    pub fn position_to_map(p: [f64; 3]) -> Point3<f64> {
        Point3::new(-p[2], -p[0], p[1])
    }

    /// A `map` position as Habitat `[x, y, z]`: the inverse of [`position_to_map`].
    pub fn position_from_map(p: &Point3<f64>) -> [f64; 3] {
        [-p.y, p.z, -p.x]
    }

    /// A Habitat rotation (quaternion `[x, y, z, w]`) in the `map` frame.
    ///
    /// The frame change is the proper rotation C with ROS = C · Habitat, so R_map = C R_hab Cᵀ and the
    /// quaternion's vector part maps like a position while w is unchanged. Habitat's agent forward (−z) maps
    /// to ROS +x, so a Habitat yaw θ about +y becomes θ about +z.
    pub fn rotation_to_map(q: [f64; 4]) -> UnitQuaternion<f64> {
        let v = position_to_map([q[0], q[1], q[2]]);
        UnitQuaternion::from_quaternion(Quaternion::new(q[3], v.x, v.y, v.z))
    }

    /// A `map` rotation as a Habitat quaternion `[x, y, z, w]`: the inverse of [`rotation_to_map`].
    pub fn rotation_from_map(q: &UnitQuaternion<f64>) -> [f64; 4] {
        let v = position_from_map(&Point3::new(q.i, q.j, q.k));
        [v[0], v[1], v[2], q.w]
    }

    /// The yaw of a yaw-only Habitat quaternion, `2·atan2(q_y, q_w)` as the authors' code computes it.
    pub fn yaw_of_quaternion(q: [f64; 4]) -> f64 {
        2.0 * q[1].atan2(q[3])
    }

    /// The authors' `yaw_quaternion`: a yaw-only Habitat quaternion `[0, sin(θ/2), 0, cos(θ/2)]`.
    pub fn yaw_quaternion(yaw_rad: f64) -> [f64; 4] {
        [0.0, (yaw_rad / 2.0).sin(), 0.0, (yaw_rad / 2.0).cos()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    const EPS: f64 = 1e-12;

    fn close(a: &Point3<f64>, b: &Point3<f64>) -> bool {
        (a - b).norm() < 1e-9
    }

    /// The optical frame of a base at yaw 0 looks along +x with image-right toward −y and image-down toward −z.
    #[test]
    fn optical_frame_looks_along_the_base_heading() {
        let cam = map_from_camera(&pose_from_xyz_yaw(1.0, 2.0, 0.0, 0.0), 1.25);
        assert!((cam.translation.vector - Vector3::new(1.0, 2.0, 1.25)).norm() < EPS);
        assert!((cam.rotation * Vector3::z() - Vector3::x()).norm() < EPS);
        assert!((cam.rotation * Vector3::x() + Vector3::y()).norm() < EPS);
        assert!((cam.rotation * Vector3::y() + Vector3::z()).norm() < EPS);
    }

    /// Habitat yaw 0 faces −z_hab, which is +x in the map; yaw 90° faces −x_hab, which is +y in the map.
    #[test]
    fn habitat_yaw_is_the_same_angle_about_map_z() {
        for (yaw, facing_map) in [(0.0, Vector3::x()), (FRAC_PI_2, Vector3::y()), (PI, -Vector3::x())] {
            let q = habitat::rotation_to_map(habitat::yaw_quaternion(yaw));
            assert!((q * Vector3::x() - facing_map).norm() < EPS, "yaw {yaw}");
            assert!((wrap_angle(yaw_of(&Isometry3::from_parts(Translation3::identity(), q)) - yaw)).abs() < EPS);
        }
    }

    /// Hand-derived: Habitat (1, 2, 3) is map (−3, −1, 2).
    #[test]
    fn habitat_position_axes() {
        assert!(close(&habitat::position_to_map([1.0, 2.0, 3.0]), &Point3::new(-3.0, -1.0, 2.0)));
    }

    #[test]
    fn yaw_toward_and_wrap() {
        let from = Point3::new(0.0, 0.0, 0.0);
        assert!((yaw_toward(&from, &Point3::new(0.0, 2.0, 5.0)) - FRAC_PI_2).abs() < EPS);
        assert!((wrap_angle(3.0 * PI) - PI).abs() < EPS);
        assert!((wrap_angle(-PI) - PI).abs() < EPS);
        assert!((wrap_angle(-0.5) + 0.5).abs() < EPS);
    }

    proptest! {
        #[test]
        fn habitat_position_round_trip(x in -1e3f64..1e3, y in -1e3f64..1e3, z in -1e3f64..1e3) {
            let back = habitat::position_from_map(&habitat::position_to_map([x, y, z]));
            prop_assert_eq!(back, [x, y, z]);
        }

        #[test]
        fn habitat_rotation_round_trip(ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in -1.0f64..1.0, angle in -PI..PI) {
            let axis = Vector3::new(ax, ay, az);
            prop_assume!(axis.norm() > 1e-3);
            let q = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
            let hab = habitat::rotation_from_map(&q);
            let back = habitat::rotation_to_map(hab);
            prop_assert!(q.angle_to(&back) < 1e-9);
        }

        /// Rotating a vector in Habitat then converting equals converting then rotating in the map.
        #[test]
        fn habitat_rotation_conjugates_positions(yaw in -PI..PI, x in -5.0f64..5.0, y in -5.0f64..5.0, z in -5.0f64..5.0) {
            let q_hab = habitat::yaw_quaternion(yaw);
            let q_hab_na = UnitQuaternion::from_quaternion(Quaternion::new(q_hab[3], q_hab[0], q_hab[1], q_hab[2]));
            let rotated_hab = q_hab_na * Vector3::new(x, y, z);
            let lhs = habitat::position_to_map([rotated_hab.x, rotated_hab.y, rotated_hab.z]);
            let rhs = habitat::rotation_to_map(q_hab) * habitat::position_to_map([x, y, z]);
            prop_assert!(close(&lhs, &rhs));
        }

        #[test]
        fn pose_yaw_round_trip(yaw in -PI..PI) {
            let pose = pose_from_xyz_yaw(0.0, 0.0, 0.0, yaw);
            prop_assert!(wrap_angle(yaw_of(&pose) - yaw).abs() < 1e-9);
        }
    }
}
