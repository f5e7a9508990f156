//! The mapping lane end to end on the embedded world: topology → survey → ingest → detect (sim) → ground →
//! fuse, and the information boundary: mapping outputs do not depend on the episodes' goals.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

mod common;
use std::path::Path;

use common::files;
use sstg_episodes::world::generate_world;
use sstg_stages::detect::sim::SimDetector;
use sstg_stages::navspace::{NavSource, NavSpace};
use sstg_stages::{detect, fuse, ground, ingest, topology};
use sstg_tables::io::write_table;
use sstg_world::survey::{SurveyParams, survey};
use sstg_world::world::{Preset, World};

/// Every mapping stage over `world` and its `captures`, tables written to `out`.
fn map_world(world: &Path, captures: &Path, out: &Path) -> (topology::Output, ingest::Output, fuse::Output) {
    let space = NavSpace::new(NavSource::World(world.to_path_buf()));
    let scenes = sstg_stages::world_scenes(world).unwrap();
    let topo = topology::run(&scenes, &space, &topology::Params::default()).unwrap();
    let paths: Vec<_> = scenes.iter().map(|(s, _)| captures.join(s)).collect();
    let caps: Vec<_> = scenes
        .iter()
        .zip(&paths)
        .map(|((s, i), p)| ingest::Capture { scene_id: s, scene_index: *i, path: p })
        .collect();
    let ing = ingest::run(&caps, &space, &ingest::Params::default()).unwrap();
    let det_params = detect::Params::default();
    let sim = SimDetector::new(&det_params.profile, det_params.seed, world, captures, None).unwrap();
    let det = detect::run(&ing.views, &sim, &det_params).unwrap();
    let inputs = ground::Inputs {
        nodes: &ing.nodes,
        views: &ing.views,
        frames: ground::Frames::Rows(&ing.frames),
        detections: &det.detections,
    };
    let gr = ground::run(&inputs, &space, &ground::Params::default()).unwrap();
    // The stage reads depth a scene at a time from the table: the same candidates as from rows in memory.
    let frames_dir = tempfile::tempdir().unwrap();
    write_table(frames_dir.path(), &ing.frames).unwrap();
    let from_table = ground::Inputs { frames: ground::Frames::Table(frames_dir.path()), ..inputs };
    assert_eq!(ground::run(&from_table, &space, &ground::Params::default()).unwrap().candidates, gr.candidates);
    let fu = fuse::run(&gr.candidates, &space, &fuse::Params::default()).unwrap();
    write_table(out, &topo.edges).unwrap();
    write_table(out, &ing.scenes).unwrap();
    write_table(out, &ing.nodes).unwrap();
    write_table(out, &ing.views).unwrap();
    write_table(out, &ing.frames).unwrap();
    write_table(out, &det.responses).unwrap();
    write_table(out, &det.detections).unwrap();
    write_table(out, &gr.candidates).unwrap();
    write_table(out, &fu.clusters).unwrap();
    write_table(out, &fu.members).unwrap();
    (topo, ing, fu)
}

#[test]
fn mapping_is_deterministic_accurate_and_blind_to_goals() {
    let dir = tempfile::tempdir().unwrap();
    let world_dir = dir.path().join("w");
    let world: World = generate_world(Preset::Minival, Some(1), 11, &world_dir).unwrap();
    let scene = world.manifest.scenes[0].clone();
    let captures = dir.path().join("c");
    let house = world.house(&scene).unwrap();
    let params = SurveyParams { scale: 0.1, scene_index: 0, ..SurveyParams::default() };
    survey(&house, &captures.join(&scene), &params).unwrap();

    let (topo, ing, fu) = map_world(&world_dir, &captures, &dir.path().join("a"));
    // The survey visits the topology's nodes, and ingest finds them again from the capture alone.
    assert_eq!(ing.nodes.len(), topo.nodes.len());
    for (a, b) in ing.nodes.iter().zip(&topo.nodes) {
        assert!((a.x_m - b.x_m).abs() < 1e-9 && (a.y_m - b.y_m).abs() < 1e-9 && a.floor == b.floor);
    }
    assert_eq!(ing.views.len(), 4 * topo.nodes.len());
    assert!(ing.reports[0].problems.is_empty(), "{:?}", ing.reports[0].problems);
    assert!(!fu.clusters.is_empty());

    // Most grounded estimates land on objects of their category. Not all: furniture is made of parts, so a box
    // centre can fall between a chair's legs or through a plant onto the wall behind, boxes carry per-instance
    // bias, and the detector consistently mislabels some instances (sstg-world's detector and depth docs); on
    // this scene about 68 % land within 0.15 m of an object of their category.
    let candidates: Vec<sstg_tables::candidates::CandidateRow> =
        sstg_tables::io::read_table(&dir.path().join("a"), None).unwrap();
    let ok: Vec<_> = candidates.iter().filter(|c| c.status.as_str() == "ok").collect();
    let on_object = ok
        .iter()
        .filter(|c| {
            let p = [c.object_x_m.unwrap(), c.object_y_m.unwrap(), c.object_z_m.unwrap()];
            house
                .objects
                .iter()
                .filter(|o| o.category == c.category)
                .any(|o| (0..3).all(|i| p[i] >= o.aabb.min[i] - 0.15 && p[i] <= o.aabb.max[i] + 0.15))
        })
        .count();
    assert!(on_object * 100 >= ok.len() * 60, "{on_object} of {} estimates on an object", ok.len());

    // The same inputs give byte-identical tables.
    map_world(&world_dir, &captures, &dir.path().join("b"));
    let reference = files(&dir.path().join("a"));
    assert_eq!(files(&dir.path().join("b")), reference);

    // The information boundary: without the goals, or with other goals, mapping is byte-identical.
    let content = world_dir.join("content");
    let saved = dir.path().join("content.saved");
    std::fs::rename(&content, &saved).unwrap();
    map_world(&world_dir, &captures, &dir.path().join("no-goals"));
    assert_eq!(files(&dir.path().join("no-goals")), reference, "mapping read the goals");
    let other = generate_world(Preset::Minival, Some(1), 12, &dir.path().join("other")).unwrap();
    std::fs::create_dir_all(&content).unwrap();
    std::fs::copy(
        other.dir.join("content").join(format!("{}.json.gz", other.manifest.scenes[0])),
        content.join(format!("{scene}.json.gz")),
    )
    .unwrap();
    map_world(&world_dir, &captures, &dir.path().join("other-goals"));
    assert_eq!(files(&dir.path().join("other-goals")), reference, "mapping read the goals");
}
