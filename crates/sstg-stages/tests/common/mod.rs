//! Hand-built inputs shared by the stage tests.
#![allow(dead_code, clippy::unwrap_used)]

use sstg_core::frames::{map_from_camera, pose_from_xyz_yaw};
use sstg_nav::NavMesh;
use sstg_nav::build::floorplan::{Floor, FloorPlan, FloorPlanParams};
use sstg_tables::detections::DetectionRow;
use sstg_tables::frames::FrameRow;
use sstg_tables::nodes::NodeRow;
use sstg_tables::views::ViewRow;

pub const SCENE: &str = "hand-0";

/// A 20 × 20 m floor around the origin, cut in two by a wall at x ∈ [4.9, 5.1] (two islands).
pub fn split_floor() -> NavMesh {
    let square = vec![[-10.0, -10.0], [10.0, -10.0], [10.0, 10.0], [-10.0, 10.0]];
    let wall = vec![[4.9, -11.0], [5.1, -11.0], [5.1, 11.0], [4.9, 11.0]];
    FloorPlan::single(Floor { z_m: 0.0, outer: square, holes: vec![wall] }).build(&FloorPlanParams::default()).unwrap()
}

pub fn node(id: u32, x: f64, y: f64) -> NodeRow {
    NodeRow {
        scene_id: SCENE.into(),
        node_id: id,
        x_m: x,
        y_m: y,
        z_m: 0.0,
        yaw_rad: 0.0,
        floor: 0,
        source: "hand".into(),
        sampling_seed: None,
    }
}

/// An 8 × 8 view at 90° from the base at (x, y) with yaw `yaw_deg`, camera 1.25 m up; uniform depth `depth_m`
/// (32FC1).
pub fn view(node: u32, index: u32, x: f64, y: f64, yaw_deg: f64, depth_m: f32) -> (ViewRow, FrameRow) {
    let base = pose_from_xyz_yaw(x, y, 0.0, yaw_deg.to_radians());
    let cam = map_from_camera(&base, 1.25);
    let (w, h) = (8u32, 8u32);
    let f = 4.0; // W / (2 tan 45°)
    let v = ViewRow {
        scene_id: SCENE.into(),
        node_id: node,
        view_index: index,
        yaw_offset_deg: yaw_deg,
        stamp_ns: i64::from(node) * 1_000 + i64::from(index),
        base_x_m: x,
        base_y_m: y,
        base_z_m: 0.0,
        base_yaw_rad: yaw_deg.to_radians(),
        camera_x_m: cam.translation.x,
        camera_y_m: cam.translation.y,
        camera_z_m: cam.translation.z,
        camera_qx: cam.rotation.i,
        camera_qy: cam.rotation.j,
        camera_qz: cam.rotation.k,
        camera_qw: cam.rotation.w,
        width: w,
        height: h,
        fx: f,
        fy: f,
        cx: 3.5,
        cy: 3.5,
        hfov_deg: 90.0,
        frame_id: "camera_color_optical_frame".into(),
        epoch: 1,
    };
    let depth: Vec<u8> = std::iter::repeat_n(depth_m.to_le_bytes(), (w * h) as usize).flatten().collect();
    let fr = FrameRow {
        scene_id: SCENE.into(),
        node_id: node,
        view_index: index,
        stamp_ns: v.stamp_ns,
        rgb_encoding: sstg_tables::frames::RgbEncoding::Rgb8,
        rgb_width: w,
        rgb_height: h,
        rgb: vec![0; (3 * w * h) as usize],
        depth_encoding: sstg_tables::frames::DepthEncoding::M32,
        depth_width: w,
        depth_height: h,
        depth,
    };
    (v, fr)
}

/// A kept detection with its box centred at (u, v).
pub fn detection(node: u32, det: u32, view: i64, category: &str, confidence: f64, u: f64, v: f64) -> DetectionRow {
    DetectionRow {
        scene_id: SCENE.into(),
        node_id: node,
        backend: "hand".into(),
        det_index: det,
        status: sstg_tables::detections::Status::Ok,
        view_index: Some(view),
        category: Some(category.into()),
        confidence: Some(confidence),
        x1: Some(u - 0.05),
        y1: Some(v - 0.05),
        x2: Some(u + 0.05),
        y2: Some(v + 0.05),
        scaled_from_1000: false,
    }
}

/// Every file under `dir`, by its path relative to `dir`, with its bytes.
pub fn files(dir: &std::path::Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    sstg_core::fsx::read_tree(dir).unwrap()
}

/// Copies the directory tree `from` to `to`.
pub fn copy_tree(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let target = to.join(p.file_name().unwrap());
        if p.is_dir() { copy_tree(&p, &target) } else { std::fs::copy(&p, &target).map(|_| ()).unwrap() }
    }
}
