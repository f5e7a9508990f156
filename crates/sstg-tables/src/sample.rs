//! A small, consistent example of every table: two scenes, a handful of rows each.
//!
//! Used by round-trip tests, by the SQL tests, by the interop tests that read the files with polars and
//! DuckDB, and by `sstg schema sample` so that a newcomer can try `sstg sql` before running anything.
//! The numbers are made up but coherent (candidates come from detections, clusters from candidates,
//! outcomes from visits), so hand-counted expectations hold: see the assertions in this module's tests.

use std::path::Path;

use crate::candidates::CandidateRow;
use crate::cluster_evidence::ClusterEvidenceRow;
use crate::cluster_members::ClusterMemberRow;
use crate::clusters::ClusterRow;
use crate::detections::DetectionRow;
use crate::edges::EdgeRow;
use crate::episodes::EpisodeRow;
use crate::frames::FrameRow;
use crate::goals::GoalRow;
use crate::io::write_table;
use crate::map_costs::MapCostRow;
use crate::nodes::NodeRow;
use crate::object_changes::ObjectChangeRow;
use crate::outcomes::{Failure, OutcomeRow, Protocol};
use crate::responses::ResponseRow;
use crate::scenes::SceneRow;
use crate::variants::{Distance, Policy, Recovery, Representation, Study, VariantRow};
use crate::verdicts::{DecisionRule, Geometry, VerdictRow};
use crate::views::ViewRow;
use crate::visits::{Layer, VisitRow};

/// The two sample scenes.
pub const SCENES: [&str; 2] = ["apt-0", "apt-1"];

/// The example rows of every table.
#[derive(Debug, Clone, PartialEq)]
#[allow(missing_docs)]
pub struct SampleRun {
    pub scenes: Vec<SceneRow>,
    pub nodes: Vec<NodeRow>,
    pub edges: Vec<EdgeRow>,
    pub views: Vec<ViewRow>,
    pub frames: Vec<FrameRow>,
    pub responses: Vec<ResponseRow>,
    pub detections: Vec<DetectionRow>,
    pub candidates: Vec<CandidateRow>,
    pub clusters: Vec<ClusterRow>,
    pub cluster_members: Vec<ClusterMemberRow>,
    pub episodes: Vec<EpisodeRow>,
    pub goals: Vec<GoalRow>,
    pub visits: Vec<VisitRow>,
    pub verdicts: Vec<VerdictRow>,
    pub outcomes: Vec<OutcomeRow>,
    pub variants: Vec<VariantRow>,
    pub cluster_evidence: Vec<ClusterEvidenceRow>,
    pub object_changes: Vec<ObjectChangeRow>,
    pub map_costs: Vec<MapCostRow>,
}

fn s(x: &str) -> String {
    x.to_owned()
}

/// Builds the sample. Deterministic.
pub fn sample_run() -> SampleRun {
    let mut run = SampleRun {
        scenes: Vec::new(),
        nodes: Vec::new(),
        edges: Vec::new(),
        views: Vec::new(),
        frames: Vec::new(),
        responses: Vec::new(),
        detections: Vec::new(),
        candidates: Vec::new(),
        clusters: Vec::new(),
        cluster_members: Vec::new(),
        episodes: Vec::new(),
        goals: Vec::new(),
        visits: Vec::new(),
        verdicts: Vec::new(),
        outcomes: Vec::new(),
        variants: Vec::new(),
        cluster_evidence: Vec::new(),
        object_changes: Vec::new(),
        map_costs: Vec::new(),
    };
    for (index, scene) in SCENES.iter().enumerate() {
        add_scene(&mut run, index as u32, scene);
    }
    run.variants = vec![variant("raw", Representation::Raw), variant("fused", Representation::Fused)];
    // One survey: the map's only lane, nothing beyond it.
    run.map_costs = vec![MapCostRow {
        position: 0,
        lane: s("main"),
        resurvey: None,
        surveys: 1,
        views: run.views.len() as u32,
        requests: run.responses.len() as u32,
        views_new: 0,
        requests_new: 0,
    }];
    run
}

fn variant(name: &str, representation: Representation) -> VariantRow {
    let fused = representation == Representation::Fused;
    VariantRow {
        variant: s(name),
        study: Study::Single,
        protocol: Protocol::Paper,
        lane: s("main"),
        detector_backend: Some(s("sim")),
        detector_profile: Some(s("gpt54")),
        fov_deg: Some(120.0),
        representation,
        policy: Policy::Single,
        depth: representation.depth(),
        fusion: representation.fusion(),
        recovery: Recovery::None,
        distance: Some(Distance::Geodesic),
        k_max: 1,
        separation_m: None,
        retention: Some(if fused { s("min_support=2 or best>=0.92") } else { s("not fused") }),
        decision_rule: None,
        density_fraction: None,
        keep_probability: None,
        semantic_dropout: None,
        false_positive: None,
        corruption_seed: None,
        description: format!("single target from the {representation} layer"),
    }
}

/// Three nodes on a line 1.6 m apart, four views each; two chair detections (one rejected item); two
/// candidates fused into one cluster; two episodes; per variant, scene 0 succeeds on both episodes and
/// scene 1 on one of two.
#[allow(
    clippy::too_many_lines,
    reason = "a fixture: every row written out, so a reader can count the expected results by hand"
)]
fn add_scene(run: &mut SampleRun, index: u32, scene: &str) {
    let sc = s(scene);
    run.scenes.push(SceneRow {
        scene_id: sc.clone(),
        scene_index: index,
        source: s("synthetic"),
        floor_count: 1,
        min_x_m: 0.0,
        min_y_m: 0.0,
        min_z_m: 0.0,
        max_x_m: 8.0,
        max_y_m: 5.0,
        max_z_m: 0.0,
        navigable_area_m2: Some(31.5),
    });
    for node in 0..3u32 {
        let x = 1.0 + 1.6 * f64::from(node);
        run.nodes.push(NodeRow {
            scene_id: sc.clone(),
            node_id: node,
            x_m: x,
            y_m: 2.0,
            z_m: 0.0,
            yaw_rad: 0.0,
            floor: 0,
            source: s("uniform_farthest_point"),
            sampling_seed: Some(20_260_719 + i64::from(index)),
        });
        for view in 0..4u32 {
            let stamp_ns = i64::from(node * 4 + view) * 500_000_000;
            run.views.push(ViewRow {
                scene_id: sc.clone(),
                node_id: node,
                view_index: view,
                yaw_offset_deg: f64::from(view) * 90.0,
                stamp_ns,
                base_x_m: x,
                base_y_m: 2.0,
                base_z_m: 0.0,
                base_yaw_rad: f64::from(view) * std::f64::consts::FRAC_PI_2,
                camera_x_m: x,
                camera_y_m: 2.0,
                camera_z_m: 1.25,
                camera_qx: -0.5,
                camera_qy: 0.5,
                camera_qz: -0.5,
                camera_qw: 0.5,
                width: 4,
                height: 2,
                fx: 2.0,
                fy: 2.0,
                cx: 1.5,
                cy: 0.5,
                hfov_deg: 90.0,
                frame_id: s("camera_color_optical_frame"),
                epoch: 1,
            });
            let depth_mm: Vec<u8> =
                [2000u16, 2000, 1500, 1500, 2100, 2100, 0, 0].iter().flat_map(|d| d.to_le_bytes()).collect();
            run.frames.push(FrameRow {
                scene_id: sc.clone(),
                node_id: node,
                view_index: view,
                stamp_ns,
                rgb_encoding: crate::frames::RgbEncoding::Rgb8,
                rgb_width: 4,
                rgb_height: 2,
                rgb: (0..24u8).collect(),
                depth_encoding: crate::frames::DepthEncoding::Mm16,
                depth_width: 4,
                depth_height: 2,
                depth: depth_mm,
            });
        }
    }
    for a in 0..2u32 {
        run.edges.push(EdgeRow {
            scene_id: sc.clone(),
            source_node: a,
            target_node: a + 1,
            euclidean_m: 1.6,
            geodesic_m: 1.6,
        });
    }
    for node in 0..3u32 {
        let chair = node < 2;
        run.responses.push(ResponseRow {
            scene_id: sc.clone(),
            node_id: node,
            backend: s("sim"),
            model: s("sim-gpt54"),
            prompt_version: s("peterai-gpt-rgbd-grounding-v2-variable-resolution"),
            parser_version: s("bbox-norm-or-1000-v2"),
            status: crate::responses::Status::Ok,
            raw: Some(if chair {
                s(r#"{"detections":[{"view_index":0,"category":"chair","bbox_norm":[0.4,0.3,0.6,0.7],"confidence":0.9},{"view_index":1,"category":"couch","bbox_norm":[0.1,0.1,0.2,0.2],"confidence":0.8}]}"#)
            } else {
                s(r#"{"detections":[]}"#)
            }),
            error: None,
            latency_s: Some(1.5),
            prompt_tokens: None,
            completion_tokens: None,
            detections_kept: u32::from(chair),
            detections_rejected: u32::from(chair),
        });
        if chair {
            run.detections.push(DetectionRow {
                scene_id: sc.clone(),
                node_id: node,
                backend: s("sim"),
                det_index: 0,
                status: crate::detections::Status::Ok,
                view_index: Some(0),
                category: Some(s("chair")),
                confidence: Some(0.9 - 0.1 * f64::from(node)),
                x1: Some(0.4),
                y1: Some(0.3),
                x2: Some(0.6),
                y2: Some(0.7),
                scaled_from_1000: false,
            });
            run.detections.push(DetectionRow {
                scene_id: sc.clone(),
                node_id: node,
                backend: s("sim"),
                det_index: 1,
                status: crate::detections::Status::RejectedCategory,
                view_index: Some(1),
                category: Some(s("couch")),
                confidence: Some(0.8),
                x1: Some(0.1),
                y1: Some(0.1),
                x2: Some(0.2),
                y2: Some(0.2),
                scaled_from_1000: false,
            });
            let nx = 1.0 + 1.6 * f64::from(node);
            run.candidates.push(CandidateRow {
                scene_id: sc.clone(),
                candidate_id: node,
                node_id: node,
                backend: s("sim"),
                det_index: 0,
                view_index: 0,
                category: s("chair"),
                confidence: 0.9 - 0.1 * f64::from(node),
                center_u: 0.5,
                center_v: 0.5,
                status: crate::candidates::Status::Ok,
                depth_m: Some(2.0),
                object_x_m: Some(nx + 2.0),
                object_y_m: Some(2.0),
                object_z_m: Some(1.25),
                source_x_m: nx,
                source_y_m: 2.0,
                source_z_m: 0.0,
                stop_x_m: Some(nx + 1.2),
                stop_y_m: Some(2.0),
                stop_z_m: Some(0.0),
                stop_yaw_rad: Some(0.0),
                source_geodesic_m: Some(1.2),
            });
            run.cluster_members.push(ClusterMemberRow {
                scene_id: sc.clone(),
                category: s("chair"),
                cluster_id: 0,
                candidate_id: node,
                is_representative: node == 0,
            });
        }
    }
    run.clusters.push(ClusterRow {
        scene_id: sc.clone(),
        category: s("chair"),
        cluster_id: 0,
        support: 2,
        member_count: 2,
        q: 1.0 - 0.1 * 0.2,
        best_confidence: 0.9,
        representative_candidate_id: 0,
        stop_x_m: 2.2,
        stop_y_m: 2.0,
        stop_z_m: 0.0,
        stop_yaw_rad: 0.0,
        object_x_m: 3.0,
        object_y_m: 2.0,
        object_z_m: 1.25,
        retained: true,
    });
    run.cluster_evidence.push(ClusterEvidenceRow {
        scene_id: sc.clone(),
        category: s("chair"),
        cluster_id: 0,
        epoch: 1,
        state: crate::cluster_evidence::State::Seen,
        support: 2,
        misses: 0,
        q_after: 1.0 - 0.1 * 0.2,
    });
    run.object_changes.push(ObjectChangeRow {
        scene_id: sc.clone(),
        object_id: 9,
        category: s("plant"),
        change: crate::object_changes::Change::Moved,
        from_x_m: Some(5.0),
        from_y_m: Some(1.0),
        to_x_m: Some(3.0),
        to_y_m: Some(2.0),
    });
    for (object_id, vp) in [(7i64, Some(0u32)), (7, Some(1)), (9, None)] {
        run.goals.push(GoalRow {
            scene_id: sc.clone(),
            category: s(if object_id == 7 { "chair" } else { "plant" }),
            object_id,
            object_x_m: 3.0,
            object_y_m: 2.0,
            object_z_m: 0.5,
            viewpoint_index: vp,
            viewpoint_x_m: vp.map(|v| 2.0 + 0.2 * f64::from(v)),
            viewpoint_y_m: vp.map(|_| 2.0),
            viewpoint_z_m: vp.map(|_| 0.0),
            viewpoint_yaw_rad: vp.map(|_| 0.0),
            iou: vp.map(|v| 0.5 + 0.1 * f64::from(v)),
        });
    }
    for episode in 0..2u32 {
        let key = sstg_core::ids::episode_key(scene, "chair", &episode.to_string());
        run.episodes.push(EpisodeRow {
            scene_id: sc.clone(),
            episode_key: key.clone(),
            episode_id: episode.to_string(),
            category: s("chair"),
            start_x_m: 6.0,
            start_y_m: 2.0 + f64::from(episode),
            start_z_m: 0.0,
            start_yaw_rad: 0.0,
            optimal_m: 4.0,
        });
        for variant in ["fused", "raw"] {
            let success = index == 0 || episode == 0;
            let planned_m = if variant == "fused" { 4.0 } else { 5.0 };
            run.visits.push(VisitRow {
                scene_id: sc.clone(),
                variant: s(variant),
                episode_key: key.clone(),
                rank: 1,
                layer: if variant == "fused" { Layer::Fused } else { Layer::Residual },
                category: s("chair"),
                candidate_id: (variant == "raw").then_some(0),
                cluster_id: (variant == "fused").then_some(0),
                node_id: None,
                score: if variant == "fused" { 0.98 } else { 0.9 },
                support: if variant == "fused" { 2 } else { 1 },
                stop_x_m: 2.2,
                stop_y_m: 2.0,
                stop_z_m: 0.0,
                stop_yaw_rad: 0.0,
                reachable: true,
                leg_m: Some(planned_m),
                cumulative_m: Some(planned_m),
            });
            run.verdicts.push(VerdictRow {
                scene_id: sc.clone(),
                variant: s(variant),
                episode_key: key.clone(),
                rank: 1,
                backend: s("sim"),
                status: crate::responses::Status::Ok,
                signature: format!("{scene}/chair/2.20000,2.00000,0.00000"),
                target_visible: success,
                stop_geometry: if success { Geometry::Valid } else { Geometry::Uncertain },
                confidence: if success { 0.9 } else { 0.4 },
                view_index: success.then_some(0),
                depth_m: success.then_some(1.1),
                check_confidence: success,
                check_depth: success,
                check_geometry: success,
                decision_rule: DecisionRule::StrictDualGeometry,
                accept: success,
            });
            run.outcomes.push(OutcomeRow {
                scene_id: sc.clone(),
                variant: s(variant),
                episode_key: key.clone(),
                k: 1,
                category: s("chair"),
                protocol: Protocol::Paper,
                success,
                spl: if success { 4.0 / planned_m } else { 0.0 },
                dtg_m: Some(if success { 0.2 } else { 2.5 }),
                planned_m,
                optimal_m: 4.0,
                success_rank: success.then_some(1),
                attempts: 1,
                accepted_rank: None,
                failure: if success { Failure::None } else { Failure::WrongSemanticCandidate },
                true_accepts: 0,
                false_accepts: 0,
                false_rejects: 0,
                true_rejects: 0,
            });
        }
    }
}

/// Writes every table of [`sample_run`] under `dir`.
pub fn write_sample_run(dir: &Path) -> crate::Result<()> {
    write_run(dir, &sample_run())
}

fn write_run(dir: &Path, r: &SampleRun) -> crate::Result<()> {
    write_table(dir, &r.scenes)?;
    write_table(dir, &r.nodes)?;
    write_table(dir, &r.edges)?;
    write_table(dir, &r.views)?;
    write_table(dir, &r.frames)?;
    write_table(dir, &r.responses)?;
    write_table(dir, &r.detections)?;
    write_table(dir, &r.candidates)?;
    write_table(dir, &r.clusters)?;
    write_table(dir, &r.cluster_members)?;
    write_table(dir, &r.episodes)?;
    write_table(dir, &r.goals)?;
    write_table(dir, &r.visits)?;
    write_table(dir, &r.verdicts)?;
    write_table(dir, &r.outcomes)?;
    write_table(dir, &r.variants)?;
    write_table(dir, &r.cluster_evidence)?;
    write_table(dir, &r.object_changes)?;
    write_table(dir, &r.map_costs)?;
    Ok(())
}

/// One outcome of the tables fixture: (success, SPL, DTG) at one k, with the verifier confusion counts
/// (TA, FA, FR, TR) and attempts.
type Cell = (bool, f64, f64, [u32; 4], u32);

fn plain(success: bool, spl: f64, dtg: f64) -> Cell {
    (success, spl, dtg, [0; 4], 1)
}

/// The paper-tables fixture: the sample run's mapping tables (nodes, edges, responses, detections,
/// candidates, clusters, episodes, goals) with `variants` and `outcomes` for every table of
/// `pipelines/tables/`, four episodes each (apt-0_chair_0, apt-0_chair_1, apt-1_chair_0, apt-1_chair_1,
/// ℓ = 4 m). The values are chosen so every aggregate can be worked out by hand; `tests/sql/paper_tables.slt`
/// writes the arithmetic next to each expected row.
#[allow(
    clippy::too_many_lines,
    reason = "a fixture: every variant and cell written out next to the arithmetic of paper_tables.slt"
)]
pub fn tables_fixture() -> SampleRun {
    let mut run = sample_run();
    run.visits.clear();
    run.verdicts.clear();
    run.outcomes.clear();
    run.variants.clear();
    let keys: Vec<(String, String)> =
        run.episodes.iter().map(|e| (e.scene_id.clone(), e.episode_key.clone())).collect();
    let add = |run: &mut SampleRun, variant: VariantRow, per_k: Vec<[Cell; 4]>| {
        for (k, cells) in per_k.iter().enumerate() {
            for ((scene, key), c) in keys.iter().zip(cells) {
                let failure = if c.0 {
                    Failure::None
                } else if (c.2 - 4.0).abs() < 1e-12 {
                    Failure::NoSemanticCandidate
                } else {
                    Failure::WrongSemanticCandidate
                };
                run.outcomes.push(OutcomeRow {
                    scene_id: scene.clone(),
                    variant: variant.variant.clone(),
                    episode_key: key.clone(),
                    k: k as u32 + 1,
                    category: s("chair"),
                    protocol: Protocol::Paper,
                    success: c.0,
                    spl: c.1,
                    dtg_m: Some(c.2),
                    planned_m: if c.1 > 0.0 { 4.0 / c.1 } else { 5.0 },
                    optimal_m: 4.0,
                    success_rank: c.0.then_some(k as u32 + 1),
                    attempts: c.4,
                    accepted_rank: None,
                    failure,
                    true_accepts: c.3[0],
                    false_accepts: c.3[1],
                    false_rejects: c.3[2],
                    true_rejects: c.3[3],
                });
            }
        }
        run.variants.push(variant);
    };
    let v = |name: &str, study: Study, representation: Representation, k_max: u32, sep: Option<f64>| VariantRow {
        variant: s(name),
        study,
        policy: if k_max > 1 { Policy::Topk } else { Policy::Single },
        recovery: representation.recovery(k_max),
        k_max,
        separation_m: sep,
        ..variant(name, representation)
    };
    let p = plain;
    let camera = [p(true, 0.5, 0.5), p(false, 0.0, 3.0), p(false, 0.0, 2.0), p(false, 0.0, 4.0)];
    let raw = [p(true, 0.8, 0.2), p(true, 0.8, 0.4), p(false, 0.0, 2.0), p(false, 0.0, 4.0)];
    let fused = [p(true, 1.0, 0.1), p(true, 0.8, 0.3), p(true, 0.5, 0.9), p(false, 0.0, 2.0)];
    add(&mut run, v("camera_node", Study::Single, Representation::CameraNode, 1, Some(0.0)), vec![camera]);
    add(&mut run, v("raw", Study::Single, Representation::Raw, 1, Some(0.0)), vec![raw]);
    add(&mut run, v("fused", Study::Single, Representation::Fused, 1, Some(0.0)), vec![fused]);
    let mut fused3 = fused;
    fused3[3] = p(true, 0.4, 0.6);
    let mut fused2 = fused;
    fused2[3] = p(false, 0.0, 1.5);
    add(&mut run, v("fused_top3_sep2", Study::Topk, Representation::Fused, 3, Some(2.0)), vec![fused, fused2, fused3]);
    let mut aware2 = fused;
    aware2[3] = p(true, 0.5, 0.7);
    add(
        &mut run,
        v("fusion_aware_top3_sep2", Study::Topk, Representation::FusionAware, 3, Some(2.0)),
        vec![fused, aware2, aware2],
    );
    let mut raw2 = raw;
    raw2[2] = p(true, 0.4, 0.8);
    add(&mut run, v("raw_top3_sep2", Study::Topk, Representation::Raw, 3, Some(2.0)), vec![raw, raw2, raw2]);
    let mut raw3 = raw2;
    raw3[3] = p(true, 0.2, 0.9);
    add(&mut run, v("raw_top3_sep0", Study::Topk, Representation::Raw, 3, Some(0.0)), vec![raw, raw2, raw3]);
    // Verified fusion-aware: A accepted right (TA); B rejected right at rank 1 (FR), then accepted right at
    // rank 2; C accepted right; D accepted wrong at rank 1 (FA).
    let ver1 = [
        (true, 1.0, 0.1, [1, 0, 0, 0], 1),
        (false, 0.0, 0.3, [0, 0, 1, 0], 1),
        (true, 0.5, 0.9, [1, 0, 0, 0], 1),
        (false, 0.0, 2.0, [0, 1, 0, 0], 1),
    ];
    let mut ver2 = ver1;
    ver2[1] = (true, 0.6, 0.4, [1, 0, 1, 0], 2);
    add(
        &mut run,
        VariantRow {
            decision_rule: Some(DecisionRule::StrictDualGeometry),
            ..v(
                "fusion_aware_top3_sep2+verify:strict_dual_geometry",
                Study::Verification,
                Representation::FusionAware,
                3,
                Some(2.0),
            )
        },
        vec![ver1, ver2, ver2],
    );
    let study = |name: &str, study: Study, representation: Representation| VariantRow {
        detector_backend: None,
        detector_profile: None,
        fov_deg: None,
        retention: None,
        depth: false,
        fusion: false,
        distance: None,
        policy: Policy::Nearest,
        ..v(name, study, representation, 1, None)
    };
    add(&mut run, study("target_view", Study::Coverage, Representation::TargetView), vec![[p(true, 0.9, 0.0); 4]]);
    add(
        &mut run,
        study("independent_oracle", Study::Oracle, Representation::IndependentOracle),
        vec![[p(true, 1.0, 0.5); 4]],
    );
    let half = [p(true, 1.0, 0.2), p(true, 1.0, 0.2), p(true, 1.0, 0.2), p(false, 0.0, 4.0)];
    add(
        &mut run,
        VariantRow {
            density_fraction: Some(0.5),
            ..study("density_0.5", Study::Density, Representation::IndependentOracle)
        },
        vec![half],
    );
    add(
        &mut run,
        VariantRow {
            density_fraction: Some(1.0),
            ..study("density_1", Study::Density, Representation::IndependentOracle)
        },
        vec![[p(true, 1.0, 0.5); 4]],
    );
    let stress = |keep: f64, d: f64, fp: f64, seed: i64| VariantRow {
        keep_probability: Some(keep),
        semantic_dropout: Some(d),
        false_positive: Some(fp),
        corruption_seed: Some(seed),
        ..study(&format!("stress_keep{keep}_drop{d}_fp{fp}_seed{seed}"), Study::Corruption, Representation::TargetView)
    };
    add(&mut run, stress(1.0, 0.0, 0.0, 0), vec![[p(true, 0.9, 0.0); 4]]);
    add(&mut run, stress(1.0, 0.0, 0.0, 1), vec![[p(true, 0.9, 0.0); 4]]);
    let miss = p(false, 0.0, 4.0);
    add(&mut run, stress(0.5, 0.25, 0.15, 0), vec![[p(true, 0.9, 0.0), miss, miss, miss]]);
    add(&mut run, stress(0.5, 0.25, 0.15, 1), vec![[p(true, 0.9, 0.0), p(true, 0.9, 0.0), miss, miss]]);
    run
}

/// Writes [`tables_fixture`] into `dir`.
pub fn write_tables_fixture(dir: &Path) -> crate::Result<()> {
    write_run(dir, &tables_fixture())
}
