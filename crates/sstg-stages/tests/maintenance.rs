//! Several surveys in one map: a house surveyed, changed (`sstg world rearrange`) and re-surveyed in part is
//! ingested as one scene of two epochs, detected with the house each view shows, and fused over time; one
//! survey gives today's fusion byte for byte; the changed world's goals and change list reach no mapping
//! output; overlapping surveys and a survey of another house are refused.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

mod common;
use std::path::{Path, PathBuf};

use common::{copy_tree, files};
use sstg_episodes::rearrange::{RearrangeParams, rearrange_world};
use sstg_episodes::world::generate_world;
use sstg_stages::detect::sim::SimDetector;
use sstg_stages::navspace::{NavSource, NavSpace};
use sstg_stages::{detect, fuse, ground, ingest};
use sstg_tables::io::write_table;
use sstg_world::survey::{NodeSubset, SurveyParams, survey_at};
use sstg_world::world::{Preset, World};

/// Surveys `scene` of `world` at `epoch` (where the first survey stood, for a changed world) into `out/<scene>`.
fn survey_of(world: &World, scene: &str, epoch: u32, nodes: NodeSubset, out: &Path) -> PathBuf {
    let params = SurveyParams { scale: 0.1, scene_index: 0, epoch, nodes, ..SurveyParams::default() };
    let dir = out.join(scene);
    let positions = world.survey_positions(scene).unwrap();
    survey_at(&world.house(scene).unwrap(), &dir, &params, positions.as_deref()).unwrap();
    dir
}

/// The mapping tables of the captures in `captures` (its layout as the stage reads it), with `world`'s
/// navigable space and simulated detector.
struct Map {
    ingest: ingest::Output,
    detect: detect::Output,
    fuse: fuse::Output,
}

fn map(world: &Path, captures: &Path, out: &Path) -> sstg_stages::Result<Map> {
    let space = NavSpace::new(NavSource::World(world.to_path_buf()));
    let recordings = sstg_stages::capture_scenes(captures)?;
    let caps: Vec<ingest::Capture<'_>> = recordings
        .iter()
        .flat_map(|(s, paths)| paths.iter().map(move |p| ingest::Capture { scene_id: s, scene_index: 0, path: p }))
        .collect();
    let ing = ingest::run(&caps, &space, &ingest::Params::default())?;
    let p = detect::Params::default();
    let det = detect::run(&ing.views, &SimDetector::new(&p.profile, p.seed, world, captures, None)?, &p)?;
    let inputs = ground::Inputs {
        nodes: &ing.nodes,
        views: &ing.views,
        frames: ground::Frames::Rows(&ing.frames),
        detections: &det.detections,
    };
    let gr = ground::run(&inputs, &space, &ground::Params::default())?;
    write_table(out, &ing.frames)?;
    let surveys = fuse::Surveys { views: &ing.views, frames: Some(out) };
    let fu = fuse::run_over_time(&gr.candidates, &surveys, &space, &fuse::Params::default())?;
    write_table(out, &ing.nodes)?;
    write_table(out, &ing.views)?;
    write_table(out, &det.responses)?;
    write_table(out, &det.detections)?;
    write_table(out, &gr.candidates)?;
    write_table(out, &fu.clusters)?;
    write_table(out, &fu.members)?;
    write_table(out, &fu.evidence)?;
    Ok(Map { ingest: ing, detect: det, fuse: fu })
}

#[test]
fn a_changed_house_resurveyed_is_one_map_over_time() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let before = generate_world(Preset::Minival, Some(1), 11, &d.join("w1")).unwrap();
    let scene = before.manifest.scenes[0].clone();
    let change = RearrangeParams { seed: 3, moved: 0.4, removed: 0.2, added: 0.1 };
    let (after, changes) = rearrange_world(&before, &change, &d.join("w2")).unwrap();
    assert_eq!(after.manifest.epoch, 2);
    assert!(!changes[0].moved.is_empty() && !changes[0].removed.is_empty());
    // A survey of the changed house is a later survey.
    assert!(after.check_survey_epoch(1).unwrap_err().contains("epoch 2 or later"));

    let first = survey_of(&before, &scene, 1, NodeSubset::All, &d.join("c1"));
    let again = survey_of(&after, &scene, 2, NodeSubset::Fraction(0.5), &d.join("c2"));
    let gathered = d.join("both");
    copy_tree(&first, &gathered.join(&scene).join("survey-01"));
    copy_tree(&again, &gathered.join(&scene).join("survey-02"));

    // Survey 1 alone, mapped in the changed world (the robot's current navigable space): the house it saw is
    // the one the simulated detector answers with.
    let stale = map(&after.dir, &d.join("c1"), &d.join("stale")).unwrap();
    let then = map(&before.dir, &d.join("c1"), &d.join("then")).unwrap();
    assert_eq!(stale.detect.responses, then.detect.responses, "epoch-1 views are answered with the house of epoch 1");

    let both = map(&after.dir, &gathered, &d.join("updated")).unwrap();
    let n1 = stale.ingest.nodes.len() as u32;
    let epochs: Vec<u32> = both.ingest.views.iter().map(|v| v.epoch).collect();
    assert!(epochs.contains(&1) && epochs.contains(&2));
    // Survey 1's views, nodes and answers are the stale map's; survey 2's nodes are numbered after them, and
    // its stamps are later.
    let first_views: Vec<_> = both.ingest.views.iter().filter(|v| v.epoch == 1).cloned().collect();
    assert_eq!(first_views, stale.ingest.views);
    assert!(both.ingest.views.iter().filter(|v| v.epoch == 2).all(|v| v.node_id >= n1));
    let last_first = first_views.iter().map(|v| v.stamp_ns).max().unwrap();
    assert!(both.ingest.views.iter().filter(|v| v.epoch == 2).all(|v| v.stamp_ns > last_first));
    let answered: Vec<_> = both.detect.responses.iter().filter(|r| r.node_id < n1).cloned().collect();
    assert_eq!(answered, stale.detect.responses);

    // With one survey, fusion over time is today's fusion byte for byte.
    let space = NavSpace::new(NavSource::World(after.dir.clone()));
    let candidates: Vec<sstg_tables::candidates::CandidateRow> =
        sstg_tables::io::read_table(&d.join("stale"), None).unwrap();
    let today = fuse::run(&candidates, &space, &fuse::Params::default()).unwrap();
    assert_eq!((&today.clusters, &today.members), (&stale.fuse.clusters, &stale.fuse.members));
    assert_eq!(stale.fuse.misses, 0);
    let (a, b) = (d.join("today"), d.join("over-time"));
    write_table(&a, &today.clusters).unwrap();
    write_table(&a, &today.members).unwrap();
    write_table(&b, &stale.fuse.clusters).unwrap();
    write_table(&b, &stale.fuse.members).unwrap();
    assert_eq!(files(&a), files(&b));

    // Over time: survey 2's views that should have seen a hypothesis of survey 1 and did not are misses; the
    // hypotheses they take out of H^F stand mostly where the changed house has no object of their category.
    assert!(both.fuse.misses > 0);
    let gone: Vec<_> = both
        .fuse
        .clusters
        .iter()
        .filter(|c| {
            !c.retained
                && both.fuse.evidence.iter().any(|e| {
                    (&e.category, e.cluster_id) == (&c.category, c.cluster_id)
                        && e.state == sstg_tables::cluster_evidence::State::Missed
                })
        })
        .collect();
    assert!(!gone.is_empty(), "no hypothesis left H^F");
    let house = after.house(&scene).unwrap();
    let still_there = gone
        .iter()
        .filter(|c| {
            house.objects.iter().filter(|o| o.category == c.category).any(|o| {
                let centre = [f64::midpoint(o.aabb.min[0], o.aabb.max[0]), f64::midpoint(o.aabb.min[1], o.aabb.max[1])];
                (centre[0] - c.object_x_m).hypot(centre[1] - c.object_y_m) < 1.0
            })
        })
        .count();
    assert!(still_there * 2 <= gone.len(), "{still_there} of {} gone hypotheses still have their object", gone.len());
    // Their history stays: a `seen` row of epoch 1 and a `missed` row of epoch 2.
    let c = gone[0];
    let rows: Vec<_> =
        both.fuse.evidence.iter().filter(|e| (&e.category, e.cluster_id) == (&c.category, c.cluster_id)).collect();
    assert_eq!(rows.iter().map(|e| (e.epoch, e.state.as_str())).collect::<Vec<_>>(), [(1, "seen"), (2, "missed")]);
    assert!(rows[1].q_after < 0.5 && rows[1].q_after < rows[0].q_after, "{rows:?}");

    // The same inputs give byte-identical tables; the changed world's goals and change list reach none of them.
    let reference = files(&d.join("updated"));
    let content = after.dir.join("content");
    std::fs::rename(&content, d.join("content.saved")).unwrap();
    map(&after.dir, &gathered, &d.join("no-goals")).unwrap();
    assert_eq!(files(&d.join("no-goals")), reference, "mapping read the changed world's goals or changes");

    // Two surveys with overlapping stamps are refused, naming both.
    let twice = d.join("twice");
    copy_tree(&first, &twice.join(&scene).join("survey-01"));
    copy_tree(&first, &twice.join(&scene).join("survey-02"));
    let err = map(&after.dir, &twice, &d.join("x")).err().unwrap().to_string();
    assert!(err.contains("overlap in time") && err.contains("survey-01") && err.contains("survey-02"), "{err}");

    // A survey of another house given as the re-survey is refused.
    let other = generate_world(Preset::Minival, Some(1), 12, &d.join("w3")).unwrap();
    let other_scene = other.manifest.scenes[0].clone();
    let elsewhere = survey_of(&other, &other_scene, 2, NodeSubset::All, &d.join("c3"));
    let wrong = d.join("wrong");
    copy_tree(&first, &wrong.join(&scene).join("survey-01"));
    copy_tree(&elsewhere, &wrong.join(&scene).join("survey-02"));
    let err = map(&after.dir, &wrong, &d.join("y")).err().unwrap().to_string();
    assert!(err.contains("is not a survey of the house") && err.contains("free space"), "{err}");
}
