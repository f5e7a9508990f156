//! The stage cache as a user meets it: a parameter change re-runs exactly the stages below it, with the
//! results of a clean run; reruns are byte-identical; runs sharing a cache do not disturb each other.
//!
//! The pipeline is the minival one on a single scene with a coarser camera and fewer corruption seeds, so a
//! debug build runs each pipeline in tens of seconds.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use sstg_pipeline::run::{self, Options};
use sstg_pipeline::spec::Pipeline;

const SMALL: &str = r#"
name = "small"
[world]
preset = "minival"
scenes = 1
seed = 3
[survey]
scale = 0.125
[fuse]
min_support = 1
[evaluate.study]
seeds = 2
keep = [1.0, 0.5]
dropout = [0.0, 0.25]
false_positive = [0.0, 0.15]
[outputs]
tables = ["md", "csv"]
figures = false
"#;

fn pipeline(settings: &[&str]) -> Pipeline {
    let mut p = Pipeline::parse(SMALL).unwrap();
    for s in settings {
        p.set(s).unwrap();
    }
    p
}

fn go(p: &Pipeline, cache: &Path, out: &Path, settings: &[&str]) -> run::Summary {
    let opts = Options {
        cache: cache.to_path_buf(),
        out: out.to_path_buf(),
        settings: settings.iter().map(|s| (*s).to_owned()).collect(),
        progress: false,
    };
    run::run(p, &opts).unwrap()
}

/// Every file of a run except `navspace.json` (it names the run's own absolute path) and `report.md` (timings).
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = sstg_core::fsx::read_tree(dir).unwrap();
    out.retain(|rel, _| rel != "navspace.json" && rel != "report.md");
    out
}

fn same(a: &Path, b: &Path) {
    let (fa, fb) = (files(a), files(b));
    let names = |f: &BTreeMap<String, Vec<u8>>| f.keys().cloned().collect::<Vec<_>>();
    assert_eq!(names(&fa), names(&fb), "the runs hold different files");
    let differ: Vec<&String> = fa.iter().filter(|(k, v)| fb.get(*k) != Some(v)).map(|(k, _)| k).collect();
    assert!(differ.is_empty(), "files differ: {differ:?}");
}

fn ran(s: &run::Summary) -> Vec<String> {
    let mut v: Vec<String> = s.ran().into_iter().map(str::to_owned).collect();
    v.sort();
    v
}

#[test]
fn a_fuse_change_reruns_exactly_fuse_and_below_and_equals_a_clean_run() {
    let tmp = tempfile::tempdir().unwrap();
    let cache: PathBuf = tmp.path().join("cache");
    let base = pipeline(&[]);
    let first = go(&base, &cache, &tmp.path().join("r1"), &[]);
    assert_eq!(first.ran().len(), first.stages.len(), "a cold cache runs every stage");
    assert!(tmp.path().join("r1/outcomes").is_dir() && tmp.path().join("r1/tables/table4_ablation.md").is_file());

    // Unchanged: nothing runs, and the run is the same bytes.
    let again = go(&base, &cache, &tmp.path().join("r1"), &[]);
    assert!(again.ran().is_empty(), "ran {:?}", again.ran());

    // What --explain says before the change is made.
    let setting = ["fuse.cluster_radius_m=1.5"];
    let changed = pipeline(&setting);
    let opts = Options { cache: cache.clone(), out: tmp.path().join("r1"), settings: vec![], progress: false };
    let plans = run::explain(&changed, &opts).unwrap();
    let fuse = plans.iter().find(|p| p.id == "fuse").unwrap();
    assert!(fuse.runs && fuse.why.iter().any(|w| w.contains("cluster_radius_m: 1.2 → 1.5")), "{fuse:?}");
    let plan = plans.iter().find(|p| p.id == "plan.fused").unwrap();
    assert!(plan.runs && plan.why.iter().any(|w| w.contains("clusters comes from fuse")), "{plan:?}");
    assert!(!plans.iter().find(|p| p.id == "ingest").unwrap().runs);

    // The change re-runs fuse and only what reads it; the verifier is asked only about moved candidates.
    let refused = go(&changed, &cache, &tmp.path().join("r2"), &setting);
    assert_eq!(ran(&refused), ["evaluate.fused", "fuse", "plan.fused", "tables", "verify.fused"]);
    let verify = refused.stages.iter().find(|s| s.id == "verify.fused").unwrap();
    let hits = verify.report["candidates_from_answer_cache"].as_u64().unwrap();
    let asked = verify.report["candidates_verified"].as_u64().unwrap();
    assert!(hits > 0, "no candidate was answered from the per-candidate cache (asked {asked})");
    // Of the paper tables' queries, those over the topology alone (untouched by fuse) are kept, not run again.
    let queries = |s: &run::Summary, k: &str| s.stages.iter().find(|s| s.id == "tables").unwrap().report[k].as_u64();
    assert_eq!(queries(&first, "queries_kept"), Some(0));
    assert!(queries(&refused, "queries_kept").unwrap() >= 1, "{:?}", queries(&refused, "queries_kept"));
    assert!(queries(&refused, "queries_run").unwrap() >= 1);
    // Another format runs the tables stage and no query.
    let formats = ["outputs.tables=[\"md\", \"csv\", \"tex\"]"];
    let tex = go(&pipeline(&formats), &cache, &tmp.path().join("r1"), &formats);
    assert_eq!(ran(&tex), ["tables"]);
    assert_eq!(queries(&tex, "queries_run"), Some(0));
    assert!(tmp.path().join("r1/tables/table4_ablation.tex").is_file());

    // A clean run with that value, in a cache of its own, gives the same bytes.
    let clean = go(&changed, &tmp.path().join("clean-cache"), &tmp.path().join("r3"), &setting);
    assert_eq!(clean.ran().len(), clean.stages.len());
    same(&tmp.path().join("r2"), &tmp.path().join("r3"));
}

#[test]
fn reruns_with_the_same_inputs_are_byte_identical_and_runs_can_share_a_cache() {
    let tmp = tempfile::tempdir().unwrap();
    let p = pipeline(&["evaluate.studies=false"]);
    let one = go(&p, &tmp.path().join("c1"), &tmp.path().join("one"), &[]);
    assert_eq!(one.ran().len(), one.stages.len());
    // Two runs at once on one cold cache: each entry is built once, both runs complete.
    let shared = tmp.path().join("shared");
    std::thread::scope(|s| {
        let a = s.spawn(|| go(&p, &shared, &tmp.path().join("a"), &[]));
        let b = s.spawn(|| go(&p, &shared, &tmp.path().join("b"), &[]));
        let (a, b) = (a.join().unwrap(), b.join().unwrap());
        for st in &a.stages {
            let other = b.stages.iter().find(|x| x.id == st.id).unwrap();
            assert!(
                st.status == run::Status::Cached || other.status == run::Status::Cached,
                "{} was built by both runs",
                st.id
            );
        }
    });
    same(&tmp.path().join("one"), &tmp.path().join("a"));
    same(&tmp.path().join("one"), &tmp.path().join("b"));
    let entries = std::fs::read_dir(shared.join("fuse")).unwrap().flatten().count();
    assert_eq!(entries, 1, "one fuse entry, no temporary directory left behind");
}

#[test]
fn a_run_directory_that_is_not_a_run_is_left_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("mine");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("thesis.tex"), "precious").unwrap();
    let p = pipeline(&["evaluate.studies=false", "verify.variants=[]", "plan.variants=[\"camera_node\"]"]);
    let opts = Options { cache: tmp.path().join("c"), out: out.clone(), settings: vec![], progress: false };
    let err = run::run(&p, &opts).unwrap_err().to_string();
    assert!(err.contains("is not a run directory"), "{err}");
    assert_eq!(std::fs::read_to_string(out.join("thesis.tex")).unwrap(), "precious");
}

/// A quick pipeline: the camera-node variant only, no studies.
fn quick() -> Pipeline {
    pipeline(&["evaluate.studies=false", "verify.variants=[]", "plan.variants=[\"camera_node\"]"])
}

/// The first Parquet file under `dir`.
fn first_parquet(dir: &Path) -> PathBuf {
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().path()).collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "parquet") {
                return p;
            }
        }
    }
    panic!("no parquet file under {}", dir.display())
}

#[test]
fn a_file_changed_in_a_run_never_reaches_the_cache_and_a_damaged_entry_is_rebuilt() {
    let tmp = tempfile::tempdir().unwrap();
    let (cache, out) = (tmp.path().join("c"), tmp.path().join("r"));
    let p = quick();
    go(&p, &cache, &out, &[]);
    let before = files(&out);
    let lock = run::RunLock::read(&out).unwrap().unwrap();
    let ground = lock.stages.iter().find(|s| s.id == "ground").unwrap();
    let entry = cache.join("ground").join(&ground.key).join("candidates");
    let cached = std::fs::read(first_parquet(&entry)).unwrap();

    // Emptied in place in the run (made writable first, as a user who insists would): the cache entry keeps its
    // bytes, and the next run puts the file back from it.
    writable(&first_parquet(&out.join("candidates")));
    std::fs::write(first_parquet(&out.join("candidates")), b"").unwrap();
    assert_eq!(std::fs::read(first_parquet(&entry)).unwrap(), cached, "the run's copy is not the cache's file");
    let again = go(&p, &cache, &out, &[]);
    assert!(again.ran().is_empty(), "ran {:?}", again.ran());
    assert_eq!(files(&out), before);

    // Damaged in the cache itself: the entry is not served; the stage runs again and the run is the same bytes.
    std::fs::write(first_parquet(&entry), b"PAR1").unwrap();
    let rebuilt = go(&p, &cache, &out, &[]);
    assert!(rebuilt.ran().contains(&"ground"), "ran {:?}", rebuilt.ran());
    assert_eq!(std::fs::read(first_parquet(&entry)).unwrap(), cached);
    assert_eq!(files(&out), before);
    // A file added to an entry is damage too.
    std::fs::write(entry.join("extra.parquet"), b"x").unwrap();
    assert!(go(&p, &cache, &out, &[]).ran().contains(&"ground"));
}

/// Makes `path` writable (run directories' table files are read-only).
fn writable(path: &Path) {
    let mut perms = std::fs::metadata(path).unwrap().permissions();
    #[allow(clippy::permissions_set_readonly_false)] // a test that edits a run's file on purpose
    perms.set_readonly(false);
    std::fs::set_permissions(path, perms).unwrap();
}

/// Run directories share one read-only copy of each unchanged table (hard links to the entry's shared run copy),
/// never the cache's own file: a new run directory costs what changed. A file changed in place in one run
/// changes the others' copy, never the cache, and the next run makes a clean copy.
#[cfg(unix)]
#[test]
fn new_run_directories_share_one_copy_of_a_table_and_never_the_caches_file() {
    use std::os::unix::fs::MetadataExt;
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("c");
    let (a, b, c) = (tmp.path().join("a"), tmp.path().join("b"), tmp.path().join("c-run"));
    let p = quick();
    go(&p, &cache, &a, &[]);
    go(&p, &cache, &b, &["fuse.cluster_radius_m=1.4"]);
    let ino = |path: &Path| std::fs::metadata(path).unwrap().ino();
    let (in_a, in_b) = (first_parquet(&a.join("frames")), first_parquet(&b.join("frames")));
    assert_eq!(ino(&in_a), ino(&in_b), "two runs hold one copy of an unchanged table");
    assert!(std::fs::metadata(&in_a).unwrap().permissions().readonly());
    let lock = run::RunLock::read(&a).unwrap().unwrap();
    let ingest = lock.stages.iter().find(|s| s.id == "ingest").unwrap();
    let entry = first_parquet(&cache.join("ingest").join(&ingest.key).join("frames"));
    assert_ne!(ino(&entry), ino(&in_a), "never the cache's own file");
    let cached = std::fs::read(&entry).unwrap();

    writable(&in_a);
    std::fs::write(&in_a, b"edited").unwrap();
    assert_eq!(std::fs::read(&in_b).unwrap(), b"edited", "the runs share their copy");
    assert_eq!(std::fs::read(&entry).unwrap(), cached, "the cache does not");
    let again = go(&p, &cache, &c, &[]);
    assert!(again.ran().is_empty(), "ran {:?}", again.ran());
    assert_eq!(std::fs::read(first_parquet(&c.join("frames"))).unwrap(), cached, "a new run gets a clean copy");
    assert_ne!(ino(&first_parquet(&c.join("frames"))), ino(&in_a));
}

/// A re-run takes the tables it did not change from the run it replaces (hard links to the old run's copies,
/// never to the cache) when they still hold the cache entry's bytes; a file changed in the run, even keeping its
/// length, is copied again from the cache.
#[cfg(unix)]
#[test]
fn a_rerun_links_unchanged_tables_from_the_run_it_replaces_and_recopies_changed_ones() {
    use std::os::unix::fs::MetadataExt;
    let tmp = tempfile::tempdir().unwrap();
    let (cache, out) = (tmp.path().join("c"), tmp.path().join("r"));
    let p = quick();
    go(&p, &cache, &out, &[]);
    let before = files(&out);
    let ino = |path: &Path| std::fs::metadata(path).unwrap().ino();
    let (kept, changed) = (first_parquet(&out.join("candidates")), first_parquet(&out.join("views")));
    let kept_ino = ino(&kept);
    let mut bytes = std::fs::read(&changed).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0xff;
    sstg_core::fsx::write_atomic(&changed, &bytes).unwrap();
    let changed_ino = ino(&changed);

    let again = go(&p, &cache, &out, &[]);
    assert!(again.ran().is_empty(), "ran {:?}", again.ran());
    assert_eq!(files(&out), before, "the run holds the cache's bytes again");
    assert_eq!(ino(&kept), kept_ino, "an unchanged table is linked from the run it replaces");
    assert_ne!(ino(&changed), changed_ino, "a changed file is copied from the cache");
    let lock = run::RunLock::read(&out).unwrap().unwrap();
    let ground = lock.stages.iter().find(|s| s.id == "ground").unwrap();
    let cached = first_parquet(&cache.join("ground").join(&ground.key).join("candidates"));
    assert_ne!(ino(&cached), ino(&kept), "a run never shares a file with the cache");
}

#[test]
fn the_run_directory_stays_locked_while_what_follows_a_run_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    let opts = Options { cache: tmp.path().join("c"), out: out.clone(), settings: vec![], progress: false };
    let (_, locked) = run::run_then(&quick(), &opts, |s| {
        assert!(s.run.join(run::RUN_LOCK).is_file(), "the run is in place when `then` runs");
        let lock = std::fs::File::options().write(true).open(tmp.path().join(".r.lock")).unwrap();
        lock.try_lock().is_err()
    })
    .unwrap();
    assert!(locked, "another run could have written the directory meanwhile");
    let names: Vec<String> =
        std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(!names.iter().any(|n| n.contains("staging")), "{names:?}");
}

#[test]
fn places_a_run_cannot_replace_whole_are_refused_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let p = quick();
    let refuse = |out: PathBuf, cache: PathBuf, why: &str| {
        let opts = Options { cache, out: out.clone(), settings: vec![], progress: false };
        let err = run::run(&p, &opts).unwrap_err().to_string();
        assert!(err.contains(why), "{}: {err}", out.display());
    };
    refuse(PathBuf::from("."), tmp.path().join("c"), "is the current directory or one above it");
    refuse(PathBuf::from(".."), tmp.path().join("c"), "is the current directory or one above it");
    refuse(tmp.path().join("r"), tmp.path().join("r/cache"), "is inside --out");
    refuse(tmp.path().join("c/runs/r"), tmp.path().join("c"), "is inside --cache");
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 0, "nothing was written");
}

const MAINTENANCE: &str = r#"
name = "maintenance-small"
[world]
preset = "minival"
scenes = 1
seed = 3
[survey]
scale = 0.125
[maintenance]
moved = 0.4
removed = 0.2
resurvey = [0.5]
variants = ["fused"]
[outputs]
tables = ["md", "csv"]
figures = false
"#;

#[test]
fn a_maintenance_study_folds_a_resurvey_into_the_first_surveys_map() {
    let tmp = tempfile::tempdir().unwrap();
    let p = Pipeline::parse(MAINTENANCE).unwrap();
    let dag = sstg_pipeline::dag::build(&p).unwrap();
    let ids: Vec<&str> = dag.nodes.iter().map(|n| n.id.as_str()).collect();
    for id in ["rearrange", "survey", "resurvey.0.5", "resurvey.1.0", "gather.0.5", "changes", "costs", "tables"] {
        assert!(ids.contains(&id), "no stage {id} in {ids:?}");
    }
    for lane in ["stale", "updated-0.5", "fresh"] {
        for stage in ["ingest", "detect", "ground", "fuse", "plan", "evaluate"] {
            assert!(ids.contains(&format!("{lane}.{stage}").as_str()), "no {lane}.{stage}");
        }
    }
    // The mapping lanes read the changed world, never its goals: only the evaluator's stages read `changes`.
    let rearranged = sstg_pipeline::dag::Src::Out("rearrange".into(), "world");
    let gather = dag.node("gather.0.5").unwrap();
    assert!(
        gather
            .inputs
            .iter()
            .any(|(k, s)| k == "earlier_captures" && *s == sstg_pipeline::dag::Src::Out("survey".into(), "captures"))
    );
    assert!(dag.node("updated-0.5.detect").unwrap().inputs.iter().any(|(k, s)| k == "world" && *s == rearranged));
    for n in &dag.nodes {
        let stage = sstg_pipeline::stages::get(n.stage).unwrap();
        if !stage.evaluator() && n.stage != "tables" {
            assert!(
                !n.inputs.iter().any(|(k, _)| k == "object_changes" || k == "goals"),
                "{} reads ground truth",
                n.id
            );
        }
    }

    let s = go(&p, &tmp.path().join("cache"), &tmp.path().join("run"), &[]);
    let table = std::fs::read_to_string(tmp.path().join("run/tables/m1_maintenance.md")).unwrap();
    for map in ["stale (survey 1)", "updated (survey 1 + 0.5 re-survey)", "fresh (survey 2 alone)"] {
        assert!(table.contains(map), "{table}");
    }
    assert!(!tmp.path().join("run/tables/table4_ablation.md").exists(), "a maintenance run renders Table M1 alone");
    // The updated map's detector answered survey 1's nodes from the answer cache the stale map filled.
    let stale_nodes = s.stages.iter().find(|x| x.id == "stale.ingest").unwrap().report["rows.nodes"].as_u64().unwrap();
    let detect = s.stages.iter().find(|x| x.id == "updated-0.5.detect").unwrap();
    let notes = detect.report["notes"].to_string();
    assert!(notes.contains(&format!("{stale_nodes} from the answer cache")), "{notes}");
    let costs: Vec<sstg_tables::map_costs::MapCostRow> =
        sstg_tables::io::read_table(&tmp.path().join("run"), None).unwrap();
    assert_eq!(costs.iter().map(|c| c.lane.as_str()).collect::<Vec<_>>(), ["stale", "updated-0.5", "fresh"]);
    assert_eq!((costs[0].views_new, costs[0].requests_new), (0, 0));
    assert!(costs[1].views_new > 0 && costs[1].views_new < costs[2].views_new);
    assert_eq!(costs[1].views, costs[0].views + costs[1].views_new);
}

/// A map file named by a pipeline is its YAML and the image the YAML names: a new image under the same YAML is a
/// new input (a stage reading the map runs again), the same bytes the same digest.
#[test]
fn a_map_yaml_digest_covers_its_image() {
    let dir = tempfile::tempdir().unwrap();
    let yaml = dir.path().join("m.yaml");
    std::fs::write(
        &yaml,
        "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
    )
    .unwrap();
    std::fs::write(dir.path().join("m.pgm"), b"P5\n2 1\n255\n\xfe\xfe").unwrap();
    let first = sstg_pipeline::run::input_digest(&yaml).unwrap();
    assert_eq!(sstg_pipeline::run::input_digest(&yaml).unwrap(), first);
    std::fs::write(dir.path().join("m.pgm"), b"P5\n2 1\n255\n\xfe\x00").unwrap();
    assert_ne!(sstg_pipeline::run::input_digest(&yaml).unwrap(), first, "the image changed");
    // A file that is not a map is its own bytes, as before.
    let other = dir.path().join("notes.txt");
    std::fs::write(&other, "x").unwrap();
    assert!(sstg_pipeline::run::input_digest(&other).is_ok());
}

#[test]
fn a_control_with_pose_noise_surveys_again_and_one_without_shares_the_survey() {
    let text = format!(
        "{SMALL}\n[controls_world]\npreset = \"minival\"\nscenes = 1\nseed = 3\n\n[[control]]\nname = \"exact\"\n\n\
         [[control]]\nname = \"drifted\"\npose_noise = {{ drift_per_m = 0.001 }}\n"
    );
    let p = Pipeline::parse(&text).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let opts =
        Options { cache: dir.path().join("cache"), out: dir.path().join("run"), settings: Vec::new(), progress: false };
    let ids: Vec<String> = run::explain(&p, &opts).unwrap().into_iter().map(|x| x.id).collect();
    let surveys: Vec<&String> = ids.iter().filter(|id| id.starts_with("controls.survey.")).collect();
    assert_eq!(surveys, ["controls.survey.fov120", "controls.survey.fov120.drift0p001-0-0"], "{ids:?}");
    assert!(ids.iter().any(|id| id == "control.drifted.detect") && ids.iter().any(|id| id == "control.exact.detect"));
    let bad = format!("{text}\n").replace("drift_per_m = 0.001", "drift_per_m = -1.0");
    let err = run::explain(&Pipeline::parse(&bad).unwrap(), &opts).map(|_| ()).unwrap_err().to_string();
    assert!(err.contains("drift_per_m"), "{err}");
}
