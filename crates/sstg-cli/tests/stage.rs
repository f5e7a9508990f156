//! `sstg stage` as a user runs it: each mapping stage alone over the embedded world, parameters, errors.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

mod common;

use common::{copy_dir, p, sstg, text};

fn ok(args: &[&str]) -> String {
    let o = sstg(args);
    assert!(o.status.success(), "sstg {}: {}", args.join(" "), text(&o));
    text(&o)
}

#[test]
fn every_stage_one_by_one() {
    let dir = tempfile::tempdir().unwrap();
    let (w, c, r) = (dir.path().join("w"), dir.path().join("c"), dir.path().join("r"));
    ok(&["world", "generate", "--preset", "minival", "--scenes", "1", "--seed", "4", "--out", p(&w)]);
    ok(&["world", "survey", "--world", p(&w), "--out", p(&c), "--scale", "0.1"]);
    let out = ok(&["stage", "topology", "--world", p(&w), "--out", p(&r)]);
    assert!(out.contains("topology:") && out.contains("cover radius") && !out.contains("warning"), "{out}");
    // A node cap the house outgrows is said, with the parameter to change.
    let short = dir.path().join("short");
    let out = ok(&["stage", "topology", "--world", p(&w), "--out", p(&short), "--set", "max_nodes=30"]);
    assert!(out.contains("warning: ") && out.contains("node cap of 30 bound") && out.contains("max_nodes"), "{out}");
    let o = sstg(&["stage", "topology", "--world", p(&w), "--out", p(&short), "--set", "pool_size=many"]);
    assert!(!o.status.success() && text(&o).contains("expected a whole number or \"auto\""), "{}", text(&o));
    let out = ok(&["stage", "ingest", "--world", p(&w), "--capture", p(&c), "--out", p(&r)]);
    assert!(out.contains("ingest: 1 scenes"), "{out}");
    let out = ok(&["stage", "detect", "--world", p(&w), "--capture", p(&c), "--out", p(&r)]);
    assert!(out.contains("detect (sim-gpt54)"), "{out}");
    // ground and fuse find the navigable space ingest recorded.
    let out = ok(&["stage", "ground", "--out", p(&r)]);
    assert!(out.contains("ground:") && out.contains("ok"), "{out}");
    let out = ok(&["stage", "fuse", "--in", p(&r), "--out", p(&dir.path().join("f")), "--set", "min_support=1"]);
    assert!(out.contains("retained") && out.contains("geodesic queries"), "{out}");
    for table in ["scenes", "nodes", "edges", "views", "frames", "responses", "detections", "candidates"] {
        assert!(r.join(table).is_dir(), "{table} missing");
    }
    assert!(dir.path().join("f").join("clusters").is_dir());
    // The evaluator lane and planning, on the fused map.
    let f = dir.path().join("f");
    for t in ["nodes", "edges", "detections", "candidates", "views"] {
        copy_dir(&r.join(t), &f.join(t));
    }
    ok(&["stage", "episodes", "--world", p(&w), "--out", p(&f)]);
    let out = ok(&["stage", "plan", "--out", p(&f), "--nav", &format!("world:{}", p(&w))]);
    assert!(out.contains("plan: 11 variants"), "{out}");
    let out = ok(&["stage", "verify", "--world", p(&w), "--out", p(&f), "--set", "scale=0.1"]);
    assert!(out.contains("verify (sim-gpt54)"), "{out}");
    let out = ok(&["stage", "evaluate", "--out", p(&f), "--set", "study.seeds=1"]);
    assert!(out.contains("evaluate:"), "{out}");
    let out = ok(&[
        "sql",
        "--run",
        p(&f),
        "SELECT v.representation, count(*) AS n FROM outcomes o JOIN variants v USING (variant) WHERE o.k = 1 AND v.protocol = 'paper' GROUP BY 1 ORDER BY 1",
    ]);
    for rep in ["camera_node", "fused", "fusion_aware", "raw", "target_view", "independent_oracle"] {
        assert!(out.contains(rep), "{rep}: {out}");
    }
    // Recorded verifier answers: a replay with no answers lists the signatures to answer; answering one accepts it.
    let empty = dir.path().join("none.jsonl");
    std::fs::write(&empty, "").unwrap();
    let g = dir.path().join("g");
    for t in ["visits", "candidates"] {
        copy_dir(&f.join(t), &g.join(t));
    }
    ok(&["stage", "verify", "--responses", p(&empty), "--out", p(&g), "--set", "rules=[\"rgbd_only\"]"]);
    let sig = ok(&[
        "sql",
        "--run",
        p(&g),
        "--format",
        "csv",
        "SELECT DISTINCT signature FROM verdicts WHERE status = 'missing' ORDER BY 1 LIMIT 1",
    ]);
    let sig = sig.lines().nth(1).unwrap().trim_matches('"').to_owned();
    let answer = serde_json::json!({
        "signature": sig,
        "raw": "{\"target_visible\": true, \"stop_geometry\": \"valid\", \"view_index\": 0, \"bbox_norm\": [0.4, 0.4, 0.6, 0.6], \"confidence\": 0.9}",
        "depth_m": 1.2,
    });
    let answers = dir.path().join("answers.jsonl");
    std::fs::write(&answers, answer.to_string()).unwrap();
    ok(&["stage", "verify", "--responses", p(&answers), "--out", p(&g), "--set", "rules=[\"rgbd_only\"]"]);
    let out = ok(&[
        "sql",
        "--run",
        p(&g),
        "--format",
        "csv",
        &format!("SELECT DISTINCT status, accept FROM verdicts WHERE signature = '{sig}'"),
    ]);
    assert!(out.contains("ok,true"), "{out}");
    // A request answered from the run, and the topology exported for Nav2's Route Server.
    let scene = std::fs::read_dir(&c).unwrap().next().unwrap().unwrap().file_name().into_string().unwrap();
    let o = sstg(&["nav", "--run", p(&f), "--scene", &scene, "--start", "0,0", "find the unicorn"]);
    assert!(!o.status.success() && text(&o).contains("no category matches"), "{}", text(&o));
    let graph = dir.path().join("graph.geojson");
    ok(&["export", "route-graph", "--run", p(&r), "--scene", &scene, "-o", p(&graph)]);
    let g: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&graph).unwrap()).unwrap();
    assert_eq!(g["type"], "FeatureCollection");
    assert!(g["features"].as_array().unwrap().iter().any(|f| f["geometry"]["type"] == "MultiLineString"));
    // The tables answer SQL.
    let out =
        ok(&["sql", "--run", p(&r), "SELECT status, count(*) AS n FROM candidates GROUP BY status ORDER BY status"]);
    assert!(out.contains("ok"), "{out}");
}

#[test]
fn parameters_are_listed_and_checked() {
    let out = ok(&["stage", "fuse", "--show-params"]);
    for line in ["fuse.cluster_radius_m = 1.2", "fuse.min_support = 2", "fuse.keep_single_confidence = 0.92"] {
        assert!(out.contains(line), "{out}");
    }
    let out = ok(&["stage", "ingest", "--show-params", "--set", "topics.rgb=/cam/rgb"]);
    assert!(out.contains("ingest.topics.rgb = \"/cam/rgb\""), "{out}");
    let o = sstg(&["stage", "fuse", "--show-params", "--set", "radius=2"]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("fuse has no parameter \"radius\"") && text(&o).contains("cluster_radius_m (now 1.2)"),
        "{}",
        text(&o)
    );
}

#[test]
fn missing_inputs_say_what_to_give() {
    let dir = tempfile::tempdir().unwrap();
    let r = dir.path().join("r");
    let o = sstg(&["stage", "ingest", "--out", p(&r)]);
    assert!(!o.status.success() && text(&o).contains("--capture"), "{}", text(&o));
    let o = sstg(&["stage", "ground", "--out", p(&r)]);
    assert!(!o.status.success() && text(&o).contains("navigable space"), "{}", text(&o));
    let o = sstg(&["stage", "fuse", "--out", p(&r), "--nav", "map:/nonexistent.yaml"]);
    assert!(!o.status.success() && text(&o).contains("candidates") && text(&o).contains("ground"), "{}", text(&o));
    let o = sstg(&["stage", "detect", "--out", p(&r), "--responses", p(&dir.path().join("none.jsonl"))]);
    assert!(!o.status.success() && text(&o).contains("views"), "{}", text(&o));
    assert!(!r.exists(), "a stage that fails leaves no output directory it created");
    let o = sstg(&["figures", "--run", p(&r), "--out", p(&dir.path().join("figs/new"))]);
    assert!(!o.status.success());
    assert!(!dir.path().join("figs").exists(), "nor do figures that could not be drawn");
}

#[test]
fn replayed_answers_with_bad_lines_are_recorded_not_fatal() {
    let dir = tempfile::tempdir().unwrap();
    let (w, c, r) = (dir.path().join("w"), dir.path().join("c"), dir.path().join("r"));
    ok(&["world", "generate", "--preset", "minival", "--scenes", "1", "--seed", "5", "--out", p(&w)]);
    ok(&["world", "survey", "--world", p(&w), "--out", p(&c), "--scale", "0.05"]);
    ok(&["stage", "ingest", "--world", p(&w), "--capture", p(&c), "--out", p(&r)]);
    let scene = std::fs::read_dir(&c).unwrap().next().unwrap().unwrap().file_name().into_string().unwrap();
    let line = |node: u32, raw: &str| {
        serde_json::json!({"scene_id": scene, "node_id": node, "model": "gpt-5.4", "prompt_version": "v2", "raw": raw})
            .to_string()
    };
    let answers = [
        line(
            0,
            r#"{"detections":[{"view_index":0,"category":"chair","bbox_norm":[0.1,0.2,0.4,0.9],"confidence":0.9}]}"#,
        ),
        line(1, "I cannot see anything."),
        line(
            2,
            r#"{"detections":[{"view_index":"two","category":"bed","bbox_norm":[0.1,0.2,0.4,0.9],"confidence":0.9}]}"#,
        ),
        line(3, r#"{"detections":[{"view_index":7,"category":"bed","bbox_norm":[0.1,0.2,0.4,0.9],"confidence":NaN}]}"#),
        line(
            4,
            r#"{"detections":[{"view_index":1,"category":"sofa","bbox_norm":[0.1,0.2,0.4,0.9],"confidence":NaN}]}"#,
        ),
        serde_json::json!({"scene_id": scene, "node_id": 5, "error": "timeout after 240 s"}).to_string(),
        line(9999, "{}"),
    ];
    let file = dir.path().join("answers.jsonl");
    std::fs::write(&file, answers.join("\n")).unwrap();
    let out = ok(&["stage", "detect", "--responses", p(&file), "--out", p(&r)]);
    assert!(out.contains("detect (replay)"), "{out}");
    assert!(out.contains("missing") && out.contains("parse_error 1") && out.contains("request_error 1"), "{out}");
    assert!(out.contains("9999"), "unused lines are named: {out}");
    let out = ok(&["sql", "--run", p(&r), "SELECT node_id, status FROM detections ORDER BY node_id"]);
    for status in ["ok", "skipped_bad_view_index", "rejected_view_index", "rejected_nonfinite_confidence"] {
        assert!(out.contains(status), "{status}: {out}");
    }
    // A line that is not JSON stops the stage with its line number.
    std::fs::write(&file, format!("{}\nnot json\n", answers[0])).unwrap();
    let o = sstg(&["stage", "detect", "--responses", p(&file), "--out", p(&r)]);
    assert!(!o.status.success() && text(&o).contains("line 2: not JSON"), "{}", text(&o));
    // An empty replay would record every node as missing: it is refused, naming the file.
    std::fs::write(&file, "\n\n").unwrap();
    let o = sstg(&["stage", "detect", "--responses", p(&file), "--out", p(&r)]);
    assert!(!o.status.success() && text(&o).contains("answers.jsonl") && text(&o).contains("no recorded answer"));
}
