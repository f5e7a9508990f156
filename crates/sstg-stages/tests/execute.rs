//! Execution bags from hand-built legs: what goes in reads back, stamps are spaced like a robot's, a recorded
//! accept ends the episode, and a refused bag leaves nothing behind.
#![allow(clippy::unwrap_used)]

mod common;

use nalgebra::Point3;
use sstg_ros::msg::{MarkerArray, Message, PoseStamped, StringMsg};
use sstg_stages::execute::{Episode, Leg, Params, markers, write_bag};
use sstg_tables::visits::VisitRow;

fn visit(rank: u32, x: f64, leg: f64, reachable: bool) -> VisitRow {
    VisitRow {
        scene_id: common::SCENE.into(),
        variant: "v".into(),
        episode_key: "e".into(),
        rank,
        layer: sstg_tables::visits::Layer::Residual,
        category: "sofa".into(),
        candidate_id: Some(rank),
        cluster_id: None,
        node_id: Some(0),
        score: 0.9,
        support: 1,
        stop_x_m: x,
        stop_y_m: 1.0,
        stop_z_m: 0.0,
        stop_yaw_rad: 0.0,
        reachable,
        leg_m: reachable.then_some(leg),
        cumulative_m: reachable.then_some(leg),
    }
}

fn episode(verdicts: [Option<bool>; 3]) -> Episode {
    let legs = [(1, 2.0, 2.0, true), (2, 3.0, 1.0, false), (3, -1.0, 4.0, true)]
        .iter()
        .zip(verdicts)
        .map(|(&(rank, x, leg, ok), verdict)| Leg {
            visit: visit(rank, x, leg, ok),
            object: Some(Point3::new(x, 2.0, 0.5)),
            path: vec![Point3::new(0.0, 1.0, 0.0), Point3::new(x, 1.0, 0.0)],
            verdict,
        })
        .collect();
    Episode {
        key: "e".into(),
        request: "find the couch".into(),
        category: "sofa".into(),
        start: Point3::new(0.0, 1.0, 0.0),
        legs,
    }
}

#[test]
fn a_bag_reads_back_goal_by_goal() {
    let dir = tempfile::tempdir().unwrap();
    let ep = episode([None, None, None]);
    let out = dir.path().join("bag");
    let s = write_bag(&out, std::slice::from_ref(&ep), &Params::default()).unwrap();
    assert_eq!(s.goals, 2, "the unreachable leg sends no goal");
    let msgs = sstg_ros::read::read_messages(&out).unwrap();
    let goals: Vec<(u64, PoseStamped)> = msgs
        .iter()
        .filter(|m| m.topic == "/goal_pose")
        .map(|m| (m.log_time_ns, PoseStamped::decode(&m.data).unwrap()))
        .collect();
    assert_eq!(goals.len(), 2);
    assert_eq!((goals[0].1.pose.position.x, goals[1].1.pose.position.x), (2.0, -1.0));
    // Facing the object (straight +y from each STOP): yaw 90°.
    let q = &goals[0].1.pose.orientation;
    assert!((2.0 * q.z.atan2(q.w) - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    // The second goal waits for the first leg (2 m at 0.5 m/s) and its verification (5 s), plus the skip.
    let gap = goals[1].0 - goals[0].0;
    assert_eq!(gap, 4_000_000_000 + 5_000_000_000 + 100_000_000 + 100_000_000);
    let marker_msg = msgs.iter().find(|m| m.topic == "/sstg/candidates").unwrap();
    assert_eq!(MarkerArray::decode(&marker_msg.data).unwrap(), markers(&ep, marker_msg.log_time_ns as i64));
    let events: Vec<String> =
        msgs.iter().filter(|m| m.topic == "/sstg/events").map(|m| StringMsg::decode(&m.data).unwrap().data).collect();
    assert!(events[0].contains("\"event\":\"request\"") && events[0].contains("find the couch"));
    assert!(events.iter().any(|e| e.contains("\"event\":\"skip\"") && e.contains("\"rank\":2")));
    assert!(events.iter().any(|e| e.contains("\"decision\":\"verify_on_arrival\"")));
}

#[test]
fn an_accept_ends_the_episode_and_refusals_leave_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bag");
    let s = write_bag(&out, &[episode([Some(true), None, None])], &Params::default()).unwrap();
    assert_eq!(s.goals, 1);
    let events = sstg_ros::read::read_messages(&out).unwrap();
    assert!(
        events.iter().any(|m| m.topic == "/sstg/events"
            && StringMsg::decode(&m.data).unwrap().data.contains("\"decision\":\"accept\""))
    );
    // The bag exists: refused, and the existing bag is untouched.
    assert!(write_bag(&out, &[episode([None; 3])], &Params::default()).is_err());
    assert_eq!(sstg_ros::read::read_messages(&out).unwrap(), events);
    // Nothing to execute, or impossible parameters: no directory at all.
    let none = dir.path().join("none");
    assert!(write_bag(&none, &[], &Params::default()).is_err());
    let bad = Params { speed_m_s: 0.0, ..Params::default() };
    assert!(write_bag(&none, &[episode([None; 3])], &bad).is_err());
    assert!(!none.exists() && !dir.path().join("none.partial").exists());
}
