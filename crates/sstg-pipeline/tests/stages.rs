//! The stage registry against what is committed: a stage whose parameter schema, inputs, outputs or output
//! table schemas change must change its `VERSION` too, or cached entries built by the old code would be served
//! for the new one. And only the evaluator lane declares ground truth as an input. And the tables stage runs only
//! the queries that see a change.
//!
//! `stage_fingerprints.txt` holds one line per stage: `name version fingerprint`. After a deliberate change
//! (with the version bumped), record it with `SSTG_BLESS=1 cargo test -p sstg-pipeline --test stages`.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde_json::Value;
use sstg_pipeline::stages::STAGES;
use sstg_stage_api::Port;

const FILE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/stage_fingerprints.txt");

/// The shape of a parameter value: its keys and the types of its leaves, not their values (a default's value
/// is in every cache key already).
fn shape(v: &Value) -> Value {
    match v {
        Value::Object(m) => Value::Object(m.iter().map(|(k, v)| (k.clone(), shape(v))).collect()),
        Value::Array(a) => Value::Array(a.first().map(shape).into_iter().collect()),
        Value::Null => "null".into(),
        Value::Bool(_) => "bool".into(),
        Value::Number(_) => "number".into(),
        Value::String(_) => "string".into(),
    }
}

fn port(p: &Port) -> String {
    match p {
        Port::Table { name, schema_version } => format!("table {name} v{schema_version}"),
        Port::Path(name) => format!("path {name}"),
        Port::Family(pattern) => format!("family {pattern}"),
    }
}

fn fingerprints() -> BTreeMap<&'static str, (u32, String)> {
    STAGES
        .iter()
        .map(|s| {
            let defaults = s.defaults();
            let inputs: Vec<String> = s
                .inputs(&defaults)
                .unwrap()
                .iter()
                .map(|i| format!("{}{}", port(&i.port), if i.optional { " optional" } else { "" }))
                .collect();
            let outputs: Vec<String> = s.outputs().iter().map(port).collect();
            let text = serde_json::json!({
                "params": shape(&defaults), "inputs": inputs, "outputs": outputs, "nav": s.nav(),
            })
            .to_string();
            let digest = sstg_core::ids::sha256_hex(text.as_bytes());
            (s.name(), (s.version(), digest[..16].to_owned()))
        })
        .collect()
}

#[test]
fn a_stage_that_changes_shape_changes_its_version() {
    let now = fingerprints();
    if std::env::var("SSTG_BLESS").is_ok_and(|v| v == "1") {
        let text = now.iter().fold(String::new(), |mut s, (n, (v, f))| {
            let _ = writeln!(s, "{n} {v} {f}");
            s
        });
        std::fs::write(FILE, text).unwrap();
        return;
    }
    let committed = std::fs::read_to_string(FILE).unwrap();
    let mut recorded = BTreeMap::new();
    for line in committed.lines().filter(|l| !l.trim().is_empty()) {
        let parts: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(parts.len(), 3, "{FILE}: expected `name version fingerprint`, got {line:?}");
        recorded.insert(parts[0].to_owned(), (parts[1].parse::<u32>().unwrap(), parts[2].to_owned()));
    }
    let mut problems = Vec::new();
    for (name, (version, fp)) in &now {
        match recorded.get(*name) {
            None => problems.push(format!("{name}: a new stage; record it (SSTG_BLESS=1)")),
            Some((v, f)) if v == version && f != fp => problems.push(format!(
                "{name}: its parameters, inputs or outputs changed but VERSION is still {version}; bump it, then \
                 record it (SSTG_BLESS=1)"
            )),
            Some((v, f)) if v != version || f != fp => {
                problems.push(format!("{name}: version {v} → {version}; record it (SSTG_BLESS=1)"));
            }
            Some(_) => {}
        }
    }
    for name in recorded.keys() {
        if !now.contains_key(name.as_str()) {
            problems.push(format!("{name}: no longer a stage; record it (SSTG_BLESS=1)"));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn only_the_evaluator_lane_reads_ground_truth() {
    let truth = <sstg_tables::goals::GoalRow as sstg_tables::Table>::NAME;
    for s in STAGES {
        let reads_truth = s.inputs(&s.defaults()).unwrap().iter().any(|i| i.port.name() == truth);
        assert!(!reads_truth || s.evaluator(), "{} reads {truth} but is not in the evaluator lane", s.name());
    }
    let evaluators: Vec<&str> = STAGES.iter().filter(|s| s.evaluator()).map(|s| s.name()).collect();
    assert_eq!(evaluators, ["episodes", "evaluate", "studies", "changes"]);
    // What a changed world changed is ground truth too: no stage reads it (only the tables do, from the run).
    let changes = <sstg_tables::object_changes::ObjectChangeRow as sstg_tables::Table>::NAME;
    for s in STAGES {
        assert!(
            !s.inputs(&s.defaults()).unwrap().iter().any(|i| i.port.name() == changes),
            "{} reads {changes}",
            s.name()
        );
    }
}

#[test]
fn stage_names_are_unique_and_outputs_declared_once() {
    let mut names: Vec<&str> = STAGES.iter().map(|s| s.name()).collect();
    names.sort_unstable();
    let n = names.len();
    names.dedup();
    assert_eq!(names.len(), n, "two stages share a name");
    for s in STAGES {
        let mut outs: Vec<&str> = s.outputs().iter().map(Port::name).collect();
        outs.sort_unstable();
        let n = outs.len();
        outs.dedup();
        assert_eq!(outs.len(), n, "{} declares an output twice", s.name());
    }
}

#[test]
fn parameters_are_checked_where_they_are_made() {
    for s in STAGES {
        s.configure(None, &[]).unwrap_or_else(|e| panic!("{}: the defaults are refused: {e}", s.name()));
    }
    let fuse = sstg_pipeline::stages::get("fuse").unwrap();
    let set = |k: &str, v: &str| vec![(k.to_owned(), v.to_owned())];
    let e = fuse.configure(None, &set("cluster_radius_m", "-1")).unwrap_err().to_string();
    assert!(e.contains("fuse.cluster_radius_m = -1") && e.contains("(0, 100]"), "{e}");
    let e = fuse.configure(None, &set("keep_single_confidence", "2")).unwrap_err().to_string();
    assert!(e.contains("keep_single_confidence = 2"), "{e}");
    let studies = sstg_pipeline::stages::get("studies").unwrap();
    let e = studies.configure(None, &set("seeds", "100000000")).unwrap_err().to_string();
    assert!(e.contains("study.seeds"), "{e}");
    // A pipeline file can say nan (TOML has it); it is refused before anything runs, naming the stage.
    let text = "name = \"x\"\n[world]\npreset = \"minival\"\n[ground]\nstandoff_m = nan\n";
    let p = sstg_pipeline::spec::Pipeline::parse(text).unwrap();
    let e = sstg_pipeline::dag::build(&p).unwrap_err().to_string();
    assert!(e.contains("stage ground") && e.contains("standoff_m = NaN"), "{e}");
}

/// The tables stage over a run, with the digests the runner would give it (`<table>#0` for each table), keeping
/// its query results in `cache`: its report and the files it wrote.
fn render_tables(
    params: &sstg_pipeline::stages::TablesParams,
    run: &std::path::Path,
    digests: &BTreeMap<String, String>,
    cache: &std::path::Path,
    out: &std::path::Path,
) -> (BTreeMap<String, Value>, BTreeMap<String, Vec<u8>>) {
    use sstg_stage_api::{Ctx, Quiet, Stage, paths};
    let _ = std::fs::remove_dir_all(out);
    std::fs::create_dir_all(out).unwrap();
    let ctx = Ctx {
        out,
        outputs: BTreeMap::new(),
        inputs: BTreeMap::from([(paths::RUN.to_owned(), run.to_path_buf())]),
        digests: digests.clone(),
        nav: None,
        answers: Some(cache.to_path_buf()),
        scene: None,
        progress: &Quiet,
    };
    let report = sstg_pipeline::stages::Tables::run(params, &ctx).unwrap().to_json();
    (report, sstg_core::fsx::read_tree(out).unwrap())
}

/// The tables stage runs only the queries that see a change: none on the same inputs, one when one query's text
/// changes, those that read a table when that table changes; and the files are those of running every query.
#[test]
fn the_tables_stage_runs_only_the_queries_that_see_a_change() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    sstg_tables::sample::write_tables_fixture(&run).unwrap();
    let have: Vec<String> = std::fs::read_dir(&run)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| sstg_tables::lookup(n).is_some())
        .collect();
    let mut digests: BTreeMap<String, String> = have.iter().map(|t| (format!("{t}#0"), format!("{t}-1"))).collect();
    let runnable: Vec<_> = sstg_sql::paper_tables::all()
        .into_iter()
        .filter(|t| sstg_sql::paper_tables::missing_inputs(t, &have).is_none())
        .collect();
    assert!(runnable.len() >= 5 && runnable.iter().any(|t| t.name == "s3_topology"), "{have:?}");
    let figure = |r: &BTreeMap<String, Value>, k: &str| r[k].as_u64().unwrap() as usize;
    let params = sstg_pipeline::stages::TablesParams::new(&[
        sstg_sql::paper_tables::Format::Md,
        sstg_sql::paper_tables::Format::Csv,
    ]);
    let (cache, out) = (tmp.path().join("cache"), tmp.path().join("out"));

    let (first, all_run) = render_tables(&params, &run, &digests, &cache, &out);
    assert_eq!((figure(&first, "queries_run"), figure(&first, "queries_kept")), (runnable.len(), 0));
    // The same inputs: nothing runs, the same bytes.
    let (again, files) = render_tables(&params, &run, &digests, &cache, &out);
    assert_eq!((figure(&again, "queries_run"), figure(&again, "queries_kept")), (0, runnable.len()));
    assert_eq!(files, all_run);
    // Another format: nothing runs.
    let tex = sstg_pipeline::stages::TablesParams::new(&[sstg_sql::paper_tables::Format::Tex]);
    let (formats, files) = render_tables(&tex, &run, &digests, &cache, &out);
    assert_eq!(figure(&formats, "queries_run"), 0);
    assert!(files.contains_key("tables/table4_ablation.tex"), "{:?}", files.keys());

    // One query edited: it alone runs, and says what the edit says.
    let mut edited = params.clone();
    let sql = edited.sql.get_mut("s3_topology").unwrap();
    *sql = sql.replace("\"Edges\"", "\"Links\"");
    let (one, files) = render_tables(&edited, &run, &digests, &cache, &out);
    assert_eq!(figure(&one, "queries_run"), 1);
    let differ: Vec<&String> = files.iter().filter(|(k, v)| all_run.get(*k) != Some(v)).map(|(k, _)| k).collect();
    assert_eq!(differ, ["tables/s3_topology.csv", "tables/s3_topology.md"]);
    assert!(String::from_utf8_lossy(&files["tables/s3_topology.md"]).contains("| Split / scene | Nodes | Links |"));

    // One table changed: exactly the queries that read it run.
    digests.insert("nodes#0".into(), "nodes-2".into());
    let (nodes, files) = render_tables(&params, &run, &digests, &cache, &out);
    let reading = runnable.iter().filter(|t| t.needs.iter().any(|n| n == "nodes")).count();
    assert!(reading >= 2);
    assert_eq!(figure(&nodes, "queries_run"), reading);
    assert_eq!(files, all_run);

    // A query is keyed by the tables its plan reads, not by its `-- needs:` line: one that reads `clusters`
    // without declaring it runs again when `clusters` changes.
    let mut undeclared = params.clone();
    let sql = undeclared.sql.get_mut("s3_topology").unwrap();
    *sql = sql.replace(
        "FROM nodes GROUP BY",
        "FROM nodes WHERE scene_id NOT IN (SELECT scene_id FROM clusters WHERE cluster_id < 0) GROUP BY",
    );
    assert_eq!(figure(&render_tables(&undeclared, &run, &digests, &cache, &out).0, "queries_run"), 1);
    digests.insert("clusters#0".into(), "clusters-2".into());
    let (clusters, files) = render_tables(&undeclared, &run, &digests, &cache, &out);
    let declaring = runnable.iter().filter(|t| t.needs.iter().any(|n| n == "clusters")).count();
    assert!(
        declaring >= 1 && !runnable.iter().any(|t| t.name == "s3_topology" && t.needs.contains(&"clusters".into()))
    );
    assert_eq!(figure(&clusters, "queries_run"), declaring + 1);
    assert_eq!(files, all_run);

    // Kept results that do not read back are run again, not trusted and not an error.
    let mut kept = Vec::new();
    let mut stack = vec![cache.join(sstg_pipeline::stages::QUERIES_DIR)];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() { stack.push(p) } else { kept.push(p) }
        }
    }
    assert!(kept.len() >= runnable.len() + 1 + reading + 2 + declaring, "{kept:?}");
    for p in &kept {
        std::fs::write(p, b"[[\"half").unwrap();
    }
    let (broken, files) = render_tables(&params, &run, &digests, &cache, &out);
    assert_eq!(figure(&broken, "queries_run"), runnable.len());
    assert_eq!(files, all_run);
}
