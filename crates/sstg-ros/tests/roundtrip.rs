//! CDR byte layout against the worked example of ROS2.md §A.4, message round trips, and a bag read back.
#![allow(clippy::unwrap_used)]

use sstg_ros::bag::{BagWriter, Qos};
use sstg_ros::msg::*;

/// ROS2.md §A.4 (rosbags output): PoseStamped with stamp (1, 2) and frame "odom" is 84 bytes, with 3 bytes of
/// padding after the string so the first f64 starts at absolute offset 28; with "map" no padding: 76 bytes.
#[test]
fn pose_stamped_matches_the_rosbags_bytes() {
    let mut m = PoseStamped { header: Header::new(Time { sec: 1, nanosec: 2 }, "odom"), pose: Pose::identity() };
    m.pose.position.x = 1.5;
    let b = m.encode();
    assert_eq!(b.len(), 84);
    assert_eq!(&b[..21], &[0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 5, 0, 0, 0, b'o', b'd', b'o', b'm', 0]);
    assert_eq!(&b[21..24], &[0, 0, 0]);
    assert_eq!(f64::from_le_bytes(b[28..36].try_into().unwrap()), 1.5);
    m.header.frame_id = "map".into();
    assert_eq!(m.encode().len(), 76);
    assert_eq!(PoseStamped::decode(&m.encode()).unwrap(), m);
}

#[test]
fn every_message_round_trips() {
    let header = Header::new(Time::from_ns(1_700_000_000_123_456_789), "camera_color_optical_frame");
    let tf = TfMessage {
        transforms: vec![TransformStamped {
            header: Header::new(Time::from_ns(5), "map"),
            child_frame_id: "base_link".into(),
            transform: Transform {
                translation: Vector3 { x: 1.0, y: 2.0, z: 3.0 },
                rotation: Quaternion::from_yaw(0.5),
            },
        }],
    };
    assert_eq!(TfMessage::decode(&tf.encode()).unwrap(), tf);
    let img = Image {
        header: header.clone(),
        height: 2,
        width: 3,
        encoding: "16UC1".into(),
        is_bigendian: 0,
        step: 6,
        data: (0..12).collect(),
    };
    assert_eq!(Image::decode(&img.encode()).unwrap(), img);
    let ci = CameraInfo {
        header: header.clone(),
        height: 90,
        width: 160,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [80.0, 0.0, 79.5, 0.0, 80.0, 44.5, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [80.0, 0.0, 79.5, 0.0, 0.0, 80.0, 44.5, 0.0, 0.0, 0.0, 1.0, 0.0],
        binning_x: 0,
        binning_y: 0,
        roi: RegionOfInterest::default(),
    };
    assert_eq!(CameraInfo::decode(&ci.encode()).unwrap(), ci);
    let grid = OccupancyGrid {
        header: Header::new(Time::default(), "map"),
        info: MapMetaData {
            map_load_time: Time::default(),
            resolution: 0.05,
            width: 2,
            height: 2,
            origin: Pose::identity(),
        },
        data: vec![0, 100, -1, 0],
    };
    assert_eq!(OccupancyGrid::decode(&grid.encode()).unwrap(), grid);
    let jpeg = CompressedImage { header, format: "jpeg".into(), data: vec![0xff, 0xd8, 0xff] };
    assert_eq!(CompressedImage::decode(&jpeg.encode()).unwrap(), jpeg);
    let path = Path {
        header: Header::new(Time::from_ns(9), "map"),
        poses: vec![PoseStamped { header: Header::new(Time::from_ns(9), "map"), pose: Pose::identity() }; 3],
    };
    assert_eq!(Path::decode(&path.encode()).unwrap(), path);
    let marker = Marker {
        header: Header::new(Time::from_ns(9), "map"),
        ns: "sstg".into(),
        id: 7,
        kind: Marker::LINE_STRIP,
        pose: Pose::identity(),
        scale: Vector3 { x: 0.1, y: 0.0, z: 0.0 },
        color: ColorRgba::rgb8([255, 0, 128], 0.5),
        lifetime: Duration { sec: 1, nanosec: 2 },
        points: vec![Point { x: 1.0, y: 2.0, z: 0.0 }, Point { x: 3.0, y: 4.0, z: 0.0 }],
        colors: vec![ColorRgba::default()],
        uv_coordinates: vec![UvCoordinate { u: 0.5, v: 0.25 }],
        text: "sofa 0.93".into(),
        mesh_file: MeshFile { filename: "m".into(), data: vec![1, 2] },
        ..Marker::default()
    };
    let array =
        MarkerArray { markers: vec![marker.clone(), Marker { action: Marker::DELETEALL, ..Marker::default() }] };
    assert_eq!(MarkerArray::decode(&array.encode()).unwrap(), array);
    let s = StringMsg { data: "{\"event\": \"request\"}".into() };
    assert_eq!(StringMsg::decode(&s.encode()).unwrap(), s);
    // Truncation is an error that names the type, never a panic.
    let bytes = img.encode();
    let err = Image::decode(&bytes[..bytes.len() - 3]).unwrap_err().to_string();
    assert!(err.contains("sensor_msgs/msg/Image"), "{err}");
}

#[test]
fn schemas_carry_every_dependency_once() {
    let s = TfMessage::schema_text();
    assert!(s.starts_with("geometry_msgs/TransformStamped[] transforms\n"));
    for dep in [
        "MSG: geometry_msgs/TransformStamped",
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
        "MSG: geometry_msgs/Transform\n",
        "MSG: geometry_msgs/Vector3",
        "MSG: geometry_msgs/Quaternion",
    ] {
        assert_eq!(s.matches(dep).count(), 1, "{dep} in\n{s}");
    }
    assert!(s.contains(&format!("\n{}\nMSG: ", "=".repeat(80))));
}

#[test]
fn a_bag_reads_back_message_by_message() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("test_bag");
    let mut bag = BagWriter::create(&out).unwrap();
    let goals = bag.add_topic::<PoseStamped>("/goal_pose", Qos::reliable_volatile()).unwrap();
    let tf = bag.add_topic::<TfMessage>("/tf_static", Qos::latched()).unwrap();
    bag.write(tf, 10, &TfMessage::default()).unwrap();
    for i in 0..3 {
        let mut g = PoseStamped { header: Header::new(Time::from_ns(1_000 + i), "map"), pose: Pose::identity() };
        g.pose.position.x = i as f64;
        bag.write(goals, 1_000 + i, &g).unwrap();
    }
    assert!(bag.write(goals, 5, &TfMessage::default()).is_err(), "wrong type for the topic");
    bag.finish().unwrap();
    assert!(!dir.path().join("test_bag.partial").exists());
    let meta = std::fs::read_to_string(out.join("metadata.yaml")).unwrap();
    assert!(
        meta.contains("version: 8") && meta.contains("message_count: 4") && meta.contains("test_bag_0.mcap"),
        "{meta}"
    );
    assert!(meta.contains("durability: 1") && meta.contains("ros_distro: humble"));
    let bytes = std::fs::read(out.join("test_bag_0.mcap")).unwrap();
    let mut xs = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/goal_pose" {
            assert_eq!(m.channel.metadata.get("offered_qos_profiles").unwrap(), &Qos::reliable_volatile().yaml());
            xs.push(PoseStamped::decode(&m.data).unwrap().pose.position.x);
        }
    }
    assert_eq!(xs, vec![0.0, 1.0, 2.0]);
    // Re-creating over an existing bag is refused; replacing keeps the old bag until the new one is finished.
    assert!(BagWriter::create(&out).is_err());
    let mut again = BagWriter::create_replacing(&out).unwrap();
    let t = again.add_topic::<PoseStamped>("/goal_pose", Qos::reliable_volatile()).unwrap();
    again.write(t, 7, &PoseStamped::default()).unwrap();
    assert!(std::fs::read_to_string(out.join("metadata.yaml")).unwrap().contains("message_count: 4"));
    again.finish().unwrap();
    assert!(std::fs::read_to_string(out.join("metadata.yaml")).unwrap().contains("message_count: 1"));
    let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(leftovers, vec![std::ffi::OsString::from("test_bag")]);
    // Something that is not a bag is never replaced.
    let plain = dir.path().join("plain");
    std::fs::create_dir_all(&plain).unwrap();
    assert!(BagWriter::create_replacing(&plain).unwrap_err().to_string().contains("not a bag"));
}
