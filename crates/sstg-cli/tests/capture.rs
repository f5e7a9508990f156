//! `sstg capture check` on the embedded survey (ingest can map it) and on a recording laid out as a
//! RealSense-on-Nav2 robot writes it (other topic names, bgr8 colour, 32FC1 depth, base_footprint, no
//! /survey/node): every difference is named, with the --set lines that fix the names.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

mod common;

use std::path::Path;

use common::{p, sstg, text};
use sstg_ros::bag::{BagWriter, Qos};
use sstg_ros::msg::{self, Header, Time};

fn tf(parent: &str, child: &str, ns: i64, x: f64) -> msg::TransformStamped {
    msg::TransformStamped {
        header: Header::new(Time::from_ns(ns), parent),
        child_frame_id: child.into(),
        transform: msg::Transform {
            translation: msg::Vector3 { x, y: 0.0, z: 0.0 },
            rotation: msg::Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
        },
    }
}

/// A RealSense-style recording: `depth` values in metres written with `depth_encoding`.
fn foreign_bag(dir: &Path, depth_encoding: &str, with_camera: bool) -> std::path::PathBuf {
    let out = dir.join(format!("robot-{depth_encoding}-{with_camera}"));
    let mut w = BagWriter::create(&out).unwrap();
    let q = Qos::reliable_volatile();
    let t_static = w.add_topic::<msg::TfMessage>("/tf_static", Qos::latched()).unwrap();
    let t_tf = w.add_topic::<msg::TfMessage>("/tf", q).unwrap();
    let optical = "camera_color_optical_frame";
    w.write(
        t_static,
        0,
        &msg::TfMessage {
            transforms: vec![tf("base_footprint", "camera_link", 0, 0.1), tf("camera_link", optical, 0, 0.0)],
        },
    )
    .unwrap();
    let cam = if with_camera {
        let colour = w.add_topic::<msg::Image>("/camera/camera/color/image_raw", q).unwrap();
        let depth = w.add_topic::<msg::Image>("/camera/camera/aligned_depth_to_color/image_raw", q).unwrap();
        let info = w.add_topic::<msg::CameraInfo>("/camera/camera/color/camera_info", q).unwrap();
        Some((colour, depth, info))
    } else {
        None
    };
    for i in 0..10i64 {
        let ns = 1_000_000_000 + i * 100_000_000;
        w.write(
            t_tf,
            ns,
            &msg::TfMessage {
                transforms: vec![tf("map", "odom", ns, 0.0), tf("odom", "base_footprint", ns, 0.1 * i as f64)],
            },
        )
        .unwrap();
        let Some((colour, depth, info)) = cam else { continue };
        let header = Header::new(Time::from_ns(ns), optical);
        let image = msg::Image {
            header: header.clone(),
            height: 4,
            width: 4,
            encoding: "bgr8".into(),
            is_bigendian: 0,
            step: 12,
            data: vec![128; 48],
        };
        w.write(colour, ns, &image).unwrap();
        let data: Vec<u8> = match depth_encoding {
            "32FC1" => (0..16).flat_map(|_| 2.0f32.to_le_bytes()).collect(),
            _ => (0..16).flat_map(|_| 2u16.to_le_bytes()).collect(), // 2 "millimetres": metres written as 16UC1
        };
        let step = if depth_encoding == "32FC1" { 16 } else { 8 };
        let d = msg::Image {
            header: header.clone(),
            height: 4,
            width: 4,
            encoding: depth_encoding.into(),
            is_bigendian: 0,
            step,
            data,
        };
        w.write(depth, ns, &d).unwrap();
        let k = [3.0, 0.0, 2.0, 0.0, 3.0, 2.0, 0.0, 0.0, 1.0];
        w.write(info, ns, &msg::CameraInfo { header, height: 4, width: 4, k, ..Default::default() }).unwrap();
    }
    w.finish().unwrap()
}

#[test]
fn the_embedded_survey_passes() {
    let dir = tempfile::tempdir().unwrap();
    let (w, c) = (dir.path().join("w"), dir.path().join("c"));
    let o = sstg(&["world", "generate", "--preset", "minival", "--scenes", "1", "--seed", "5", "--out", p(&w)]);
    assert!(o.status.success(), "{}", text(&o));
    let o = sstg(&["world", "survey", "--world", p(&w), "--out", p(&c), "--scale", "0.05"]);
    assert!(o.status.success(), "{}", text(&o));
    let scene = std::fs::read_dir(&c).unwrap().next().unwrap().unwrap().path();
    let o = sstg(&["capture", "check", p(&scene)]);
    let out = text(&o);
    assert!(o.status.success(), "{out}");
    assert!(out.contains("ok: ingest can map this recording") && out.contains("ingest keeps"), "{out}");
    assert!(out.contains("map -> base_link: map -> base_link") || out.contains("map -> base_link: map"), "{out}");
}

#[test]
fn a_robot_layout_is_named_difference_by_difference_with_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let bag = foreign_bag(dir.path(), "32FC1", true);
    let o = sstg(&["capture", "check", p(&bag)]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(2), "{out}");
    for want in [
        "/camera/camera/color/image_raw",
        "bgr8",
        "10.00",
        "--set topics.camera_info=/camera/camera/color/camera_info",
        "--set topics.depth=/camera/camera/aligned_depth_to_color/image_raw",
        "--set topics.rgb=/camera/camera/color/image_raw",
        "--set base_frame=base_footprint",
        "--set ingest.topics.rgb=/camera/camera/color/image_raw",
        "map -> base_link: missing",
        "no geometry_msgs/msg/PoseStamped messages on /survey/node",
        "map -> camera_color_optical_frame: map -> odom -> base_footprint -> camera_link -> camera_color_optical_frame",
    ] {
        assert!(out.contains(want), "{want:?} in\n{out}");
    }
    // With the suggested settings only the node convention is left, and nodes from the trajectory are the fix.
    let mut args = vec![
        "capture",
        "check",
        p(&bag),
        "--set",
        "topics.rgb=/camera/camera/color/image_raw",
        "--set",
        "topics.depth=/camera/camera/aligned_depth_to_color/image_raw",
        "--set",
        "topics.camera_info=/camera/camera/color/camera_info",
        "--set",
        "base_frame=base_footprint",
    ];
    let o = sstg(&args);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(2), "{out}");
    assert!(out.contains("map -> base_footprint: map -> odom -> base_footprint"), "{out}");
    assert!(out.contains("1 problems") && out.contains("/survey/node"), "{out}");
    assert!(out.contains("likely fix") && out.contains("--set nodes=trajectory"), "{out}");
    assert!(out.contains("depth 32FC1: median 2"), "{out}");
    args.extend(["--set", "nodes=trajectory"]);
    let o = sstg(&args);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}

#[test]
fn metres_in_a_millimetre_encoding_and_a_recording_without_cameras_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let bag = foreign_bag(dir.path(), "16UC1", true);
    let o =
        sstg(&["capture", "check", p(&bag), "--set", "topics.depth=/camera/camera/aligned_depth_to_color/image_raw"]);
    assert!(text(&o).contains("these look like metres"), "{}", text(&o));
    let bag = foreign_bag(dir.path(), "32FC1", false);
    let o = sstg(&["capture", "check", p(&bag)]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(2), "{out}");
    assert!(out.contains("no camera topics") && out.contains("map -> odom"), "{out}");
    let o = sstg(&["capture", "check", p(&dir.path().join("nothing.mcap"))]);
    assert!(!o.status.success() && text(&o).contains("nothing.mcap"), "{}", text(&o));
}

/// A frame with two parents in `/tf_static`, and a cycle: tf2 warns of both, and so do check and ingest (exit 2),
/// where they used to re-parent every camera silently.
#[test]
fn a_frame_with_two_parents_and_a_cycle_are_problems() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("two-parents");
    let mut w = BagWriter::create(&out).unwrap();
    let t_static = w.add_topic::<msg::TfMessage>("/tf_static", Qos::latched()).unwrap();
    let transforms = vec![
        tf("base_link", "camera_link", 0, 0.1),
        tf("camera_link", "camera_color_optical_frame", 0, 0.0),
        tf("head_link", "camera_link", 0, 0.2),
        tf("arm_a", "arm_b", 0, 0.0),
        tf("arm_b", "arm_a", 0, 0.0),
    ];
    w.write(t_static, 0, &msg::TfMessage { transforms }).unwrap();
    let bag = w.finish().unwrap();
    let o = sstg(&["capture", "check", p(&bag)]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(2), "{out}");
    assert!(out.contains("frame camera_link has 2 parents (base_link, head_link)"), "{out}");
    assert!(out.contains("the transforms form a cycle through arm_a, arm_b"), "{out}");
    let nav = format!("map:{}/../../data/maps/willow/willow.yaml", env!("CARGO_MANIFEST_DIR"));
    let o = sstg(&["stage", "ingest", "--capture", p(&bag), "--out", p(&dir.path().join("run")), "--nav", &nav]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(2), "{out}");
    assert!(out.contains("frame camera_link has two parents, base_link and head_link"), "{out}");
    assert!(out.contains("transform arm_b -> arm_a closes a cycle"), "{out}");
}

/// A survey node 10⁹ m from the map is a pose error: ingest names it (exit 2) instead of mapping from it.
#[test]
fn a_node_far_outside_the_map_is_a_problem() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("far");
    let mut w = BagWriter::create(&out).unwrap();
    let t_node = w.add_topic::<msg::PoseStamped>("/survey/node", Qos::reliable_volatile()).unwrap();
    let pose = msg::PoseStamped {
        header: Header::new(Time::from_ns(1_000_000_000), "map"),
        pose: msg::Pose {
            position: msg::Point { x: 1e9, y: 2.0, z: 0.0 },
            orientation: msg::Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
        },
    };
    w.write(t_node, 1_000_000_000, &pose).unwrap();
    let bag = w.finish().unwrap();
    let nav = format!("map:{}/../../data/maps/willow/willow.yaml", env!("CARGO_MANIFEST_DIR"));
    let o = sstg(&["stage", "ingest", "--capture", p(&bag), "--out", p(&dir.path().join("run")), "--nav", &nav]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(2), "{out}");
    assert!(out.contains("node 0 at (1000000000.0, 2.0) m lies 1.000e9 m outside the map"), "{out}");
}

/// A depth stream of zeros (a camera whose emitter was off) is a problem for check, not "ok".
#[test]
fn depth_with_no_valid_pixel_is_a_problem() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = BagWriter::create(&dir.path().join("zeros")).unwrap();
    let t_depth =
        w.add_topic::<msg::Image>("/camera/aligned_depth_to_color/image_raw", Qos::reliable_volatile()).unwrap();
    for i in 0..3i64 {
        let ns = 1_000_000_000 + i * 100_000_000;
        let header = Header::new(Time::from_ns(ns), "camera_color_optical_frame");
        let d = msg::Image {
            header,
            height: 4,
            width: 4,
            encoding: "16UC1".into(),
            is_bigendian: 0,
            step: 8,
            data: vec![0; 32],
        };
        w.write(t_depth, ns, &d).unwrap();
    }
    let bag = w.finish().unwrap();
    let o = sstg(&["capture", "check", p(&bag)]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(2), "{out}");
    assert!(
        out.contains("none of the 3 depth images on /camera/aligned_depth_to_color/image_raw has a valid pixel"),
        "{out}"
    );
}
