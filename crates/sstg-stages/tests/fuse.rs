//! The fuse stage: linkage, gates, support, Q, retention and order invariance on hand-built candidates.
#![allow(clippy::unwrap_used)]

mod common;

use common::{SCENE, split_floor};
use proptest::prelude::*;
use sstg_stages::fuse::{Output, Params, run};
use sstg_stages::navspace::NavSpace;
use sstg_tables::candidates::CandidateRow;

/// A grounded candidate: object at (x, y, z), STOP 0.8 m toward −x of it on the floor (or `stop_x`).
fn cand(id: u32, node: u32, category: &str, confidence: f64, object: [f64; 3], stop_x: Option<f64>) -> CandidateRow {
    CandidateRow {
        scene_id: SCENE.into(),
        candidate_id: id,
        node_id: node,
        backend: "hand".into(),
        det_index: id,
        view_index: 0,
        category: category.into(),
        confidence,
        center_u: 0.5,
        center_v: 0.5,
        status: sstg_tables::candidates::Status::Ok,
        depth_m: Some(2.0),
        object_x_m: Some(object[0]),
        object_y_m: Some(object[1]),
        object_z_m: Some(object[2]),
        source_x_m: object[0] - 2.0,
        source_y_m: object[1],
        source_z_m: 0.0,
        stop_x_m: Some(stop_x.unwrap_or(object[0] - 0.8)),
        stop_y_m: Some(object[1]),
        stop_z_m: Some(0.0),
        stop_yaw_rad: Some(0.0),
        source_geodesic_m: Some(1.2),
    }
}

fn fuse(rows: &[CandidateRow], params: &Params) -> Output {
    run(rows, &NavSpace::from_mesh(SCENE, split_floor()), params).unwrap()
}

#[test]
fn single_linkage_chains_and_support_counts_nodes() {
    // 0 — 1.0 m — 1 — 1.0 m — 2: the ends are 2 m apart, beyond r_o, but joined through the middle.
    let rows = [
        cand(0, 0, "chair", 0.8, [0.0, 0.0, 0.5], None),
        cand(1, 1, "chair", 0.6, [1.0, 0.0, 0.5], None),
        cand(2, 2, "chair", 0.7, [2.0, 0.0, 0.5], None),
    ];
    let out = fuse(&rows, &Params::default());
    assert_eq!(out.clusters.len(), 1);
    let c = &out.clusters[0];
    assert_eq!((c.support, c.member_count, c.representative_candidate_id), (3, 3, 0));
    assert!((c.q - (1.0 - 0.2 * 0.4 * 0.3)).abs() < 1e-15);
    assert!(c.retained);
    assert_eq!(out.members.iter().filter(|m| m.is_representative).count(), 1);
}

#[test]
fn the_three_gates_each_split() {
    let p = Params::default();
    // Horizontal: 1.2 m is in (inclusive), 1.3 m is out.
    let touching = [cand(0, 0, "bed", 0.9, [0.0, 0.0, 0.5], None), cand(1, 1, "bed", 0.9, [1.2, 0.0, 0.5], None)];
    assert_eq!(fuse(&touching, &p).clusters.len(), 1);
    let apart = [cand(0, 0, "bed", 0.9, [0.0, 0.0, 0.5], None), cand(1, 1, "bed", 0.9, [1.3, 0.0, 0.5], None)];
    assert_eq!(fuse(&apart, &p).clusters.len(), 2);
    // Vertical: 1.5 m apart in height at the same spot.
    let stacked = [cand(0, 0, "plant", 0.9, [0.0, 0.0, 0.3], None), cand(1, 1, "plant", 0.9, [0.0, 0.0, 1.8], None)];
    assert_eq!(fuse(&stacked, &p).clusters.len(), 2);
    // Geodesic: objects 1 m apart either side of the wall at x = 5, STOPs on their own sides.
    let walled =
        [cand(0, 0, "sofa", 0.9, [4.5, 0.0, 0.5], Some(4.0)), cand(1, 1, "sofa", 0.9, [5.5, 0.0, 0.5], Some(6.0))];
    let out = fuse(&walled, &p);
    assert_eq!(out.clusters.len(), 2);
    assert_eq!((out.close_pairs, out.geodesic_calls), (1, 1));
    // Categories never mix.
    let mixed = [cand(0, 0, "sofa", 0.9, [0.0, 0.0, 0.5], None), cand(1, 1, "bed", 0.9, [0.0, 0.0, 0.5], None)];
    let out = fuse(&mixed, &p);
    assert_eq!(out.clusters.len(), 2);
    assert_eq!(out.geodesic_calls, 0, "no geodesic for pairs of different categories");
}

#[test]
fn retention_is_support_or_an_inclusive_confidence_cut() {
    let p = Params::default();
    let lone = |conf: f64| fuse(&[cand(0, 0, "toilet", conf, [0.0, 0.0, 0.4], None)], &p).clusters[0].retained;
    assert!(!lone(0.91));
    assert!(lone(0.92), "0.92 is kept (>=), the paper says 'above'");
    let pair = [cand(0, 0, "toilet", 0.6, [0.0, 0.0, 0.4], None), cand(1, 1, "toilet", 0.6, [0.5, 0.0, 0.4], None)];
    assert!(fuse(&pair, &p).clusters[0].retained);
    let minival = Params { min_support: 1, ..Params::default() };
    assert!(fuse(&[cand(0, 0, "toilet", 0.61, [0.0, 0.0, 0.4], None)], &minival).clusters[0].retained);
}

#[test]
fn duplicate_boxes_from_one_node_never_raise_q() {
    let p = Params::default();
    let one = fuse(&[cand(0, 7, "chair", 0.8, [0.0, 0.0, 0.5], None)], &p);
    let dup = fuse(
        &[
            cand(0, 7, "chair", 0.8, [0.0, 0.0, 0.5], None),
            cand(1, 7, "chair", 0.8, [0.1, 0.0, 0.5], None),
            cand(2, 7, "chair", 0.7, [0.2, 0.0, 0.5], None),
        ],
        &p,
    );
    assert_eq!(dup.clusters.len(), 1);
    assert_eq!(dup.clusters[0].q, one.clusters[0].q);
    assert_eq!(dup.clusters[0].support, 1);
    assert!(!dup.clusters[0].retained, "three boxes from one node are still a singleton");
    // Ties go to the first member.
    assert_eq!(dup.clusters[0].representative_candidate_id, 0);
}

fn sorted(mut o: Output) -> Output {
    o.clusters.sort_by(|a, b| (&a.category, a.cluster_id).cmp(&(&b.category, b.cluster_id)));
    o.members
        .sort_by(|a, b| (&a.category, a.cluster_id, a.candidate_id).cmp(&(&b.category, b.cluster_id, b.candidate_id)));
    o
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    /// Fusion does not depend on the order of its input rows.
    #[test]
    fn fusion_is_invariant_to_row_order(
        points in prop::collection::vec((-4.0f64..4.0, -4.0f64..4.0, 0.0f64..2.0, 0u32..6, 0.6f64..1.0, 0usize..3), 1..30),
        seed in any::<u64>(),
    ) {
        let cats = ["bed", "chair", "plant"];
        let rows: Vec<CandidateRow> = points
            .iter()
            .enumerate()
            .map(|(i, &(x, y, z, node, conf, c))| cand(i as u32, node, cats[c], conf, [x, y, z], None))
            .collect();
        let mut shuffled = rows.clone();
        // A deterministic Fisher-Yates from the seed.
        let mut s = seed | 1;
        for i in (1..shuffled.len()).rev() {
            s ^= s << 13; s ^= s >> 7; s ^= s << 17;
            shuffled.swap(i, (s % (i as u64 + 1)) as usize);
        }
        let (a, b) = (sorted(fuse(&rows, &Params::default())), sorted(fuse(&shuffled, &Params::default())));
        prop_assert_eq!(a.clusters, b.clusters);
        prop_assert_eq!(a.members, b.members);
    }
}
