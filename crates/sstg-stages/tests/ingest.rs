//! The ingest stage on captures written here, byte by byte, with the capture convention's topics: pose
//! resolution through TF (static and interpolated dynamic), pairing by stamp, depth and colour encodings,
//! remappings, and damaged input (every problem named, everything readable kept).
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

mod common;

use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use sstg_core::frames::{base_from_optical, map_from_camera, pose_from_xyz_yaw};
use sstg_ros::bag::{BagWriter, Qos};
use sstg_ros::msg::{
    CameraInfo, CompressedImage, Header, Image, MapMetaData, OccupancyGrid, Point, Pose, PoseStamped, Quaternion,
    TfMessage, Time, TransformStamped,
};
use sstg_stages::ingest::{Capture, Output, Params, run};
use sstg_stages::navspace::{NavSource, NavSpace};

const T0: i64 = 1_767_225_600_000_000_000;
const W: u32 = 8;
const H: u32 = 6;

fn ts(stamp: i64, parent: &str, child: &str, iso: &Isometry3<f64>) -> TransformStamped {
    let (t, q) = (iso.translation.vector, iso.rotation);
    TransformStamped::new(stamp, parent, child, [t.x, t.y, t.z], [q.i, q.j, q.k, q.w])
}

/// How to write one view.
#[derive(Clone)]
struct ViewSpec {
    yaw_deg: f64,
    rgb_encoding: &'static str,
    depth_encoding: &'static str,
    /// /tf samples: (offset from the image stamp in ns, base x offset).
    tf: Vec<(i64, f64)>,
    depth: bool,
}

impl ViewSpec {
    fn plain(yaw_deg: f64) -> Self {
        Self { yaw_deg, rgb_encoding: "rgb8", depth_encoding: "16UC1", tf: vec![(0, 0.0)], depth: true }
    }
}

struct Topics {
    rgb: &'static str,
    node: &'static str,
}

const DEFAULT_TOPICS: Topics = Topics { rgb: "/camera/color/image_raw", node: "/survey/node" };

fn noise(seed: u64, n: usize) -> Vec<u8> {
    let mut s = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s as u8
        })
        .collect()
}

/// Writes a capture: nodes at (1 + 2k, 2, 0), their views as specified, images w × h.
fn write_capture(dir: &Path, nodes: &[Vec<ViewSpec>], topics: &Topics, size: (u32, u32)) -> std::path::PathBuf {
    let (w, h) = size;
    let mut bag = BagWriter::create(dir).unwrap();
    let t_node = bag.add_topic::<PoseStamped>(topics.node, Qos::reliable_volatile()).unwrap();
    let t_tf = bag.add_topic::<TfMessage>("/tf", Qos::reliable_volatile()).unwrap();
    let t_static = bag.add_topic::<TfMessage>("/tf_static", Qos::latched()).unwrap();
    let t_rgb = bag.add_topic::<Image>(topics.rgb, Qos::reliable_volatile()).unwrap();
    let t_depth = bag.add_topic::<Image>("/camera/aligned_depth_to_color/image_raw", Qos::reliable_volatile()).unwrap();
    let t_info = bag.add_topic::<CameraInfo>("/camera/color/camera_info", Qos::reliable_volatile()).unwrap();
    let t_map = bag.add_topic::<OccupancyGrid>("/map", Qos::latched()).unwrap();
    let statics = TfMessage {
        transforms: vec![
            ts(T0, "base_link", "camera_link", &Isometry3::translation(0.0, 0.0, 1.25)),
            ts(
                T0,
                "camera_link",
                "camera_color_optical_frame",
                &Isometry3::from_parts(Translation3::identity(), base_from_optical()),
            ),
        ],
    };
    bag.write(t_static, T0, &statics).unwrap();
    // A 24 × 12 m free map at 0.1 m from (-2, -4).
    let map = OccupancyGrid {
        header: Header::new(Time::from_ns(T0), "map"),
        info: MapMetaData {
            map_load_time: Time::from_ns(T0),
            resolution: 0.1,
            width: 240,
            height: 120,
            origin: Pose { position: Point { x: -2.0, y: -4.0, z: 0.0 }, orientation: Quaternion::default() },
        },
        data: vec![0; 240 * 120],
    };
    bag.write(t_map, T0, &map).unwrap();
    for (k, views) in nodes.iter().enumerate() {
        let (x, y) = (1.0 + 2.0 * k as f64, 2.0);
        let t = T0 + 1_000_000_000 + k as i64 * 3_000_000_000;
        let pose = Pose { position: Point { x, y, z: 0.0 }, orientation: Quaternion::default() };
        bag.write(t_node, t, &PoseStamped { header: Header::new(Time::from_ns(t), "map"), pose }).unwrap();
        for (v, spec) in views.iter().enumerate() {
            let stamp = t + 100_000_000 + v as i64 * 500_000_000;
            for &(dt, dx) in &spec.tf {
                let base = pose_from_xyz_yaw(x + dx, y, 0.0, spec.yaw_deg.to_radians());
                bag.write(t_tf, stamp + dt, &TfMessage { transforms: vec![ts(stamp + dt, "map", "base_link", &base)] })
                    .unwrap();
            }
            let header = Header::new(Time::from_ns(stamp), "camera_color_optical_frame");
            let rgb = noise(stamp as u64, (3 * w * h) as usize);
            let bpp = if spec.rgb_encoding == "mono8" { 1 } else { 3 };
            let img = Image {
                header: header.clone(),
                height: h,
                width: w,
                encoding: spec.rgb_encoding.into(),
                is_bigendian: 0,
                step: bpp * w,
                data: rgb[..(bpp * w * h) as usize].to_vec(),
            };
            bag.write(t_rgb, stamp, &img).unwrap();
            if spec.depth {
                let (data, bpp): (Vec<u8>, u32) = if spec.depth_encoding == "32FC1" {
                    (std::iter::repeat_n(2.5f32.to_le_bytes(), (w * h) as usize).flatten().collect(), 4)
                } else {
                    (std::iter::repeat_n(2500u16.to_le_bytes(), (w * h) as usize).flatten().collect(), 2)
                };
                let d = Image {
                    header: header.clone(),
                    height: h,
                    width: w,
                    encoding: spec.depth_encoding.into(),
                    is_bigendian: 0,
                    step: bpp * w,
                    data,
                };
                bag.write(t_depth, stamp, &d).unwrap();
            }
            let f = f64::from(w) / 2.0; // 90° hfov
            let info = CameraInfo {
                header,
                height: h,
                width: w,
                distortion_model: "plumb_bob".into(),
                k: [f, 0.0, f64::from(w) / 2.0 - 0.5, 0.0, f, f64::from(h) / 2.0 - 0.5, 0.0, 0.0, 1.0],
                ..Default::default()
            };
            bag.write(t_info, stamp, &info).unwrap();
        }
    }
    bag.finish().unwrap()
}

fn ingest(path: &Path, space: &NavSpace, params: &Params) -> Output {
    run(&[Capture { scene_id: common::SCENE, scene_index: 0, path }], space, params).unwrap()
}

fn four() -> Vec<ViewSpec> {
    (0..4).map(|v| ViewSpec::plain(f64::from(v) * 90.0)).collect()
}

#[test]
fn a_healthy_capture_becomes_nodes_views_and_frames() {
    let dir = tempfile::tempdir().unwrap();
    let mut second = four();
    second[1].rgb_encoding = "bgr8";
    second[2].depth_encoding = "32FC1";
    let bag = write_capture(&dir.path().join("bag"), &[four(), second], &DEFAULT_TOPICS, (W, H));
    // The navigable space from the capture's own /map.
    let out = ingest(&bag, &NavSpace::new(NavSource::Capture(bag.clone())), &Params::default());
    let r = &out.reports[0];
    assert!(r.problems.is_empty(), "{:?}", r.problems);
    assert_eq!((r.nodes, r.images, r.views), (2, 8, 8));
    assert_eq!(out.nodes.len(), 2);
    assert_eq!((out.nodes[1].x_m, out.nodes[1].y_m), (3.0, 2.0));
    assert_eq!(out.scenes[0].source, "robot_capture");
    assert!((out.scenes[0].navigable_area_m2.unwrap() - 24.0 * 12.0).abs() < 24.0 * 12.0 * 0.05);
    // View 1 of node 0: base at (1, 2) turned 90°, camera 1.25 m up, optical axis along +y.
    let v = out.views.iter().find(|v| v.node_id == 0 && v.view_index == 1).unwrap();
    let expect = map_from_camera(&pose_from_xyz_yaw(1.0, 2.0, 0.0, std::f64::consts::FRAC_PI_2), 1.25);
    assert!(
        (v.camera_x_m - 1.0).abs() < 1e-12 && (v.camera_y_m - 2.0).abs() < 1e-12 && (v.camera_z_m - 1.25).abs() < 1e-12
    );
    let q =
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(v.camera_qw, v.camera_qx, v.camera_qy, v.camera_qz));
    assert!(q.angle_to(&expect.rotation) < 1e-9);
    assert!((v.yaw_offset_deg - 90.0).abs() < 1e-9);
    assert_eq!((v.width, v.height, v.fx, v.cx), (W, H, 4.0, 3.5));
    assert!((v.hfov_deg - 90.0).abs() < 1e-9);
    // bgr8 is stored as rgb8; depth keeps its encoding.
    let f = out.frames.iter().find(|f| f.node_id == 1 && f.view_index == 1).unwrap();
    let sent = noise(f.stamp_ns as u64, (3 * W * H) as usize);
    assert_eq!(f.rgb_encoding.as_str(), "rgb8");
    assert_eq!(&f.rgb[..3], &[sent[2], sent[1], sent[0]]);
    let f32_frame = out.frames.iter().find(|f| f.node_id == 1 && f.view_index == 2).unwrap();
    assert_eq!(f32_frame.depth_encoding.as_str(), "32FC1");
    assert_eq!(sstg_stages::ingest::depth_metres(f32_frame).unwrap()[0], 2.5);
    let mm = out.frames.iter().find(|f| f.node_id == 0 && f.view_index == 0).unwrap();
    assert_eq!(sstg_stages::ingest::depth_metres(mm).unwrap()[0], 2.5);
}

#[test]
fn the_camera_pose_is_interpolated_at_the_image_stamp() {
    let dir = tempfile::tempdir().unwrap();
    let mut views = four();
    views[0].tf = vec![(-10_000_000, 0.0), (10_000_000, 0.2)];
    let bag = write_capture(&dir.path().join("bag"), &[views], &DEFAULT_TOPICS, (W, H));
    let out = ingest(&bag, &NavSpace::from_mesh(common::SCENE, common::split_floor()), &Params::default());
    let v = &out.views[0];
    assert!((v.camera_x_m - 1.1).abs() < 1e-9 && (v.base_x_m - 1.1).abs() < 1e-9, "{v:?}");
}

#[test]
fn every_unusable_view_is_named_and_the_rest_is_ingested() {
    let dir = tempfile::tempdir().unwrap();
    let mut views = four();
    views[0].rgb_encoding = "mono8";
    views[2].depth = false;
    views[3].depth_encoding = "8UC1";
    let mut last = four();
    // The last image's transform was sent 0.9 s before it and nothing after: beyond the 50 ms tolerance.
    last[3].tf = vec![(-900_000_000, 0.0)];
    let bag = write_capture(&dir.path().join("bag"), &[views, last], &DEFAULT_TOPICS, (W, H));
    let out = ingest(&bag, &NavSpace::from_mesh(common::SCENE, common::split_floor()), &Params::default());
    let r = &out.reports[0];
    assert_eq!(r.views, 4);
    assert_eq!(out.views.iter().filter(|v| v.node_id == 1).count(), 3);
    assert_eq!(
        out.views.iter().filter(|v| v.node_id == 0).map(|v| v.view_index).collect::<Vec<_>>(),
        [1],
        "a dropped view leaves a gap"
    );
    let dropped: Vec<(&str, usize)> = r.dropped.iter().map(|(k, v)| (k.as_str(), *v)).collect();
    assert_eq!(dropped, [("bad_colour_image", 1), ("no_depth", 2), ("no_transform", 1)]);
    let all = r.problems.join("\n");
    for needle in [
        "/camera/color/image_raw at 1767225601.100000000 s: encoding \"mono8\"; expected rgb8 or bgr8",
        "/camera/color/image_raw at 1767225605.600000000 s: transform map -> base_link is not known",
        "expected map -> base_link -> camera_color_optical_frame",
        "encoding \"8UC1\"; expected 16UC1 (millimetres) or 32FC1 (metres)",
        "no depth image on /camera/aligned_depth_to_color/image_raw",
    ] {
        assert!(all.contains(needle), "missing {needle:?} in:\n{all}");
    }
}

#[test]
fn remapped_topics_and_a_missing_node_topic() {
    let dir = tempfile::tempdir().unwrap();
    let topics = Topics { rgb: "/cam/rgb", node: "/robot/waypoint" };
    let bag = write_capture(&dir.path().join("bag"), &[four()], &topics, (W, H));
    let space = NavSpace::from_mesh(common::SCENE, common::split_floor());
    let out = ingest(&bag, &space, &Params::default());
    assert_eq!(out.views.len(), 0);
    assert!(
        out.reports[0].problems.iter().any(|p| p.contains("no /survey/node message")),
        "{:?}",
        out.reports[0].problems
    );
    let mut p = Params::default();
    p.topics.rgb = "/cam/rgb".into();
    p.topics.node = "/robot/waypoint".into();
    let out = ingest(&bag, &space, &p);
    assert_eq!(out.views.len(), 4);
    assert!(out.reports[0].problems.is_empty());
}

#[test]
fn compressed_colour_images_are_kept_as_sent() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("bag");
    // A capture with PNG colour on the compressed topic.
    let mut bag = BagWriter::create(&out_dir).unwrap();
    let t_node = bag.add_topic::<PoseStamped>("/survey/node", Qos::reliable_volatile()).unwrap();
    let t_static = bag.add_topic::<TfMessage>("/tf_static", Qos::latched()).unwrap();
    let t_rgb =
        bag.add_topic::<CompressedImage>("/camera/color/image_raw/compressed", Qos::reliable_volatile()).unwrap();
    let t_depth = bag.add_topic::<Image>("/camera/aligned_depth_to_color/image_raw", Qos::reliable_volatile()).unwrap();
    let t_info = bag.add_topic::<CameraInfo>("/camera/color/camera_info", Qos::reliable_volatile()).unwrap();
    // A static map -> base_link too: a robot standing still.
    let statics = TfMessage {
        transforms: vec![
            ts(T0, "map", "base_link", &Isometry3::translation(1.0, 2.0, 0.0)),
            ts(
                T0,
                "base_link",
                "camera_color_optical_frame",
                &Isometry3::from_parts(Translation3::new(0.0, 0.0, 1.25), base_from_optical()),
            ),
        ],
    };
    bag.write(t_static, T0, &statics).unwrap();
    let t = T0 + 1_000_000_000;
    bag.write(t_node, t, &PoseStamped { header: Header::new(Time::from_ns(t), "map"), ..Default::default() }).unwrap();
    let mut png_bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut png_bytes, W, H);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().unwrap();
        wr.write_image_data(&noise(1, (3 * W * H) as usize)).unwrap();
    }
    let s = t + 100;
    let header = Header::new(Time::from_ns(s), "camera_color_optical_frame");
    bag.write(
        t_rgb,
        s,
        &CompressedImage {
            header: header.clone(),
            format: "rgb8; png compressed bgr8".into(),
            data: png_bytes.clone(),
        },
    )
    .unwrap();
    let bad = CompressedImage {
        header: Header::new(Time::from_ns(s + 1_000_000_000), "camera_color_optical_frame"),
        format: "jpeg".into(),
        data: vec![1, 2, 3],
    };
    bag.write(t_rgb, s + 1_000_000_000, &bad).unwrap();
    let depth = Image {
        header: header.clone(),
        height: H,
        width: W,
        encoding: "16UC1".into(),
        is_bigendian: 0,
        step: 2 * W,
        data: vec![0; (2 * W * H) as usize],
    };
    bag.write(t_depth, s, &depth).unwrap();
    let info = CameraInfo {
        header,
        height: H,
        width: W,
        k: [4.0, 0.0, 3.5, 0.0, 4.0, 2.5, 0.0, 0.0, 1.0],
        ..Default::default()
    };
    bag.write(t_info, s, &info).unwrap();
    let path = bag.finish().unwrap();
    let out = ingest(&path, &NavSpace::from_mesh(common::SCENE, common::split_floor()), &Params::default());
    assert_eq!(out.views.len(), 1);
    assert_eq!((out.frames[0].rgb_encoding.as_str(), &out.frames[0].rgb), ("png", &png_bytes));
    assert!(
        out.reports[0].problems.iter().any(|p| p.contains("the JPEG does not decode")),
        "{:?}",
        out.reports[0].problems
    );
    assert_eq!(out.reports[0].dropped.get("bad_colour_image"), Some(&1));
}

#[test]
fn a_truncated_capture_keeps_its_complete_chunks() {
    let dir = tempfile::tempdir().unwrap();
    // 30 nodes of 64 × 48 noise: about 1.9 MB of messages, two 1 MiB chunks.
    let nodes: Vec<Vec<ViewSpec>> = (0..30).map(|_| four()).collect();
    let bag = write_capture(&dir.path().join("bag"), &nodes, &DEFAULT_TOPICS, (64, 48));
    let file = std::fs::read_dir(&bag)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "mcap"))
        .unwrap();
    let bytes = std::fs::read(&file).unwrap();
    let space = NavSpace::from_mesh(common::SCENE, common::split_floor());
    let whole = ingest(&bag, &space, &Params::default());
    assert_eq!(whole.views.len(), 120);
    std::fs::write(&file, &bytes[..bytes.len() * 3 / 4]).unwrap();
    let cut = ingest(&bag, &space, &Params::default());
    let n = cut.views.len();
    assert!(n > 0 && n < 120, "{n} views from the first chunk");
    assert_eq!(cut.views[..], whole.views[..n], "what was read is what the whole file gives");
    let problems = cut.reports[0].problems.join("\n");
    assert!(problems.contains("truncated") && problems.contains(&file.display().to_string()), "{problems}");
    // Damage in the first chunk, where /map is: the error names the damage, not a missing /map.
    let mut bad = bytes.clone();
    bad[200] ^= 0xff;
    std::fs::write(&file, &bad).unwrap();
    let e = sstg_stages::navspace::map_from_capture(&bag).unwrap_err().to_string();
    assert!(e.contains("no /map message could be read") && e.contains("reading stopped here"), "{e}");
}

/// Broken poses and merged nodes are problems, named, not silently ingested.
#[test]
fn non_finite_transforms_and_merged_nodes_are_problems() {
    let dir = tempfile::tempdir().unwrap();
    let space = NavSpace::from_mesh(common::SCENE, common::split_floor());
    // A NaN in /tf: that transform is refused (named); the view it would have placed takes the pose TF
    // interpolates between its neighbours' samples, as tf2 would, and no NaN reaches a row.
    let mut views = four();
    views[1].tf = vec![(0, f64::NAN)];
    let bag = write_capture(&dir.path().join("nan"), &[views], &DEFAULT_TOPICS, (W, H));
    let out = ingest(&bag, &space, &Params::default());
    assert!(out.views.iter().all(|v| v.camera_x_m.is_finite() && v.base_x_m.is_finite() && v.camera_qw.is_finite()));
    let problems = &out.reports[0].problems;
    assert!(problems.iter().any(|p| p.contains("/tf at") && p.contains("not finite")), "{problems:?}");
    // Eight views under one node: a lost /survey/node merged two nodes.
    let eight: Vec<ViewSpec> = four().into_iter().chain(four()).collect();
    let bag = write_capture(&dir.path().join("eight"), &[eight], &DEFAULT_TOPICS, (W, H));
    let out = ingest(&bag, &space, &Params::default());
    let problems = &out.reports[0].problems;
    assert!(problems.iter().any(|p| p.contains("node 0: 8 views") && p.contains("/survey/node")), "{problems:?}");
    // With the check off (a robot whose nodes have other views), the same capture has no problem.
    let out = ingest(&bag, &space, &Params { views_per_node: 0, ..Params::default() });
    assert!(out.reports[0].problems.is_empty(), "{:?}", out.reports[0].problems);
    // Two views at one yaw offset.
    let twice: Vec<ViewSpec> = [0.0, 0.0, 180.0, 270.0].into_iter().map(ViewSpec::plain).collect();
    let bag = write_capture(&dir.path().join("twice"), &[twice], &DEFAULT_TOPICS, (W, H));
    let out = ingest(&bag, &space, &Params::default());
    let problems = &out.reports[0].problems;
    assert!(problems.iter().any(|p| p.contains("two views at yaw offset 0.0")), "{problems:?}");
}

/// `nodes = "trajectory"`: on a stop-and-turn capture the map → base track gives the nodes and views
/// `/survey/node` gives, also with no node topic at all; a robot driving straight gives a node every
/// `trajectory.spacing_m` of path with one view, and its other images are counted, not lost silently.
#[test]
fn nodes_from_the_trajectory() {
    use sstg_stages::trajectory::NodeSource;
    let dir = tempfile::tempdir().unwrap();
    let space = NavSpace::from_mesh(common::SCENE, common::split_floor());
    let trajectory = Params { nodes: NodeSource::Trajectory, ..Params::default() };
    let bag = write_capture(&dir.path().join("stops"), &[four(), four(), four()], &DEFAULT_TOPICS, (W, H));
    let by_topic = ingest(&bag, &space, &Params::default());
    let by_track = ingest(&bag, &space, &trajectory);
    assert!(by_track.reports[0].problems.is_empty(), "{:?}", by_track.reports[0].problems);
    assert_eq!(by_track.nodes, by_topic.nodes);
    assert_eq!(by_track.views, by_topic.views);
    assert_eq!(by_track.frames, by_topic.frames);
    // No node topic (the recording names it otherwise): topic mode names the fix, trajectory mode does not need it.
    let unnamed = Topics { rgb: DEFAULT_TOPICS.rgb, node: "/unused" };
    let bag = write_capture(&dir.path().join("no_node"), &[four(), four(), four()], &unnamed, (W, H));
    let problems = ingest(&bag, &space, &Params::default()).reports[0].problems.join("\n");
    assert!(problems.contains("ingest.nodes = \"trajectory\""), "{problems}");
    let out = ingest(&bag, &space, &trajectory);
    assert!(out.reports[0].problems.is_empty(), "{:?}", out.reports[0].problems);
    assert_eq!(out.views, by_topic.views);
    // Driving: ten images 0.25 m apart, all facing +x: nodes at 0, 1 and 2 m of path, one view each.
    let drive: Vec<ViewSpec> =
        (0..10).map(|i| ViewSpec { tf: vec![(0, 0.25 * f64::from(i))], ..ViewSpec::plain(0.0) }).collect();
    let bag = write_capture(&dir.path().join("drive"), &[drive], &unnamed, (W, H));
    let out = ingest(&bag, &space, &trajectory);
    let r = &out.reports[0];
    assert!(r.problems.is_empty(), "{:?}", r.problems);
    let xs: Vec<f64> = out.nodes.iter().map(|n| n.x_m).collect();
    assert_eq!(xs, vec![1.0, 2.0, 3.0]);
    assert_eq!(out.views.iter().map(|v| (v.node_id, v.view_index)).collect::<Vec<_>>(), vec![(0, 0), (1, 0), (2, 0)]);
    assert_eq!((r.images, r.views, r.dropped.get("between_offsets").copied()), (10, 3, Some(7)));
}
