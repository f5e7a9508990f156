//! Property-based fuzzing of every reader of outside input (`sstg_pipeline::fuzz::TARGETS`): proptest draws
//! edit lists over the targets' valid seeds, and any panic fails with the smallest edit list that causes it.
//! `sstg bench fuzz` runs the same targets on a million inputs each.

#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use sstg_pipeline::fuzz::{self, Edit, TARGETS};

fn edit() -> impl Strategy<Value = Edit> {
    let at = any::<usize>();
    prop_oneof![
        (at, any::<u8>()).prop_map(|(at, bit)| Edit::Flip { at, bit }),
        (at, any::<u8>()).prop_map(|(at, value)| Edit::Byte { at, value }),
        (at, any::<usize>(), any::<u8>()).prop_map(|(at, word, width)| Edit::Word { at, word, width }),
        (at, any::<usize>()).prop_map(|(at, token)| Edit::Token { at, token }),
        (at, 1usize..32).prop_map(|(at, len)| Edit::Remove { at, len }),
        (at, 1usize..64, any::<u8>()).prop_map(|(at, len, times)| Edit::Repeat { at, len, times }),
        at.prop_map(|at| Edit::Truncate { at }),
    ]
}

/// Cases per target in `tests/run.sh`: enough to reach every boundary rule of the readers in a few seconds.
const CASES: u32 = 1500;

fn check(name: &str) {
    let target = fuzz::target(name).unwrap_or_else(|| panic!("no fuzz target {name}"));
    let seeds = (target.seeds)();
    assert!(!seeds.is_empty());
    let config = ProptestConfig { cases: CASES, failure_persistence: None, ..ProptestConfig::default() };
    let mut runner = proptest::test_runner::TestRunner::new(config);
    let strategy = (0..seeds.len(), proptest::collection::vec(edit(), 0..8));
    let result = runner.run(&strategy, |(seed, edits)| {
        let input = fuzz::apply(&seeds[seed], &edits);
        (target.check)(&input);
        Ok(())
    });
    if let Err(e) = result {
        panic!("fuzz target {name}: {e}");
    }
}

#[test]
fn every_target_is_tested_here() {
    let names: Vec<&str> = TARGETS.iter().map(|t| t.name).collect();
    assert_eq!(
        names,
        [
            "mcap",
            "cdr",
            "map-image",
            "map-yaml",
            "bag-metadata",
            "image",
            "habitat",
            "pipeline",
            "setting",
            "replay",
            "detector-answer",
            "verifier-answer",
            "http-request",
            "serve-journal",
            "arrival-views"
        ],
        "a new target needs its test below"
    );
}

#[test]
fn mcap() {
    check("mcap");
}
#[test]
fn cdr() {
    check("cdr");
}
#[test]
fn map_image() {
    check("map-image");
}
#[test]
fn map_yaml() {
    check("map-yaml");
}
#[test]
fn bag_metadata() {
    check("bag-metadata");
}
#[test]
fn image() {
    check("image");
}
#[test]
fn habitat() {
    check("habitat");
}
#[test]
fn pipeline() {
    check("pipeline");
}
#[test]
fn setting() {
    check("setting");
}
#[test]
fn replay() {
    check("replay");
}
#[test]
fn detector_answer() {
    check("detector-answer");
}
#[test]
fn verifier_answer() {
    check("verifier-answer");
}

/// The seeds are valid inputs: each reader accepts every seed unchanged (so mutations start from deep inside
/// the format, not from its first check).
#[test]
fn seeds_are_accepted() {
    let mcap = (fuzz::target("mcap").unwrap().seeds)();
    let rec = sstg_ros::read::read_mcap_bytes(std::path::Path::new("seed.mcap"), &mcap[0]);
    assert!(rec.problems.is_empty(), "{:?}", rec.problems);
    assert_eq!(rec.messages.len(), 11);
    for seed in (fuzz::target("map-image").unwrap().seeds)() {
        sstg_nav::build::occupancy::parse_image(std::path::Path::new("seed"), &seed).unwrap();
    }
    for seed in (fuzz::target("map-yaml").unwrap().seeds)() {
        let text = String::from_utf8(seed).unwrap();
        sstg_nav::build::occupancy::parse_yaml(std::path::Path::new("seed.yaml"), &text).unwrap();
    }
    let names: Vec<Vec<String>> = (fuzz::target("bag-metadata").unwrap().seeds)()
        .iter()
        .map(|s| sstg_ros::read::metadata_files(std::path::Path::new("metadata.yaml"), std::str::from_utf8(s).unwrap()))
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(names, [vec!["bag_0.mcap".to_owned()], vec!["a_0.mcap".to_owned(), "a_1.mcap".to_owned()]]);
    let sizes: Vec<(u32, u32)> = (fuzz::target("image").unwrap().seeds)()
        .iter()
        .map(|s| {
            sstg_stages::ingest::compressed_size("jpeg", s).or_else(|_| sstg_stages::ingest::compressed_size("png", s))
        })
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(sizes, [(16, 8), (16, 8), (16, 8), (6, 6), (4, 4)]);
    for seed in (fuzz::target("habitat").unwrap().seeds)() {
        sstg_nav::build::habitat::parse(std::path::Path::new("seed.navmesh"), &seed).unwrap();
    }
    for seed in (fuzz::target("pipeline").unwrap().seeds)() {
        sstg_pipeline::spec::Pipeline::parse(std::str::from_utf8(&seed).unwrap()).unwrap();
    }
    for seed in (fuzz::target("replay").unwrap().seeds)() {
        let text = String::from_utf8(seed).unwrap();
        sstg_stages::detect::replay::ReplayDetector::parse(std::path::Path::new("r.jsonl"), &text).unwrap();
    }
}

/// The seeded generator `sstg bench fuzz` uses: deterministic, and catching (not propagating) a panic.
#[test]
fn the_bench_driver_counts_panics() {
    let boom = fuzz::Target {
        name: "boom",
        about: "panics on inputs that start with 0xff",
        seeds: || vec![vec![0xff, 1, 2, 3], vec![0, 1, 2, 3]],
        check: |b| assert!(b.first() != Some(&0xff), "starts with 0xff"),
    };
    let a = fuzz::fuzz(&boom, 2000, 7, |_| {});
    assert_eq!(a.inputs, 2000);
    assert!(a.panics > 0 && a.panics < 2000, "{}", a.panics);
    assert!(a.crashes[0].message.contains("0xff"), "{:?}", a.crashes[0]);
    assert_eq!(fuzz::fuzz(&boom, 2000, 7, |_| {}).panics, a.panics, "deterministic");
    let clean = fuzz::fuzz(fuzz::target("verifier-answer").unwrap(), 2000, 1, |_| {});
    assert_eq!((clean.inputs, clean.panics), (2000, 0));
}
#[test]
fn http_request() {
    check("http-request");
}
#[test]
fn serve_journal() {
    check("serve-journal");
}
#[test]
fn arrival_views() {
    check("arrival-views");
}

/// The service's seeds are inputs its readers take whole, so the mutations start from the deep paths.
#[test]
fn the_services_seeds_are_accepted_whole() {
    let seeds = |name: &str| (fuzz::target(name).unwrap().seeds)();
    for journal in seeds("serve-journal") {
        let (replay, _) = sstg_serve::journal::replay(std::path::Path::new("journal"), &journal).unwrap();
        let mut state = sstg_serve::state::State::default();
        for r in &replay.records {
            state.apply(serde_json::from_slice(r).unwrap()).unwrap();
        }
        assert_eq!(state.get("r000001").unwrap().legs.len(), 2);
    }
    for views in seeds("arrival-views") {
        let list: Vec<sstg_serve::views::ViewIn> = serde_json::from_slice(&views).unwrap();
        assert_eq!(sstg_serve::views::decode(&list).unwrap().len(), 4);
    }
    for request in seeds("http-request") {
        let mut conn = sstg_serve::http::Bytes::new(&request, 7);
        assert!(sstg_serve::http::read_request(&mut conn, &sstg_serve::http::Limits::default()).is_ok());
    }
}
