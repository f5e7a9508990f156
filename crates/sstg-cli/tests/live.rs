//! `sstg stage detect --set backend=openai` as a user runs it, against a chat-completions server on a loopback
//! port: the API key goes only into the Authorization header (never into a table, the answer cache or what the
//! command prints), a killed run restarts and sends only the missing requests, and the exported replay
//! reproduces the live run's tables byte for byte offline.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are read directly

#[path = "../../sstg-stages/tests/common/chat_server.rs"]
mod chat_server;
mod common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use chat_server::{Reply, answer, serve};
use common::{copy_dir, p, sstg, text};

const SECRET: &str = "sk-test-0123456789abcdef";

fn files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let e = e.unwrap().path();
        if e.is_dir() { files(&e, out) } else { out.push(e) }
    }
}

fn live(base_url: &str, r: &Path, extra: &[&str]) -> Command {
    live_stage("detect", base_url, r, extra)
}

/// `sstg stage STAGE` on the live backend at `base_url`, the key in the environment.
fn live_stage(stage: &str, base_url: &str, r: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sstg"));
    c.args(["stage", stage, "--out", p(r), "--set", "backend=openai", "--set"])
        .arg(format!("openai.base_url={base_url}"))
        .args([
            "--set",
            "openai.model=sim-vlm",
            "--set",
            "openai.api_key_env=SSTG_TEST_KEY",
            "--set",
            "openai.backoff_s=0.01",
        ])
        .args(extra)
        .env("SSTG_TEST_KEY", SECRET);
    c
}

/// The simulated detector's raw answer for each node of the run `r` (ingested from captures `c` of world `w`),
/// keyed by the data URLs of the node's views as the live backend sends them; and the nodes whose four views are
/// the same images as another node's (a content-keyed answer cache rightly answers those alike).
fn sim_answers(w: &Path, c: &Path, r: &Path) -> (std::collections::HashMap<String, String>, Vec<u32>) {
    use sstg_stages::detect::Detector as _;
    let views: Vec<sstg_tables::views::ViewRow> = sstg_tables::io::read_table(r, None).unwrap();
    let frames: Vec<sstg_tables::frames::FrameRow> = sstg_tables::io::read_table(r, None).unwrap();
    let sim = sstg_stages::detect::sim::SimDetector::new("gpt54", 0, w, c, None).unwrap();
    let mut by_node: std::collections::BTreeMap<(String, u32), Vec<&sstg_tables::views::ViewRow>> =
        std::collections::BTreeMap::new();
    for v in &views {
        by_node.entry((v.scene_id.clone(), v.node_id)).or_default().push(v);
    }
    let (mut out, mut owner, mut twins) =
        (std::collections::HashMap::new(), std::collections::HashMap::new(), Vec::new());
    for ((scene, node), mut vs) in by_node {
        vs.sort_by_key(|v| v.view_index);
        let mut key = String::new();
        for v in &vs {
            let f = frames.iter().find(|f| f.scene_id == scene && f.node_id == node && f.view_index == v.view_index);
            let (mime, bytes) = sstg_stages::detect::openai::image_of(f.unwrap()).unwrap();
            key.push_str("data:");
            key.push_str(mime);
            key.push_str(";base64,");
            key.push_str(&sstg_stages::chat::base64(&bytes));
        }
        if let Some(first) = owner.insert(key.clone(), node) {
            twins.extend([first, node]);
        }
        out.insert(key, sim.respond(&scene, node, &vs).unwrap().raw.unwrap());
    }
    (out, twins)
}

/// The key `sim_answers` uses for a request body: its image URLs, in order.
fn request_key(body: &serde_json::Value) -> String {
    let parts = body["messages"][0]["content"].as_array().cloned().unwrap_or_default();
    parts.iter().filter_map(|p| p["image_url"]["url"].as_str()).collect()
}

/// A one-scene minival world in `dir/w`, surveyed into `dir/c` and ingested, with its topology, into `dir/r`.
fn ingested(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf, std::path::PathBuf) {
    let (w, c, r) = (dir.join("w"), dir.join("c"), dir.join("r"));
    let o = sstg(&["world", "generate", "--preset", "minival", "--scenes", "1", "--seed", "4", "--out", p(&w)]);
    assert!(o.status.success(), "{}", text(&o));
    let o = sstg(&["world", "survey", "--world", p(&w), "--out", p(&c), "--scale", "0.1"]);
    assert!(o.status.success(), "{}", text(&o));
    for stage in ["topology", "ingest"] {
        let o = sstg(&["stage", stage, "--world", p(&w), "--capture", p(&c), "--out", p(&r)]);
        assert!(o.status.success(), "{}", text(&o));
    }
    (w, c, r)
}

#[test]
fn live_detection_resumes_after_a_kill_and_replays_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let (w, c, r) = ingested(dir.path());

    // The endpoint answers as the simulated detector does for the node whose views it is sent (found by its
    // first image), slowly (50 ms an answer, one request at a time): kill the run after a few answers.
    let (sim, twins) = sim_answers(&w, &c, &r);
    let server = serve(Box::new(move |_, b| {
        // A node's views: the simulated detector's answer; anything else (the verifier's arrival views): the
        // server's own simulated model.
        let Some(raw) = sim.get(&request_key(b)).cloned() else {
            return Reply { status: 200, body: answer(b), delay: Duration::ZERO, retry_after: None };
        };
        let body = serde_json::json!({"model": "sim-vlm-1", "choices": [{"message": {"content": raw}}],
                                      "usage": {"prompt_tokens": 812, "completion_tokens": 40}});
        Reply { status: 200, body: body.to_string(), delay: Duration::from_millis(50), retry_after: None }
    }));
    let mut child = live(&server.base_url, &r, &["--set", "openai.concurrency=1"]).spawn().unwrap();
    let started = Instant::now();
    while server.seen.lock().unwrap().len() < 5 && started.elapsed() < Duration::from_mins(1) {
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().unwrap();
    let _ = child.wait();
    std::thread::sleep(Duration::from_millis(100)); // an answer in flight lands in the cache or not at all
    let before_restart = server.seen.lock().unwrap().len();
    assert!((5..20).contains(&before_restart), "{before_restart} requests before the kill");
    assert!(!r.join("responses").exists(), "a killed stage writes no table");
    let answered = {
        let mut v = Vec::new();
        files(&r.join("chat-answers"), &mut v);
        v.len()
    };
    assert!(answered >= 4, "{answered} answers kept before the kill");

    // The restart sends only what has no answer yet.
    let out = live(&server.base_url, &r, &["--export-replay", p(&dir.path().join("replay.jsonl"))]).output().unwrap();
    assert!(out.status.success(), "{}", text(&out));
    // The live run's detections are the simulated backend's, item for item.
    let s = dir.path().join("sim");
    let o = sstg(&["stage", "detect", "--in", p(&r), "--out", p(&s), "--world", p(&w), "--capture", p(&c)]);
    assert!(o.status.success(), "{}", text(&o));
    let not_twins = if twins.is_empty() {
        String::new()
    } else {
        format!("WHERE node_id NOT IN ({})", twins.iter().map(ToString::to_string).collect::<Vec<_>>().join(", "))
    };
    let items = |run: &Path| {
        let q = format!(
            "SELECT node_id, det_index, status, view_index, category, confidence, x1, y1, x2, y2 FROM detections \
             {not_twins} ORDER BY node_id, det_index"
        );
        text(&sstg(&["sql", "--run", p(run), "--format", "csv", &q]))
    };
    assert_eq!(items(&r), items(&s));
    assert!(items(&r).lines().count() > 5, "{}", items(&r));
    let all = server.seen.lock().unwrap().clone();
    let nodes = std::fs::read_to_string(dir.path().join("replay.jsonl")).unwrap().lines().count();
    assert!(nodes > 10, "{nodes} nodes");
    assert_eq!(all.len() - before_restart, nodes - answered, "only the unanswered nodes are requested again");
    // The key went into the header and nowhere else.
    assert!(all.iter().all(|s| s.authorization.as_deref() == Some(&format!("Bearer {SECRET}") as &str)));
    assert!(!text(&out).contains(SECRET));
    let mut written = Vec::new();
    files(&r, &mut written);
    for f in &written {
        let bytes = std::fs::read(f).unwrap();
        assert!(!bytes.windows(SECRET.len()).any(|w| w == SECRET.as_bytes()), "the key is in {}", f.display());
    }

    // Offline: the exported answers through the replay backend give the same tables, byte for byte.
    let offline = dir.path().join("offline");
    std::fs::create_dir_all(&offline).unwrap();
    let out = sstg(&[
        "stage",
        "detect",
        "--in",
        p(&r),
        "--out",
        p(&offline),
        "--responses",
        p(&dir.path().join("replay.jsonl")),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    for table in ["responses", "detections"] {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        files(&r.join(table), &mut a);
        files(&offline.join(table), &mut b);
        assert_eq!(a.len(), b.len(), "{table}");
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(std::fs::read(x).unwrap(), std::fs::read(y).unwrap(), "{table}: {} differs", x.display());
        }
    }

    // The live verifier on the map those detections make: one request per distinct candidate, none on a re-run.
    for args in [
        vec!["stage", "ground", "--out", p(&r)],
        vec!["stage", "fuse", "--out", p(&r), "--set", "min_support=1"],
        vec!["stage", "episodes", "--world", p(&w), "--out", p(&r)],
    ] {
        let o = sstg(&args);
        assert!(o.status.success(), "{}", text(&o));
    }
    let nav = format!("world:{}", p(&w));
    let o = sstg(&["stage", "plan", "--out", p(&r), "--nav", &nav]);
    assert!(o.status.success(), "{}", text(&o));
    let verify =
        || live_stage("verify", &server.base_url, &r, &["--world", p(&w), "--set", "scale=0.1"]).output().unwrap();
    let before = server.seen.lock().unwrap().len();
    let o = verify();
    assert!(o.status.success(), "{}", text(&o));
    let asked = server.seen.lock().unwrap().len() - before;
    assert!(asked > 0, "{}", text(&o));
    assert!(text(&o).contains(&format!("{asked} candidates verified once each")), "{asked}: {}", text(&o));
    let o = sstg(&["sql", "--run", p(&r), "SELECT status, count(*) AS n FROM verdicts GROUP BY status"]);
    assert!(text(&o).contains("ok") && !text(&o).contains("request_error"), "{}", text(&o));
    let o = verify();
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(server.seen.lock().unwrap().len() - before, asked, "a re-run asks nothing: {}", text(&o));
}

/// An endpoint (or a proxy) that echoes the key back, in an error body, in the `model` field and inside the
/// answer itself: the key is redacted before anything is recorded, so no file the run writes, no export and no
/// line it prints holds it.
#[test]
fn a_key_the_endpoint_echoes_back_is_written_nowhere() {
    let dir = tempfile::tempdir().unwrap();
    let (_, _, r) = ingested(dir.path());
    let server = serve(Box::new(|n, _| {
        let (status, body) = match n % 4 {
            0 => (401, format!("{{\"error\":\"bad key: Bearer {SECRET}\"}}")),
            1 => (500, format!("upstream refused {SECRET}")),
            _ => {
                let raw = format!(
                    "{{\"detections\":[{{\"view_index\":0,\"category\":\"chair {SECRET}\",\"bbox_norm\":[0.1,0.1,0.5,0.5],\"confidence\":0.9}}]}}"
                );
                let body = serde_json::json!({"model": SECRET, "choices": [{"message": {"content": raw}}]});
                (200, body.to_string())
            }
        };
        Reply { status, body, delay: Duration::ZERO, retry_after: None }
    }));
    let export = dir.path().join("replay.jsonl");
    let out =
        live(&server.base_url, &r, &["--set", "openai.max_retries=1", "--export-replay", p(&export)]).output().unwrap();
    assert!(out.status.success(), "{}", text(&out));
    assert!(server.seen.lock().unwrap().len() > 4);
    assert!(!text(&out).contains(SECRET), "{}", text(&out));
    let o = sstg(&["sql", "--run", p(&r), "SELECT model, error FROM responses"]);
    assert!(text(&o).contains("[redacted]") && !text(&o).contains(SECRET), "{}", text(&o));
    let mut written = vec![export];
    files(&r, &mut written);
    for f in &written {
        let bytes = std::fs::read(f).unwrap();
        assert!(!bytes.windows(SECRET.len()).any(|w| w == SECRET.as_bytes()), "the key is in {}", f.display());
    }
}

#[test]
fn bad_endpoint_settings_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    for (set, says) in [
        ("openai.base_url=ftp://x", "base_url"),
        ("openai.max_tokens_field=tokens", "max_completion_tokens"),
        ("openai.concurrency=0", "concurrency"),
    ] {
        let o = sstg(&[
            "stage",
            "detect",
            "--out",
            p(dir.path()),
            "--set",
            "backend=openai",
            "--set",
            "openai.model=m",
            "--set",
            set,
        ]);
        assert!(!o.status.success() && text(&o).contains(says), "{set}: {}", text(&o));
    }
    let o = sstg(&["stage", "detect", "--out", p(dir.path()), "--set", "backend=openai"]);
    assert!(!o.status.success() && text(&o).contains("openai.model is empty"), "{}", text(&o));
    let o = sstg(&["stage", "verify", "--out", p(dir.path()), "--set", "backend=openai"]);
    assert!(!o.status.success() && text(&o).contains("verify.openai.model is empty"), "{}", text(&o));
}

/// In a pipeline, a live detect whose requests partly failed is not reused: the next `sstg run` runs it again,
/// `--explain` says why, and only the failed request is sent (the rest come from the answer cache).
#[test]
fn a_pipeline_retries_only_the_failed_live_requests() {
    let dir = tempfile::tempdir().unwrap();
    let (run, cache) = (dir.path().join("run"), dir.path().join("cache"));
    // The first request fails (HTTP 500; no retries), every other one is answered.
    let server = serve(Box::new(|n, b| {
        if n == 0 {
            return Reply { status: 500, body: "{}".into(), delay: Duration::ZERO, retry_after: None };
        }
        Reply { status: 200, body: answer(b), delay: Duration::ZERO, retry_after: None }
    }));
    let settings: Vec<String> = [
        "survey.scale=0.1",
        "detect.backend=openai",
        &format!("detect.openai.base_url={}", server.base_url),
        "detect.openai.model=sim-vlm",
        "detect.openai.max_retries=0",
        "evaluate.studies=false",
        "outputs.figures=false",
    ]
    .iter()
    .flat_map(|s| ["--set".to_owned(), (*s).to_owned()])
    .collect();
    let pipeline = concat!(env!("CARGO_MANIFEST_DIR"), "/../../pipelines/minival.toml");
    let sstg_run = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_sstg"))
            .args(["run", pipeline, "--out", p(&run), "--cache", p(&cache), "-q"])
            .args(&settings)
            .args(extra)
            .output()
            .unwrap()
    };
    let o = sstg_run(&[]);
    assert!(o.status.success(), "{}", text(&o));
    let first = server.seen.lock().unwrap().len();
    let o = sstg(&["sql", "--run", p(&run), "SELECT count(*) AS failed FROM responses WHERE status = 'request_error'"]);
    assert!(text(&o).contains("| 1 "), "{}", text(&o));
    let o = sstg_run(&["--explain"]);
    assert!(text(&o).contains("failed live requests"), "{}", text(&o));
    let o = sstg_run(&[]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(server.seen.lock().unwrap().len(), first + 1, "only the failed request is sent again");
    let o = sstg(&["sql", "--run", p(&run), "SELECT count(*) AS failed FROM responses WHERE status = 'request_error'"]);
    assert!(text(&o).contains("| 0 "), "{}", text(&o));
    // Complete now: a third run reuses everything and sends nothing.
    let o = sstg_run(&[]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(server.seen.lock().unwrap().len(), first + 1);
}

#[test]
fn a_resurvey_folded_into_the_map_asks_the_endpoint_only_about_its_new_nodes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (w, w2) = (d.join("w"), d.join("w2"));
    let run = |args: &[&str]| {
        let o = sstg(args);
        assert!(o.status.success(), "{args:?}: {}", text(&o));
    };
    run(&["world", "generate", "--preset", "minival", "--scenes", "1", "--seed", "4", "--out", p(&w)]);
    run(&["world", "survey", "--world", p(&w), "--out", p(&d.join("c1")), "--scale", "0.1"]);
    run(&["world", "rearrange", "--world", p(&w), "--seed", "1", "--out", p(&w2)]);
    // The changed world is surveyed 30 days later (its epoch, 2) at half of the first survey's places.
    run(&["world", "survey", "--world", p(&w2), "--out", p(&d.join("c2")), "--scale", "0.1", "--nodes", "0.5"]);
    let scene = std::fs::read_dir(d.join("c1")).unwrap().next().unwrap().unwrap().file_name();
    let both = d.join("both");
    copy_dir(&d.join("c1").join(&scene), &both.join(&scene).join("survey-01"));
    copy_dir(&d.join("c2").join(&scene), &both.join(&scene).join("survey-02"));
    let (r1, r2) = (d.join("r1"), d.join("r2"));
    run(&["stage", "ingest", "--world", p(&w2), "--capture", p(&d.join("c1")), "--out", p(&r1)]);
    run(&["stage", "ingest", "--world", p(&w2), "--capture", p(&both), "--out", p(&r2)]);
    let nodes = |r: &Path| sstg_tables::io::read_table::<sstg_tables::nodes::NodeRow>(r, None).unwrap().len();
    let (first, all) = (nodes(&r1), nodes(&r2));
    assert!(all > first, "the re-survey added no nodes");

    let server =
        serve(Box::new(|_, b| Reply { status: 200, body: answer(b), delay: Duration::ZERO, retry_after: None }));
    let o = live(&server.base_url, &r1, &[]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let asked_first: std::collections::HashSet<String> =
        server.seen.lock().unwrap().iter().map(|s| request_key(&s.body)).collect();
    assert_eq!(server.seen.lock().unwrap().len(), first);
    // The map of both surveys, detected into the same directory (its answer cache): only new content is sent,
    // none of survey 1's nodes again. (At this scale some re-surveyed places, unchanged, give the very images
    // survey 1 took there: the same request, answered from the cache too.)
    let o = live(&server.base_url, &r1, &["--in", p(&r2)]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let seen = server.seen.lock().unwrap();
    let second: Vec<String> = seen[first..].iter().map(|s| request_key(&s.body)).collect();
    assert!(
        !second.is_empty() && second.len() <= all - first,
        "{} requests for {} new nodes",
        second.len(),
        all - first
    );
    assert!(second.iter().all(|k| !asked_first.contains(k)), "survey 1's nodes were asked again");
    let responses: Vec<sstg_tables::responses::ResponseRow> = sstg_tables::io::read_table(&r1, None).unwrap();
    assert_eq!(responses.len(), all);
    let cached = all - second.len();
    assert!(text(&o).contains(&format!("{cached} answers from the answer cache")), "{}", text(&o));
}
