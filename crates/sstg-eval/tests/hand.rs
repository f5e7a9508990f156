//! A hand-built corridor where every number can be worked out on paper: plan → evaluate gives exactly them.
#![allow(clippy::unwrap_used)]

use sstg_eval::evaluate::run;
use sstg_eval::metrics::Goals;
use sstg_eval::studies::{LabelledNode, score_nearest};
use sstg_nav::build::floorplan::{Floor, FloorPlan, FloorPlanParams};
use sstg_stages::navspace::NavSpace;
use sstg_stages::plan::{self, Policy};
use sstg_tables::candidates::CandidateRow;
use sstg_tables::clusters::ClusterRow;
use sstg_tables::detections::DetectionRow;
use sstg_tables::episodes::EpisodeRow;
use sstg_tables::goals::GoalRow;
use sstg_tables::nodes::NodeRow;
use sstg_tables::outcomes::OutcomeRow;

const S: &str = "corridor-0";

/// A 10 × 4 m empty room: every geodesic is a straight line.
fn space() -> NavSpace {
    let outer = vec![[0.0, 0.0], [10.0, 0.0], [10.0, 4.0], [0.0, 4.0]];
    let mesh = FloorPlan::single(Floor { z_m: 0.0, outer, holes: vec![] }).build(&FloorPlanParams::default()).unwrap();
    NavSpace::from_mesh(S, mesh)
}

fn candidate(id: u32, confidence: f64, stop_x: f64) -> CandidateRow {
    CandidateRow {
        scene_id: S.into(),
        candidate_id: id,
        node_id: 0,
        backend: "hand".into(),
        det_index: id,
        view_index: 0,
        category: "chair".into(),
        confidence,
        center_u: 0.5,
        center_v: 0.5,
        status: "ok".parse().unwrap(),
        depth_m: Some(2.0),
        object_x_m: Some(stop_x + 0.8),
        object_y_m: Some(2.0),
        object_z_m: Some(0.5),
        source_x_m: 2.0,
        source_y_m: 2.0,
        source_z_m: 0.0,
        stop_x_m: Some(stop_x),
        stop_y_m: Some(2.0),
        stop_z_m: Some(0.0),
        stop_yaw_rad: Some(0.0),
        source_geodesic_m: Some((stop_x - 2.0).abs()),
    }
}

fn outcome<'a>(rows: &'a [OutcomeRow], variant: &str, k: u32) -> &'a OutcomeRow {
    rows.iter().find(|o| o.variant == variant && o.k == k).unwrap()
}

/// Start (1, 2), chair goal viewpoint at (8, 2): ℓ = 7 m. The camera node (2, 2) saw a chair at 0.9; the
/// residual layer has a 0.9 chair STOP at (4, 2) (DTG 4 m) and a 0.8 one at (8.5, 2) (DTG 0.5 m); the fused
/// layer keeps only the second (Q 0.95, support 2).
/// * camera-node: the node itself, DTG 6 m, fails; SPL 0.
/// * raw: the 0.9 STOP, DTG 4 m, fails.
/// * fused: DTG 0.5 m, succeeds after 7.5 m: SPL 7/7.5.
/// * raw Top-3: S@1 = 0, S@2 = 1 after 3 + 4.5 = 7.5 m: SPL@2 = 7/7.5, DTG@1 = 4, DTG@2 = 0.5.
/// * a bed episode has no candidate: the missing rule (DTG = ℓ = 5).
#[test]
fn a_corridor_worked_out_on_paper() {
    let space = space();
    let episodes = vec![
        EpisodeRow {
            scene_id: S.into(),
            episode_key: format!("{S}_chair_0"),
            episode_id: "0".into(),
            category: "chair".into(),
            start_x_m: 1.0,
            start_y_m: 2.0,
            start_z_m: 0.0,
            start_yaw_rad: 0.0,
            optimal_m: 7.0,
        },
        EpisodeRow {
            scene_id: S.into(),
            episode_key: format!("{S}_bed_1"),
            episode_id: "1".into(),
            category: "bed".into(),
            start_x_m: 1.0,
            start_y_m: 2.0,
            start_z_m: 0.0,
            start_yaw_rad: 0.0,
            optimal_m: 5.0,
        },
    ];
    let goals = vec![goal("chair", 8.0), goal("bed", 6.0)];
    let nodes = vec![NodeRow {
        scene_id: S.into(),
        node_id: 0,
        x_m: 2.0,
        y_m: 2.0,
        z_m: 0.0,
        yaw_rad: 0.0,
        floor: 0,
        source: "hand".into(),
        sampling_seed: None,
    }];
    let detections = vec![DetectionRow {
        scene_id: S.into(),
        node_id: 0,
        backend: "hand".into(),
        det_index: 0,
        status: "ok".parse().unwrap(),
        view_index: Some(0),
        category: Some("chair".into()),
        confidence: Some(0.9),
        x1: Some(0.4),
        y1: Some(0.4),
        x2: Some(0.6),
        y2: Some(0.6),
        scaled_from_1000: false,
    }];
    let candidates = vec![candidate(0, 0.9, 4.0), candidate(1, 0.8, 8.5)];
    let clusters = vec![ClusterRow {
        scene_id: S.into(),
        category: "chair".into(),
        cluster_id: 0,
        support: 2,
        member_count: 2,
        q: 0.95,
        best_confidence: 0.8,
        representative_candidate_id: 1,
        stop_x_m: 8.5,
        stop_y_m: 2.0,
        stop_z_m: 0.0,
        stop_yaw_rad: 0.0,
        object_x_m: 9.3,
        object_y_m: 2.0,
        object_z_m: 0.5,
        retained: true,
    }];
    let p = |name: &str, rep: &str, k: u32| Policy {
        name: name.into(),
        representation: rep.parse().unwrap(),
        k_max: k,
        separation_m: 0.0,
        distance: sstg_tables::variants::Distance::Geodesic,
        verify: false,
    };
    let params = plan::Params {
        policies: vec![
            p("camera_node", "camera_node", 1),
            p("raw", "raw", 1),
            p("fused", "fused", 1),
            p("raw_top3", "raw", 3),
        ],
        ..plan::Params::default()
    };
    let inputs = plan::Inputs {
        episodes: &episodes,
        nodes: &nodes,
        edges: &[],
        detections: &detections,
        candidates: &candidates,
        clusters: &clusters,
        fov_deg: Some(120.0),
    };
    let planned = plan::run(&inputs, &space, &params).unwrap();
    let g = Goals::new(&goals, |s| space.mesh(s).ok());
    let out = run(&episodes, &g, &planned.visits, &[], &planned.variants, &space).unwrap();
    let chair: Vec<OutcomeRow> = out.outcomes.iter().filter(|o| o.category == "chair").cloned().collect();
    let close = |a: f64, b: f64| (a - b).abs() < 1e-6;

    let cam = outcome(&chair, "camera_node", 1);
    assert!(!cam.success && cam.spl == 0.0 && close(cam.dtg_m.unwrap(), 6.0), "{cam:?}");
    let raw = outcome(&chair, "raw", 1);
    assert!(!raw.success && close(raw.dtg_m.unwrap(), 4.0) && close(raw.planned_m, 3.0), "{raw:?}");
    let fused = outcome(&chair, "fused", 1);
    assert!(fused.success && close(fused.spl, 7.0 / 7.5) && close(fused.dtg_m.unwrap(), 0.5), "{fused:?}");
    let t1 = outcome(&chair, "raw_top3", 1);
    assert!(!t1.success && close(t1.dtg_m.unwrap(), 4.0));
    let t2 = outcome(&chair, "raw_top3", 2);
    assert!(t2.success && close(t2.spl, 7.0 / 7.5) && close(t2.planned_m, 7.5) && t2.success_rank == Some(2), "{t2:?}");
    assert_eq!(outcome(&chair, "raw_top3", 3), &OutcomeRow { k: 3, ..t2.clone() });
    assert!(!outcome(&chair, "fused@habitat", 1).success, "habitat-lab's 0.1 m is stricter");

    let bed = out.outcomes.iter().find(|o| o.category == "bed" && o.variant == "fused").unwrap();
    assert_eq!(
        (bed.success, bed.failure.as_str(), bed.dtg_m, bed.planned_m),
        (false, "no_semantic_candidate", Some(5.0), 0.0)
    );
}

fn goal(category: &str, x: f64) -> GoalRow {
    GoalRow {
        scene_id: S.into(),
        category: category.into(),
        object_id: 1,
        object_x_m: x + 0.5,
        object_y_m: 2.0,
        object_z_m: 0.5,
        viewpoint_index: Some(0),
        viewpoint_x_m: Some(x),
        viewpoint_y_m: Some(2.0),
        viewpoint_z_m: Some(0.0),
        viewpoint_yaw_rad: Some(0.0),
        iou: Some(0.5),
    }
}

/// The authors' cache tests: goal distances are keyed by position, so two candidates with the same map-local
/// id at different places get their own distances (`test_variant_caches_distinguish_same_node_id…`), and a
/// predicted category never short-circuits the distance (`test_predicted_category_does_not_short_circuit…`).
#[test]
fn goal_distances_are_cached_by_position_and_never_by_label() {
    let space = space();
    let goals = vec![goal("chair", 9.0)];
    let g = Goals::new(&goals, |s| space.mesh(s).ok());
    let mesh = space.mesh(S).unwrap();
    let a = g.dtg(&mesh, S, "chair", &nalgebra::Point3::new(1.0, 2.0, 0.0)).unwrap();
    let b = g.dtg(&mesh, S, "chair", &nalgebra::Point3::new(2.0, 2.0, 0.0)).unwrap();
    assert!((a - 8.0).abs() < 1e-6 && (b - 7.0).abs() < 1e-6);
    assert_eq!(g.queries(), 2);
    g.dtg(&mesh, S, "chair", &nalgebra::Point3::new(1.0, 2.0, 0.0));
    assert_eq!(g.queries(), 2, "the same position is served from the cache");
    // A node labelled chair by a detector is measured; only an evaluator-made node of that category is 0.
    let ep = EpisodeRow {
        scene_id: S.into(),
        episode_key: "k".into(),
        episode_id: "0".into(),
        category: "chair".into(),
        start_x_m: 1.5,
        start_y_m: 2.0,
        start_z_m: 0.0,
        start_yaw_rad: 0.0,
        optimal_m: 7.5,
    };
    let predicted = LabelledNode {
        id: 7,
        position: nalgebra::Point3::new(2.0, 2.0, 0.0),
        categories: vec!["chair".into()],
        oracle_category: None,
    };
    let dist = std::collections::BTreeMap::from([(7, Some(0.5))]);
    let s = score_nearest(std::slice::from_ref(&predicted), &dist, &ep, &g, &mesh, &sstg_eval::metrics::PAPER);
    assert!(!s.success && (s.dtg_m.unwrap() - 7.0).abs() < 1e-6, "{s:?}");
    let oracle = LabelledNode { oracle_category: Some("chair".into()), ..predicted };
    let s = score_nearest(&[oracle], &dist, &ep, &g, &mesh, &sstg_eval::metrics::PAPER);
    assert!(s.success && s.dtg_m == Some(0.0));
}
