//! `sstg run` as a user runs it: a run killed mid-stage and started again gives the results of an uninterrupted
//! run; `--explain` runs nothing; bad pipeline files and settings are refused with the valid keys.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::server::{Server, get, post};

const SMALL: &str = r#"
name = "small"
[world]
preset = "minival"
scenes = 1
seed = 5
[survey]
scale = 0.125
[fuse]
min_support = 1
[evaluate]
studies = false
[outputs]
tables = ["md"]
figures = true
"#;

fn sstg(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sstg"));
    c.args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn tables(run: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![run.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let rel = p.strip_prefix(run).unwrap().to_string_lossy().into_owned();
            if p.is_dir() {
                stack.push(p);
            } else if rel.ends_with(".parquet") || rel.starts_with("tables/") || rel == "run.lock" {
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn a_run_killed_mid_stage_completes_on_the_next_start_with_the_same_results() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("small.toml");
    std::fs::write(&file, SMALL).unwrap();
    let f = file.to_str().unwrap();
    let cache = tmp.path().join("cache");
    let run = tmp.path().join("run");
    let (c, r) = (cache.to_str().unwrap(), run.to_str().unwrap());

    let killed = sstg(&["run", f, "--out", r, "--cache", c], &[("SSTG_ABORT_IN_STAGE", "ground")]);
    assert!(!killed.status.success(), "the run should have died in ground: {}", text(&killed));
    assert!(!run.exists(), "a killed run leaves no run directory");
    let ground: Vec<String> = std::fs::read_dir(cache.join("ground"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(ground.iter().all(|n| n.starts_with('.') && n.contains(".staging-")), "only a staging entry: {ground:?}");

    let explain = sstg(&["run", f, "--out", r, "--cache", c, "--explain"], &[]);
    assert!(explain.status.success(), "{}", text(&explain));
    let said = text(&explain);
    assert!(said.contains("ingest") && said.contains("cached"), "{said}");
    assert!(!run.exists(), "--explain runs nothing");

    let resumed = sstg(&["run", f, "--out", r, "--cache", c], &[]);
    assert!(resumed.status.success(), "{}", text(&resumed));
    let said = text(&resumed);
    assert!(said.contains("from the cache"), "{said}");
    assert!(run.join("report.md").is_file() && run.join("figures").is_dir(), "{said}");

    let clean_run = tmp.path().join("clean");
    let clean_cache = tmp.path().join("clean-cache");
    let clean = sstg(&["run", f, "--out", clean_run.to_str().unwrap(), "--cache", clean_cache.to_str().unwrap()], &[]);
    assert!(clean.status.success(), "{}", text(&clean));
    assert_eq!(tables(&run), tables(&clean_run), "the resumed run differs from an uninterrupted one");
}

/// A stage's warning reaches stderr whether the stage runs or comes from the cache: here a topology node cap the
/// house outgrows, which the run still completes with.
#[test]
fn a_stage_warning_is_said_when_it_runs_and_when_it_is_cached() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("small.toml");
    std::fs::write(&file, SMALL).unwrap();
    let (run, cache) = (tmp.path().join("run"), tmp.path().join("cache"));
    let args = ["run", file.to_str().unwrap(), "--out", run.to_str().unwrap(), "--cache", cache.to_str().unwrap()];
    let args = [&args[..], &["--set", "topology.max_nodes=30"]].concat();
    for pass in ["ran", "cached"] {
        let o = sstg(&args, &[]);
        let said = text(&o);
        assert!(o.status.success(), "{said}");
        assert!(said.contains("topology: warning: ") && said.contains("node cap of 30 bound"), "{pass}: {said}");
    }
}

#[test]
fn bad_pipelines_and_settings_name_what_is_valid() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("bad.toml");
    std::fs::write(&file, "name = \"bad\"\n[world]\n[fuse]\nradius_m = 2\n").unwrap();
    let o = sstg(&["run", file.to_str().unwrap(), "--explain"], &[]);
    assert!(!o.status.success());
    let said = text(&o);
    assert!(said.contains("bad.toml") && said.contains("radius_m") && said.contains("cluster_radius_m"), "{said}");

    let good = tmp.path().join("good.toml");
    std::fs::write(&good, SMALL).unwrap();
    let o = sstg(&["run", good.to_str().unwrap(), "--explain", "--set", "fuse.radius=1"], &[]);
    assert!(!o.status.success());
    assert!(text(&o).contains("cluster_radius_m (now 1.2)"), "{}", text(&o));
    let o = sstg(&["run", tmp.path().join("missing.toml").to_str().unwrap()], &[]);
    assert!(!o.status.success() && text(&o).contains("missing.toml"), "{}", text(&o));
}

/// A one-scene world generated into `dir/w` and surveyed (at a twentieth of the images) into `dir/bags`, as a
/// robot's recording would be; its scene id.
fn surveyed_bags(dir: &Path) -> String {
    let (w, c) = (dir.join("w"), dir.join("bags"));
    let p = |x: &Path| x.to_str().unwrap().to_owned();
    let made =
        sstg(&["world", "generate", "--preset", "minival", "--scenes", "1", "--seed", "5", "--out", &p(&w)], &[]);
    assert!(made.status.success(), "{}", text(&made));
    let surveyed = sstg(&["world", "survey", "--world", &p(&w), "--out", &p(&c), "--scale", "0.05"], &[]);
    assert!(surveyed.status.success(), "{}", text(&surveyed));
    std::fs::read_dir(&c).unwrap().next().unwrap().unwrap().file_name().into_string().unwrap()
}

#[test]
fn a_pipeline_over_recorded_bags_with_replayed_answers_maps_and_renders_what_it_can() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |x: &Path| x.to_str().unwrap().to_owned();
    let scene = surveyed_bags(tmp.path());
    let raw = r#"{"detections":[{"view_index":0,"category":"chair","bbox_norm":[0.4,0.4,0.6,0.6],"confidence":0.9}]}"#;
    let line = |node: u32| serde_json::json!({"scene_id": scene, "node_id": node, "raw": raw}).to_string();
    std::fs::write(tmp.path().join("answers.jsonl"), [line(0), line(1)].join("\n")).unwrap();
    // Paths in a pipeline file are relative to it; the navigable space is the bags' own /map.
    std::fs::write(
        tmp.path().join("bags.toml"),
        "name = \"bags\"\n[capture]\npath = \"bags\"\n[detect]\nbackend = \"replay\"\n[replay]\ndetect = \
         \"answers.jsonl\"\n",
    )
    .unwrap();
    let run = tmp.path().join("run");
    let cache = tmp.path().join("cache");
    let toml = tmp.path().join("bags.toml");
    let o = sstg(&["run", &p(&toml), "--out", &p(&run), "--cache", &p(&cache)], &[]);
    assert!(o.status.success(), "{}", text(&o));
    for t in ["nodes", "edges", "views", "detections", "candidates", "clusters", "tables/s3_topology.md"] {
        assert!(run.join(t).exists(), "{t} missing: {}", text(&o));
    }
    assert!(!run.join("outcomes").exists(), "no episodes, so no evaluation");
    let nav = std::fs::read_to_string(run.join("navspace.json")).unwrap();
    assert!(nav.contains("capture"), "{nav}");
    // The answers file is an input by content: editing it re-runs detection.
    std::fs::write(tmp.path().join("answers.jsonl"), line(0)).unwrap();
    let o = sstg(&["run", &p(&toml), "--out", &p(&run), "--cache", &p(&cache), "--explain"], &[]);
    let said = text(&o);
    assert!(said.contains("detect") && said.contains("input replay changed"), "{said}");
}

/// A robot's own category: replayed detections labelled `toy` are kept when `detect.categories` lists it, and
/// `sstg nav "find the toy"` plans to them (a phrase from `--synonyms` too); with the default six they are
/// rejected, and the request says the map has no such category.
#[test]
fn a_category_of_the_robots_own_is_mapped_and_found() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |x: &Path| x.to_str().unwrap().to_owned();
    let scene = surveyed_bags(tmp.path());
    let item = |view: u32, category: &str, x: f64| {
        serde_json::json!({"view_index": view, "category": category, "bbox_norm": [x, 0.5, x + 0.2, 0.8],
                           "confidence": 0.9})
    };
    let raw = serde_json::json!({"detections": [item(0, "toy", 0.4), item(2, "chair", 0.3)]}).to_string();
    let lines: Vec<String> =
        (0..4).map(|node| serde_json::json!({"scene_id": scene, "node_id": node, "raw": raw}).to_string()).collect();
    std::fs::write(tmp.path().join("answers.jsonl"), lines.join("\n")).unwrap();
    let pipeline = |name: &str, categories: &str| {
        let file = tmp.path().join(format!("{name}.toml"));
        std::fs::write(
            &file,
            format!(
                "name = \"{name}\"\n[capture]\npath = \"bags\"\n[detect]\nbackend = \"replay\"\n{categories}[replay]\n\
                 detect = \"answers.jsonl\"\n"
            ),
        )
        .unwrap();
        let (run, cache) = (tmp.path().join(name), tmp.path().join("cache"));
        let o = sstg(&["run", &p(&file), "--out", &p(&run), "--cache", &p(&cache)], &[]);
        assert!(o.status.success(), "{}", text(&o));
        run
    };
    let own = pipeline("own", "categories = [\"chair\", \"toy\"]\n");
    let six = pipeline("six", "");
    let kept = |run: &Path| {
        let o = sstg(
            &[
                "sql",
                "--run",
                &p(run),
                "--format",
                "csv",
                "SELECT count(*) AS n FROM detections WHERE category = 'toy' AND status = 'ok'",
            ],
            &[],
        );
        text(&o).lines().nth(1).unwrap_or_default().trim().to_owned()
    };
    assert_eq!(kept(&six), "0", "the six reject a toy");
    assert_ne!(kept(&own), "0", "a listed toy is kept");
    let start = sstg(
        &[
            "sql",
            "--run",
            &p(&own),
            "--format",
            "csv",
            "SELECT x_m || ',' || y_m AS s FROM nodes ORDER BY node_id LIMIT 1",
        ],
        &[],
    );
    let start = text(&start).lines().nth(1).unwrap().trim_matches('"').to_owned();
    let nav = |run: &Path, words: &str, extra: &[&str]| {
        let mut args = vec!["nav".to_owned(), "--run".into(), p(run), "--scene".into(), scene.clone()];
        args.extend(["--start".to_owned(), start.clone(), words.to_owned()]);
        args.extend(extra.iter().map(|s| (*s).to_owned()));
        sstg(&args.iter().map(String::as_str).collect::<Vec<_>>(), &[])
    };
    let o = nav(&own, "find the toy", &[]);
    assert!(o.status.success() && text(&o).contains("toy"), "{}", text(&o));
    let phrases = tmp.path().join("phrases.csv");
    std::fs::write(&phrases, "phrase,category\nteddy,toy\n").unwrap();
    let o = nav(&own, "bring me the teddy", &["--synonyms", &p(&phrases)]);
    assert!(o.status.success() && text(&o).contains("toy"), "{}", text(&o));
    let o = nav(&own, "find the chair", &["--synonyms", &p(&phrases)]);
    assert!(o.status.success(), "the embedded phrases stay: {}", text(&o));
    let o = nav(&six, "find the toy", &[]);
    assert!(!o.status.success() && text(&o).contains("no category matches"), "{}", text(&o));
    // `sstg serve` finds it too, and takes the same phrases.
    let server = Server::start(&own, &tmp.path().join("journal"), &["--synonyms", &p(&phrases)], &[]);
    let (x, y) = start.split_once(',').unwrap();
    let at = serde_json::json!({"x": x.parse::<f64>().unwrap(), "y": y.parse::<f64>().unwrap()});
    for words in ["find the toy", "bring me the teddy"] {
        let ask = serde_json::json!({"scene_id": scene, "start": at, "text": words});
        let made = post(&server.addr, "/v1/requests", &ask);
        assert_eq!(made.status, 201, "{words}: {}", made.text());
        assert_eq!(made.json()["category"], "toy", "{words}");
    }
    let scenes = get(&server.addr, "/v1/scenes").json();
    assert!(scenes["scenes"][0]["categories"].as_array().unwrap().contains(&serde_json::json!("toy")));
    drop(server);
    // A vocabulary of one's own on the simulated detector, or a bad label, is refused before anything runs.
    for (set, says) in [("categories=[\"toy\"]", "simulated detector"), ("categories=[\"Toy Car\"]", "not a label")] {
        let o = sstg(&["stage", "detect", "--show-params", "--set", set], &[]);
        assert!(!o.status.success() && text(&o).contains(says), "{set}: {}", text(&o));
    }
}

/// The status `sstg run` printed for stage `id` (`ran` or `cached`).
fn status<'a>(out: &'a str, id: &str) -> Option<&'a str> {
    out.lines().find_map(|l| {
        let mut words = l.split_whitespace();
        (words.next() == Some(id)).then(|| words.next()).flatten()
    })
}

#[test]
fn the_example_request_is_a_stage_answered_again_exactly_when_a_table_changed() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("small.toml");
    std::fs::write(&file, SMALL).unwrap();
    let (cache, out) = (tmp.path().join("cache"), tmp.path().join("run"));
    let run = |extra: &[&str]| {
        let mut args = vec!["run", file.to_str().unwrap(), "--cache", cache.to_str().unwrap()];
        args.extend(["--out", out.to_str().unwrap(), "-q", "--set", "outputs.example=true"]);
        args.extend(extra);
        let o = sstg(&args, &[]);
        assert!(o.status.success(), "{}", text(&o));
        text(&o)
    };
    let first = run(&[]);
    assert_eq!(status(&first, "example"), Some("ran"), "{first}");
    let bag = out.join("example/nav_bag");
    assert!(bag.join("metadata.yaml").is_file() && out.join("example/request.png").is_file(), "{first}");
    assert!(first.contains("Nav2 bag for \"find the"), "the run links the bag it answered: {first}");
    let bytes = std::fs::read(bag.join("metadata.yaml")).unwrap();

    let again = run(&[]);
    assert_eq!(status(&again, "example"), Some("cached"), "{again}");
    assert_eq!(std::fs::read(bag.join("metadata.yaml")).unwrap(), bytes, "the cached answer is the same bag");

    // A change to the map (fusion's support) changes the tables the example is answered from.
    let changed = run(&["--set", "fuse.min_support=2"]);
    assert_eq!(status(&changed, "fuse"), Some("ran"), "{changed}");
    assert_eq!(status(&changed, "example"), Some("ran"), "{changed}");

    // Without `outputs.example` a run has no example, and none is left from the run it replaced.
    let o = sstg(
        &["run", file.to_str().unwrap(), "--cache", cache.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"],
        &[],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(status(&text(&o), "example"), None);
    assert!(!out.join("example").exists(), "a run shows only what its own stages made");
}
