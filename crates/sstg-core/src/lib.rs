//! # sstg-core
//!
//! The vocabulary every other `sstg` crate shares, kept pure and fast to build: no I/O, no Arrow.
//!
//! * [`frames`]: the REP-103 `map` frame, `Isometry3<f64>` poses, yaw helpers and the Habitat conversion.
//! * [`camera`]: the pinhole model from (width, height, hfov) with the paper's vertical-FoV formula or from a
//!   ROS `CameraInfo` K matrix, and normalised box ↔ pixel conversions.
//! * [`depth`]: the authors' 7×7 patch median and the arrival verifier's central-half-box median.
//! * [`geometry`]: back-projection of a box centre (paper Eq. 2) and the standoff (Eq. 3).
//! * [`fusion`]: noisy-OR over independent sources (Eq. 4).
//! * [`ranking`]: the lexicographic ranking keys of the query stage.
//! * [`stats`]: Wilson intervals, exact McNemar, bootstrap CIs with NumPy's generator, bit for bit.
//! * [`tf`]: a transform buffer (frame tree, interpolation at a stamp), as ROS tf2 keeps one.
//! * [`categories`] and [`ids`]: the benchmark categories and the episode key.
//! * [`store`]: the side caches' one layout (content key, `<hh>/` shards, a version salt, atomic writes).
//!
//! Its dependency rules are ARCHITECTURE.md's `dependency-rules` block (checked by `tests/check_dependencies.py`).
//!
//! ```
//! use sstg_core::camera::CameraModel;
//! use sstg_core::frames::{map_from_camera, pose_from_xyz_yaw};
//! use sstg_core::geometry::{back_project, standoff, StandoffParams};
//!
//! // A 640×360 camera at 90° (the paper's standard camera) on a base at the origin facing +x.
//! let camera = CameraModel::from_hfov(640, 360, 90.0)?;
//! let base = pose_from_xyz_yaw(0.0, 0.0, 0.0, 0.0);
//! let camera_pose = map_from_camera(&base, 1.25);
//! // A box centred in the image, 3 m away: the object is 3 m ahead at camera height.
//! let object = back_project(&camera_pose, &camera, 0.5, 0.5, 3.0)?;
//! assert!((object.x - 3.0).abs() < 1e-12 && (object.z - 1.25).abs() < 1e-12);
//! // The STOP pose is ρ = 0.8 m back toward the robot, on the floor.
//! let stop = standoff(&object, &base.translation.vector.into(), &StandoffParams::default())?;
//! assert!((stop.x - 2.2).abs() < 1e-12 && stop.z == 0.0);
//! # Ok::<(), sstg_core::Error>(())
//! ```

pub mod camera;
pub mod categories;
pub mod depth;
mod error;
pub mod frames;
pub mod fsx;
pub mod fusion;
pub mod geometry;
pub mod ids;
pub mod ranking;
pub mod stats;
pub mod store;
pub mod text;
pub mod tf;

pub use error::{Error, Result};

/// Drops `value` on a thread of its own, so the caller goes on (and a process ends) without waiting for the
/// frees: for large maps and tables of many small allocations (a scene's corner graphs, a stage's rows),
/// which take a noticeable share of a short command's time to free. A process that exits first simply does
/// not free them.
pub fn drop_later<T: Send + 'static>(value: T) {
    // Without a thread the closure, and the value with it, is freed here.
    let _ = std::thread::Builder::new().name("sstg-drop".into()).spawn(move || drop(value));
}
