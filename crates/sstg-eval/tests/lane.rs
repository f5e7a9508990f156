//! The whole lane on a one-scene embedded world: mapping, then episodes (evaluator), plan, verify and
//! evaluate. Plan and verify never see goals: their outputs are byte-identical without the world's goal
//! files, or with another world's. The evaluator's outputs are deterministic.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

use std::path::Path;

use sstg_episodes::world::generate_world;
use sstg_stages::detect::{self, sim::SimDetector};
use sstg_stages::navspace::{NavSource, NavSpace};
use sstg_stages::{fuse, ground, ingest, plan, verify};
use sstg_tables::io::write_table;
use sstg_world::world::Preset;

fn bytes(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for table in std::fs::read_dir(dir).unwrap() {
        for part in std::fs::read_dir(table.unwrap().path()).unwrap() {
            let part = part.unwrap().path();
            let files: Vec<_> = if part.is_dir() {
                std::fs::read_dir(&part).unwrap().map(|f| f.unwrap().path()).collect()
            } else {
                vec![part]
            };
            for f in files {
                out.push((f.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&f).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// The files whose bytes differ (or exist on one side only).
fn differing(a: &[(String, Vec<u8>)], b: &[(String, Vec<u8>)]) -> Vec<String> {
    let mut names: Vec<String> = a.iter().chain(b).map(|(n, _)| n.clone()).collect();
    names.sort();
    names.dedup();
    names
        .into_iter()
        .filter(|n| a.iter().find(|(m, _)| m == n).map(|x| &x.1) != b.iter().find(|(m, _)| m == n).map(|x| &x.1))
        .collect()
}

#[test]
fn planning_is_blind_to_goals_and_evaluation_is_deterministic() {
    let tmp = tempfile::tempdir().unwrap();
    let world_dir = tmp.path().join("w");
    let world = generate_world(Preset::Minival, Some(1), 21, &world_dir).unwrap();
    let scene = world.manifest.scenes[0].clone();
    let caps = tmp.path().join("captures");
    let survey = sstg_world::survey::SurveyParams { scale: 0.1, ..Default::default() };
    sstg_world::survey::survey(&world.house(&scene).unwrap(), &caps.join(&scene), &survey).unwrap();

    let space = NavSpace::new(NavSource::World(world_dir.clone()));
    let bag = caps.join(&scene);
    let cap = [ingest::Capture { scene_id: &scene, scene_index: 0, path: &bag }];
    let ing = ingest::run(&cap, &space, &ingest::Params::default()).unwrap();
    let sim = SimDetector::new("gpt54", 0, &world_dir, &caps, None).unwrap();
    let det = detect::run(&ing.views, &sim, &detect::Params::default()).unwrap();
    let gin = ground::Inputs {
        nodes: &ing.nodes,
        views: &ing.views,
        frames: ground::Frames::Rows(&ing.frames),
        detections: &det.detections,
    };
    let cands = ground::run(&gin, &space, &ground::Params::default()).unwrap().candidates;
    let fused = fuse::run(&cands, &space, &fuse::Params { min_support: 1, ..Default::default() }).unwrap();
    let lane = sstg_eval::episodes::from_world(&world_dir).unwrap();
    assert_eq!(lane.episodes.len(), 30);

    let inputs = plan::Inputs {
        episodes: &lane.episodes,
        nodes: &ing.nodes,
        edges: &[],
        detections: &det.detections,
        candidates: &cands,
        clusters: &fused.clusters,
        fov_deg: Some(120.0),
    };
    let plan_and_verify = |out: &Path| {
        let p = plan::run(&inputs, &space, &plan::Params::default()).unwrap();
        let verifier = verify::SimVerifier::new("gpt54", 0, 0.1, &world_dir).unwrap();
        let v =
            verify::run(&p.visits, &cands, &verifier, &verify::Params { scale: 0.1, ..Default::default() }).unwrap();
        write_table(out, &p.visits).unwrap();
        write_table(out, &p.variants).unwrap();
        write_table(out, &v.verdicts).unwrap();
        (p, v)
    };
    let (p, v) = plan_and_verify(&tmp.path().join("plan-a"));
    assert!(!p.visits.is_empty() && !v.verdicts.is_empty());

    // Geodesics measured by a raw-only plan, handed to a plan of the other variants (as the pipeline's lanes
    // do), change no row and save queries.
    {
        let (raw, rest): (Vec<_>, Vec<_>) = plan::paper_policies()
            .into_iter()
            .partition(|x| matches!(x.representation.as_str(), "raw" | "camera_node"));
        let with = |policies: Vec<plan::Policy>| plan::Params { policies, ..Default::default() };
        let raw_plan = plan::run(&inputs, &space, &with(raw)).unwrap();
        assert!(!raw_plan.geodesics.is_empty());
        let known = plan::Geodesics::from_bytes(&raw_plan.geodesics.to_bytes()).unwrap();
        assert_eq!(known, raw_plan.geodesics, "the encoding round-trips");
        let given = plan::run_with(&inputs, &space, &with(rest.clone()), Some(&known)).unwrap();
        let alone = plan::run(&inputs, &space, &with(rest)).unwrap();
        assert_eq!(given.visits, alone.visits);
        assert!(given.geodesic_calls < alone.geodesic_calls, "{} vs {}", given.geodesic_calls, alone.geodesic_calls);
    }
    let reference = bytes(&tmp.path().join("plan-a"));

    // Without the goal files, and with another world's, plan and verify write the same bytes.
    std::fs::rename(world_dir.join("content"), tmp.path().join("content.saved")).unwrap();
    plan_and_verify(&tmp.path().join("plan-b"));
    assert_eq!(
        differing(&bytes(&tmp.path().join("plan-b")), &reference),
        Vec::<String>::new(),
        "plan or verify read the goals"
    );
    let other = generate_world(Preset::Minival, Some(1), 22, &tmp.path().join("o")).unwrap();
    std::fs::create_dir_all(world_dir.join("content")).unwrap();
    std::fs::copy(
        other.dir.join("content").join(format!("{}.json.gz", other.manifest.scenes[0])),
        world_dir.join("content").join(format!("{scene}.json.gz")),
    )
    .unwrap();
    plan_and_verify(&tmp.path().join("plan-c"));
    assert_eq!(
        differing(&bytes(&tmp.path().join("plan-c")), &reference),
        Vec::<String>::new(),
        "plan or verify read the goals"
    );

    // The evaluator, twice: the same bytes, every variant scored for every episode.
    let evaluate = |out: &Path| {
        let goals = sstg_eval::metrics::Goals::new(&lane.goals, |s| space.mesh(s).ok());
        let mut o =
            sstg_eval::evaluate::run(&lane.episodes, &goals, &p.visits, &v.verdicts, &p.variants, &space).unwrap();
        let mut sp = sstg_eval::studies::Params { seeds: 2, ..Default::default() };
        sp.keep = vec![1.0, 0.5];
        let s = sstg_eval::studies::run(&lane.episodes, &lane.goals, &goals, &ing.nodes, &space, &sp).unwrap();
        o.outcomes.extend(s.outcomes);
        o.variants.extend(s.variants);
        write_table(out, &o.outcomes).unwrap();
        write_table(out, &o.variants).unwrap();
        o
    };
    let o = evaluate(&tmp.path().join("e1"));
    evaluate(&tmp.path().join("e2"));
    assert_eq!(differing(&bytes(&tmp.path().join("e1")), &bytes(&tmp.path().join("e2"))), Vec::<String>::new());
    for variant in [
        "camera_node",
        "raw",
        "fused",
        "fusion_aware_top3_sep2",
        "fusion_aware_top3_sep2+verify:strict_dual_geometry",
        "target_view",
        "density_0.5",
        "stress_keep0.5_drop0.1_fp0.05_seed1",
    ] {
        let n = o.outcomes.iter().filter(|r| r.variant == variant && r.k == 1).count();
        assert_eq!(n, 30, "{variant}");
    }
    // The target-view oracle succeeds wherever a goal is reachable; the camera-node baseline does no better
    // than depth-grounded raw candidates.
    let sr = |variant: &str| {
        let rows: Vec<_> = o.outcomes.iter().filter(|r| r.variant == variant && r.k == 1).collect();
        rows.iter().filter(|r| r.success).count() as f64 / rows.len() as f64
    };
    assert!(sr("target_view") >= 0.9, "{}", sr("target_view"));
    assert!(sr("raw") >= sr("camera_node"), "raw {} camera-node {}", sr("raw"), sr("camera_node"));
}
