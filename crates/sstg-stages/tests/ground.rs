//! The ground stage on hand-built views whose answers can be worked out on paper.
#![allow(clippy::unwrap_used)]

mod common;

use common::{SCENE, detection, node, split_floor, view};
use sstg_stages::ground::{self, Inputs, Params, run};
use sstg_stages::navspace::NavSpace;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-6
}

/// Base at the origin, box centre (0.5, 0.5), depth 2 m, one view per direction. Yaw 0/90/180/270° faces
/// +x/+y/−x/−y, so the object is 2 m that way at 1.25 m and the STOP 0.8 m back toward the base, on the floor,
/// facing the object; the path from the source is the 1.2 m straight line.
#[test]
fn one_detection_in_each_of_the_four_view_directions() {
    let mut views = Vec::new();
    let mut frames = Vec::new();
    let mut dets = Vec::new();
    for k in 0..4u32 {
        let (v, f) = view(0, k, 0.0, 0.0, f64::from(k) * 90.0, 2.0);
        views.push(v);
        frames.push(f);
        dets.push(detection(0, k, i64::from(k), "chair", 0.9, 0.5, 0.5));
    }
    let nodes = [node(0, 0.0, 0.0)];
    let inputs = Inputs { nodes: &nodes, views: &views, frames: ground::Frames::Rows(&frames), detections: &dets };
    let out = run(&inputs, &NavSpace::from_mesh(SCENE, split_floor()), &Params::default()).unwrap();
    assert_eq!(out.candidates.len(), 4);
    for (k, c) in out.candidates.iter().enumerate() {
        let yaw = (k as f64 * 90.0).to_radians();
        let (dx, dy) = (yaw.cos(), yaw.sin());
        assert_eq!(c.status.as_str(), "ok", "view {k}");
        assert!(close(c.depth_m.unwrap(), 2.0));
        assert!(close(c.object_x_m.unwrap(), 2.0 * dx) && close(c.object_y_m.unwrap(), 2.0 * dy), "view {k}: {c:?}");
        assert!(close(c.object_z_m.unwrap(), 1.25));
        assert!(close(c.stop_x_m.unwrap(), 1.2 * dx) && close(c.stop_y_m.unwrap(), 1.2 * dy), "view {k}: {c:?}");
        assert!(close(c.stop_z_m.unwrap(), 0.0));
        let yaw_err = sstg_core::frames::wrap_angle(c.stop_yaw_rad.unwrap() - yaw);
        assert!(yaw_err.abs() < 1e-9, "the STOP faces the object");
        assert!((c.source_geodesic_m.unwrap() - 1.2).abs() < 1e-6);
        assert_eq!((c.source_x_m, c.source_y_m), (0.0, 0.0));
    }
}

/// Off-centre boxes: u = 0.75 in a 90° camera is tan⁻¹(0.5) to the right, so at depth 2 m the object is
/// 1 m to the right of the optical axis; v = 0.25 puts it 1 m above the camera.
#[test]
fn off_centre_boxes_move_the_estimate_as_the_pinhole_says() {
    let (v, f) = view(0, 0, 0.0, 0.0, 0.0, 2.0);
    let nodes = [node(0, 0.0, 0.0)];
    let d = [detection(0, 0, 0, "sofa", 0.9, 0.75, 0.25)];
    let inputs = Inputs { nodes: &nodes, views: &[v], frames: ground::Frames::Rows(&[f]), detections: &d };
    let c = &run(&inputs, &NavSpace::from_mesh(SCENE, split_floor()), &Params::default()).unwrap().candidates[0];
    // Facing +x, right is −y.
    assert!(
        close(c.object_x_m.unwrap(), 2.0) && close(c.object_y_m.unwrap(), -1.0) && close(c.object_z_m.unwrap(), 2.25),
        "{c:?}"
    );
}

/// Each way a detection can fail to become a candidate gets its status, and nothing is dropped.
#[test]
fn every_failure_has_its_status() {
    let mut views = Vec::new();
    let mut frames = Vec::new();
    let mut add = |node: u32, x: f64, depth: f32| {
        let (v, f) = view(node, 0, x, 0.0, 0.0, depth);
        views.push(v);
        frames.push(f);
    };
    add(0, 0.0, 0.0); // no valid depth
    add(1, 0.0, 2.0); // source node at (2, 0): the object sits on it
    add(2, 9.5, 5.0); // the standoff lands 3.7 m outside the floor
    add(3, 4.0, 3.0); // the STOP is across the wall
    add(4, 0.0, 2.0); // fine
    let nodes = [node(0, 0.0, 0.0), node(1, 2.0, 0.0), node(2, 9.5, 0.0), node(3, 4.0, 0.0), node(4, 0.0, 0.0)];
    let mut dets: Vec<_> = (0..5).map(|n| detection(n, 0, 0, "bed", 0.8, 0.5, 0.5)).collect();
    dets.push(detection(4, 1, 3, "bed", 0.8, 0.5, 0.5)); // node 4 has no view 3
    let inputs = Inputs { nodes: &nodes, views: &views, frames: ground::Frames::Rows(&frames), detections: &dets };
    let out = run(&inputs, &NavSpace::from_mesh(SCENE, split_floor()), &Params::default()).unwrap();
    let statuses: Vec<&str> = out.candidates.iter().map(|c| c.status.as_str()).collect();
    assert_eq!(statuses, ["no_depth", "degenerate_direction", "snap_failed", "unreachable", "ok", "no_view"]);
    let ids: Vec<u32> = out.candidates.iter().map(|c| c.candidate_id).collect();
    assert_eq!(ids, [0, 1, 2, 3, 4, 5]);
    assert!(out.candidates[3].stop_x_m.unwrap() > 5.1, "the unreachable STOP is recorded");
}

#[test]
fn two_detectors_need_a_choice() {
    let (v, f) = view(0, 0, 0.0, 0.0, 0.0, 2.0);
    let nodes = [node(0, 0.0, 0.0)];
    let mut other = detection(0, 1, 0, "bed", 0.8, 0.5, 0.5);
    other.backend = "replay".into();
    let d = [detection(0, 0, 0, "bed", 0.8, 0.5, 0.5), other];
    let inputs = Inputs {
        nodes: &nodes,
        views: std::slice::from_ref(&v),
        frames: ground::Frames::Rows(std::slice::from_ref(&f)),
        detections: &d,
    };
    let space = NavSpace::from_mesh(SCENE, split_floor());
    let err = run(&inputs, &space, &Params::default()).unwrap_err().to_string();
    assert!(err.contains("2 backends") && err.contains("hand, replay"), "{err}");
    let out = run(&inputs, &space, &Params { backend: "replay".into(), ..Params::default() }).unwrap();
    assert_eq!(out.candidates.len(), 1);
    assert_eq!(out.candidates[0].det_index, 1);
}
