//! `sstg serve` as a robot's task layer uses it: the real binary on a loopback port, spoken to over plain TCP.
//! Every endpoint; bad input answered 4xx while the server keeps serving; `kill -9` in the middle of requests and
//! arrivals, then a restart with the same state; a token required off loopback; 429 when the queue is full; SIGTERM
//! finishing in-flight work and exiting 0.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

mod common;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::Duration;

use common::server::{Answer, Server, call, get, post, raw, request_bytes, try_raw};
use common::{p, sstg, text};
use serde_json::{Value, json};

/// One surveyed, mapped, one-scene world, made once for every test here.
fn run() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap().keep();
        let pipeline = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/serve.toml");
        let (run, cache) = (dir.join("run"), dir.join("cache"));
        let o = sstg(&["run", pipeline, "--out", p(&run), "--cache", p(&cache)]);
        assert!(o.status.success(), "{}", text(&o));
        run
    })
}

/// The scene and a start on the navmesh (its first survey node).
fn scene(addr: &str) -> (String, f64, f64) {
    let scenes = get(addr, "/v1/scenes").json();
    let s = &scenes["scenes"][0];
    let start = &s["suggested_start"];
    (s["scene_id"].as_str().unwrap().to_owned(), start["x"].as_f64().unwrap(), start["y"].as_f64().unwrap())
}

fn journal() -> (tempfile::TempDir, PathBuf) {
    let d = tempfile::tempdir().unwrap();
    let j = d.path().join("state").join("journal");
    (d, j)
}

#[test]
fn every_endpoint_answers_and_a_request_gets_the_goals_sstg_nav_prints() {
    let (_d, j) = journal();
    let server = Server::start(run(), &j, &[], &[]);
    let a = server.addr.as_str();
    let health = get(a, "/healthz");
    assert_eq!(health.status, 200);
    assert_eq!(health.json()["scenes"], 1);
    let api = get(a, "/openapi.json").json();
    for path in [
        "/v1/requests",
        "/v1/requests/{id}",
        "/v1/requests/{id}/arrival",
        "/v1/requests/{id}/map",
        "/v1/scenes",
        "/v1/scenes/{id}/map",
        "/healthz",
        "/metrics",
    ] {
        assert!(api["paths"].get(path).is_some(), "openapi.json lacks {path}");
    }
    let page = get(a, "/");
    assert!(page.status == 200 && page.head.contains("text/html") && page.text().contains("id=\"goals\""));
    assert!(
        !page.text().contains("http://") && !page.text().contains("https://"),
        "the page loads nothing from outside"
    );

    let (scene, x, y) = scene(a);
    for (format, kind) in [("svg", "image/svg+xml"), ("png", "image/png"), ("geojson", "application/geo+json")] {
        let m = get(a, &format!("/v1/scenes/{scene}/map?format={format}"));
        assert!(m.status == 200 && m.head.contains(kind) && m.body.len() > 500, "{format}: {}", m.head);
    }
    let ask = json!({"scene_id": scene, "start": {"x": x, "y": y}, "text": "find the chair"});
    let made = post(a, "/v1/requests", &ask);
    assert_eq!(made.status, 201, "{}", made.text());
    let made = made.json();
    let id = made["id"].as_str().unwrap().to_owned();
    assert_eq!(made["category"], "chair");
    assert_eq!(made["status"], "navigating");
    // The same request on the same map gives the same goals as `sstg nav`, byte for byte.
    let nav = sstg(&[
        "nav",
        "--run",
        p(run()),
        "--scene",
        &scene,
        "--start",
        &format!("{x},{y}"),
        "find the chair",
        "--json",
    ]);
    assert!(nav.status.success(), "{}", text(&nav));
    let nav: Value = serde_json::from_slice(&nav.stdout).unwrap();
    assert_eq!(nav["goals"].to_string(), made["goals"].to_string());
    let goals = made["goals"].as_array().unwrap();
    assert!(goals.len() >= 2, "{goals:?}");

    // Rejected at the first goal, from a pose beside it: the next goal, its leg from where the robot stands.
    let g0 = &goals[0];
    let pose = json!({"x": g0["x"], "y": g0["y"], "yaw_deg": g0["yaw_deg"]});
    let r = post(a, &format!("/v1/requests/{id}/arrival"), &json!({"leg": 0, "pose": pose, "verdict": "reject"}));
    assert_eq!(r.status, 200, "{}", r.text());
    let r = r.json();
    assert_eq!(
        (r["accepted"].clone(), r["status"].clone(), r["leg"].clone()),
        (json!(false), json!("navigating"), json!(1))
    );
    let next = &r["next"];
    assert_ne!((next["x"].clone(), next["y"].clone()), (g0["x"].clone(), g0["y"].clone()));
    assert!(next["leg_m"].as_f64().unwrap() > 0.0);
    // Accepted at the second.
    let pose = json!({"x": next["x"], "y": next["y"]});
    let r = post(a, &format!("/v1/requests/{id}/arrival"), &json!({"pose": pose, "verdict": "accept", "note": "seen"}));
    assert_eq!(r.json()["accepted"], true);
    let again = post(a, &format!("/v1/requests/{id}/arrival"), &json!({"pose": pose, "verdict": "accept"}));
    assert_eq!(again.status, 409, "a finished request takes no more arrivals");

    let kept = get(a, &format!("/v1/requests/{id}")).json();
    assert_eq!(kept["status"], "accepted");
    let legs = kept["legs"].as_array().unwrap();
    assert_eq!(legs.len(), 2);
    assert_eq!(legs[0]["arrival"]["accepted"], false);
    assert_eq!(legs[1]["arrival"]["decided_by"], "client");
    assert_eq!(legs[1]["arrival"]["detail"], "seen");
    let list = get(a, &format!("/v1/requests?scene_id={scene}")).json();
    assert_eq!(list["requests"].as_array().unwrap().len(), 1);
    assert_eq!(get(a, "/v1/requests?status=navigating").json()["requests"].as_array().unwrap().len(), 0);
    let page = get(a, "/v1/requests?limit=1").json();
    assert_eq!((page["requests"][0]["id"].as_str(), page["more"].as_bool()), (Some(id.as_str()), Some(false)));
    assert_eq!(get(a, &format!("/v1/requests?limit=5&before={id}")).json()["requests"], json!([]));
    assert_eq!(get(a, "/v1/requests?limit=0").status, 400);
    let picture = get(a, &format!("/v1/requests/{id}/map"));
    assert!(picture.status == 200 && picture.text().starts_with("<svg") && picture.text().contains("chair"));
    let metrics = get(a, "/metrics").text();
    for line in [
        "sstg_http_responses_total{route=\"POST /v1/requests\",status=\"201\"} 1",
        "sstg_http_responses_total{route=\"POST /v1/requests/{id}/arrival\",status=\"200\"} 2",
        "sstg_http_request_seconds_count{route=\"POST /v1/requests\"} 1",
        "sstg_requests 1",
    ] {
        assert!(metrics.contains(line), "{line} not in\n{metrics}");
    }
}

#[test]
fn bad_input_gets_a_clear_4xx_and_the_server_keeps_serving() {
    let (_d, j) = journal();
    let server = Server::start(run(), &j, &["--max-body-mib", "1"], &[]);
    let a = server.addr.as_str();
    let (scene, x, y) = scene(a);
    let start = json!({"x": x, "y": y});
    let check = |got: Answer, status: u16, says: &str| {
        assert_eq!(got.status, status, "{}", got.text());
        let e = got.json();
        assert!(e["error"].as_str().unwrap().contains(says), "{e} does not say {says:?}");
    };
    check(raw(a, b"POST /v1/requests HTTP/1.1\r\nContent-Length: 7\r\n\r\n{nope}\n"), 400, "body");
    check(
        post(a, "/v1/requests", &json!({"scene_id": scene, "start": start, "text": "x", "colour": 1})),
        422,
        "colour",
    );
    check(
        post(a, "/v1/requests", &json!({"scene_id": "nowhere", "start": start, "text": "find the bed"})),
        404,
        &scene,
    );
    check(
        post(a, "/v1/requests", &json!({"scene_id": "../etc", "start": start, "text": "find the bed"})),
        400,
        "scene id",
    );
    let off = json!({"x": -500.0, "y": -500.0});
    check(
        post(a, "/v1/requests", &json!({"scene_id": scene, "start": off, "text": "find the bed"})),
        422,
        "off the navmesh",
    );
    check(
        post(a, "/v1/requests", &json!({"scene_id": scene, "start": start, "text": "find the zebra"})),
        422,
        "no category",
    );
    check(
        post(a, "/v1/requests", &json!({"scene_id": scene, "start": start, "text": "find the bed", "k": 0})),
        422,
        "\"k\"",
    );
    let big = format!("POST /v1/requests HTTP/1.1\r\nContent-Length: {}\r\n\r\n{}", 2 << 20, "x".repeat(2 << 20));
    check(raw(a, big.as_bytes()), 413, "body of");
    check(get(a, "/v1/requests/r0000zz"), 400, "request id");
    check(get(a, "/v1/requests/r999999"), 404, "no request r999999");
    check(get(a, "/v1/nothing"), 404, "openapi.json");
    check(call(a, "DELETE", "/v1/requests", None, &[]), 405, "GET, POST");
    check(raw(a, b"GARBAGE\r\n\r\n"), 400, "malformed");
    check(raw(a, b"GET / HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n0\r\n\r\n"), 501, "Content-Length");
    let form = raw(
        a,
        b"POST /v1/requests HTTP/1.1\r\nContent-Type: application/x-www-form-urlencoded\r\nContent-Length: 2\r\n\r\n{}",
    );
    check(form, 415, "application/json");
    // Still serving, and nothing was recorded.
    assert_eq!(get(a, "/healthz").json()["requests"], 0);
    assert_eq!(post(a, "/v1/requests", &json!({"scene_id": scene, "start": start, "category": "bed"})).status, 201);
}

/// Requests and arrivals from a client thread while the server is killed with SIGKILL; every operation that was
/// acknowledged is there after a restart, byte for byte, and an unfinished request continues.
#[test]
fn after_kill_9_and_a_restart_no_acknowledged_request_or_arrival_is_lost() {
    let (_d, j) = journal();
    let server = Server::start(run(), &j, &[], &[]);
    let a = server.addr.clone();
    let (scene, x, y) = scene(&a);
    let client = {
        let (a, scene) = (a.clone(), scene.clone());
        std::thread::spawn(move || {
            // Acknowledged: id, its goals, and the next goal an acknowledged rejection gave.
            let mut acked: Vec<(String, Value, Option<Value>)> = Vec::new();
            for i in 0..400 {
                let words = ["find the chair", "find the bed", "find the sofa", "find the plant"][i % 4];
                let ask = json!({"scene_id": scene, "start": {"x": x, "y": y}, "text": words});
                let Some(made) = try_raw(&a, &request_bytes(&a, "POST", "/v1/requests", Some(&ask), &[])) else {
                    break;
                };
                if made.status != 201 {
                    continue;
                }
                let made = made.json();
                let id = made["id"].as_str().unwrap().to_owned();
                acked.push((id.clone(), made["goals"].clone(), None));
                let g = &made["goals"][0];
                let body = json!({"leg": 0, "pose": {"x": g["x"], "y": g["y"]}, "verdict": "reject"});
                let path = format!("/v1/requests/{id}/arrival");
                let Some(r) = try_raw(&a, &request_bytes(&a, "POST", &path, Some(&body), &[])) else { break };
                if r.status == 200 {
                    acked.last_mut().unwrap().2 = Some(r.json()["next"].clone());
                }
            }
            acked
        })
    };
    std::thread::sleep(Duration::from_millis(1500));
    server.kill9();
    let acked = client.join().unwrap();
    assert!(acked.len() >= 3, "too few requests before the kill to test anything: {}", acked.len());
    assert!(acked.len() < 400, "the client finished before the kill");
    let server = Server::start(run(), &j, &[], &[]);
    let a = server.addr.as_str();
    assert!(get(a, "/healthz").json()["requests"].as_u64().unwrap() >= acked.len() as u64);
    for (id, goals, next) in &acked {
        let now = get(a, &format!("/v1/requests/{id}")).json();
        assert_eq!(now["goals"], *goals, "{id}");
        assert_eq!(now["legs"][0]["goal"], goals[0], "{id}");
        if let Some(next) = next {
            // An acknowledged rejection: its arrival and the next goal it gave are kept.
            assert_eq!(now["legs"][0]["arrival"]["accepted"], false, "{id}");
            if next.is_null() {
                assert_eq!(now["status"], "exhausted", "{id}");
            } else {
                assert_eq!(now["legs"][1]["goal"], *next, "{id}");
            }
        }
    }
    // An unfinished request continues.
    let open = get(a, "/v1/requests?status=navigating").json();
    let open = &open["requests"][0];
    let id = open["id"].as_str().unwrap();
    let leg = open["legs"].as_array().unwrap().len() - 1;
    let g = &open["current_goal"];
    let r = post(
        a,
        &format!("/v1/requests/{id}/arrival"),
        &json!({"leg": leg, "pose": {"x": g["x"], "y": g["y"]}, "verdict": "accept"}),
    );
    assert_eq!(r.status, 200, "{}", r.text());
    assert_eq!(get(a, &format!("/v1/requests/{id}")).json()["status"], "accepted");
}

#[test]
fn off_loopback_a_token_is_required_and_never_written() {
    let (_d, j) = journal();
    let refused = Command::new(env!("CARGO_BIN_EXE_sstg"))
        .args(["serve", "--run", p(run()), "--addr", "0.0.0.0:0", "--journal", p(&j)])
        .output()
        .unwrap();
    assert!(!refused.status.success());
    assert!(text(&refused).contains("needs a bearer token"), "{}", text(&refused));
    let unset = Command::new(env!("CARGO_BIN_EXE_sstg"))
        .args(["serve", "--run", p(run()), "--addr", "0.0.0.0:0", "--token-env", "SSTG_TEST_NO_SUCH_VAR"])
        .output()
        .unwrap();
    assert!(!unset.status.success() && text(&unset).contains("SSTG_TEST_NO_SUCH_VAR"), "{}", text(&unset));

    let secret = "s3cret-t0ken-4f1e";
    let server =
        Server::start(run(), &j, &["--token-env", "SSTG_TEST_TOKEN", "--access-log"], &[("SSTG_TEST_TOKEN", secret)]);
    let a = server.addr.as_str();
    assert_eq!(get(a, "/healthz").status, 200, "health needs no token");
    let no = get(a, "/v1/scenes");
    assert_eq!(no.status, 401);
    assert!(no.head.contains("WWW-Authenticate: Bearer"));
    assert_eq!(call(a, "GET", "/v1/scenes", None, &["Authorization: Bearer wrong-token-4f1e"]).status, 401);
    let auth = format!("Authorization: Bearer {secret}");
    let scenes = call(a, "GET", "/v1/scenes", None, &[&auth]).json();
    let s = &scenes["scenes"][0];
    let body = json!({"scene_id": s["scene_id"], "start": s["suggested_start"], "text": "find the bed"});
    assert_eq!(call(a, "POST", "/v1/requests", Some(&body), &[&auth]).status, 201);
    std::thread::sleep(Duration::from_millis(200));
    let said = server.said();
    assert!(said.contains("POST /v1/requests 201"), "{said}");
    assert!(!said.contains(secret), "the token is in the log: {said}");
    let journal = std::fs::read(&j).unwrap();
    assert!(!String::from_utf8_lossy(&journal).contains(secret), "the token is in the journal");
}

#[test]
fn a_full_queue_is_answered_429_and_sigterm_finishes_then_exits_0() {
    let (_d, j) = journal();
    let server = Server::start(run(), &j, &["--workers", "1", "--queue", "1", "--read-timeout-s", "3"], &[]);
    let a = server.addr.clone();
    // One connection holds the only worker (it sends nothing), one waits in the queue; the next is turned away.
    let hold = TcpStream::connect(&a).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let waiting = TcpStream::connect(&a).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let busy = get(&a, "/healthz");
    assert_eq!(busy.status, 429, "{}", busy.text());
    assert!(busy.head.contains("Retry-After: 1"), "{}", busy.head);
    drop((hold, waiting));
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(get(&a, "/healthz").status, 200);
    // A request in flight when SIGTERM arrives is answered; then the server exits 0.
    let (scene, x, y) = scene(&a);
    let slow = {
        let a = a.clone();
        std::thread::spawn(move || {
            let body = json!({"scene_id": scene, "start": {"x": x, "y": y}, "text": "find the chair"}).to_string();
            let mut s = TcpStream::connect(&a).unwrap();
            let head = format!(
                "POST /v1/requests HTTP/1.1\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
                body.len()
            );
            s.write_all(head.as_bytes()).unwrap();
            std::thread::sleep(Duration::from_millis(800));
            s.write_all(body.as_bytes()).unwrap();
            let mut out = String::new();
            s.read_to_string(&mut out).unwrap();
            out
        })
    };
    std::thread::sleep(Duration::from_millis(300));
    let mut server = server;
    let term = Command::new("kill").args(["-TERM", &server.child.id().to_string()]).status().unwrap();
    assert!(term.success());
    let answered = slow.join().unwrap();
    assert!(answered.starts_with("HTTP/1.1 201"), "{answered}");
    let status = server.child.wait().unwrap();
    assert!(status.success(), "exit {status:?}: {}", server.said());
    assert!(server.said().contains("stopped:"));
}

/// The embedded world's simulated verifier decides an arrival from the views it renders at the robot's pose.
#[test]
fn a_simulated_verifier_decides_an_arrival_at_the_robots_pose() {
    let (_d, j) = journal();
    let server = Server::start(run(), &j, &["--verifier", "sim"], &[]);
    let a = server.addr.as_str();
    let (scene, x, y) = scene(a);
    let made =
        post(a, "/v1/requests", &json!({"scene_id": scene, "start": {"x": x, "y": y}, "text": "find the bed"})).json();
    let id = made["id"].as_str().unwrap();
    let g = &made["goals"][0];
    let pose = json!({"x": g["x"], "y": g["y"], "yaw_deg": g["yaw_deg"]});
    let wrong = post(a, &format!("/v1/requests/{id}/arrival"), &json!({"pose": pose, "views": []}));
    assert_eq!(wrong.status, 422);
    assert!(wrong.text().contains("simulated"), "{}", wrong.text());
    let r = post(a, &format!("/v1/requests/{id}/arrival"), &json!({"pose": pose, "views": "simulated"}));
    assert_eq!(r.status, 200, "{}", r.text());
    let kept = get(a, &format!("/v1/requests/{id}")).json();
    let arrival = &kept["legs"][0]["arrival"];
    assert_eq!(arrival["decided_by"], "sim");
    let detail: Value = serde_json::from_str(arrival["detail"].as_str().unwrap()).unwrap();
    assert_eq!(detail["rule"], "strict_dual_geometry");
    assert!(detail["checks"]["visible"].is_boolean());
    assert_eq!(arrival["accepted"], r.json()["accepted"]);
    assert!(get(a, "/metrics").text().contains("sstg_verifier_calls_total{backend=\"sim\",outcome=\"ok\"} 1"));
}

/// A chat-completions endpoint on a loopback port that answers every arrival with `answer` and keeps each body.
fn verifier_endpoint(answer: Value) -> (String, std::sync::Arc<std::sync::Mutex<Vec<Value>>>) {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}/v1", listener.local_addr().unwrap());
    let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let kept = seen.clone();
    std::thread::spawn(move || {
        for conn in listener.incoming() {
            let Ok(mut s) = conn else { continue };
            let mut buf = Vec::new();
            let mut chunk = vec![0u8; 65536];
            let (head, length) = loop {
                let n = s.read(&mut chunk).unwrap_or(0);
                if n == 0 {
                    break (None, 0);
                }
                buf.extend_from_slice(&chunk[..n]);
                if let Some(i) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
                    let head = String::from_utf8_lossy(&buf[..i]).to_lowercase();
                    let length: usize = head
                        .lines()
                        .find_map(|l| l.strip_prefix("content-length: "))
                        .and_then(|v| v.trim().parse().ok())
                        .unwrap_or(0);
                    buf.drain(..i + 4);
                    break (Some(head), length);
                }
            };
            if head.is_none() {
                continue;
            }
            while buf.len() < length {
                let n = s.read(&mut chunk).unwrap_or(0);
                if n == 0 {
                    break;
                }
                buf.extend_from_slice(&chunk[..n]);
            }
            let body: Value = serde_json::from_slice(&buf).unwrap_or(Value::Null);
            kept.lock().unwrap().push(body);
            let reply =
                json!({"model": "stub-vlm", "choices": [{"message": {"content": answer.to_string()}}]}).to_string();
            let _ = write!(
                s,
                "HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{reply}",
                reply.len()
            );
        }
    });
    (url, seen)
}

/// Standard base64 with padding (what a robot's client sends).
fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in bytes.chunks(3) {
        let n =
            (u32::from(c[0]) << 16) | (u32::from(*c.get(1).unwrap_or(&0)) << 8) | u32::from(*c.get(2).unwrap_or(&0));
        for k in 0..4 {
            s.push(if k <= c.len() { ABC[(n >> (18 - 6 * k) & 63) as usize] as char } else { '=' });
        }
    }
    s
}

/// A 16UC1 depth image (a 16-bit greyscale PNG, millimetres) of one depth everywhere, base64.
fn depth_png(mm: u16) -> String {
    let mut bytes = Vec::new();
    let mut enc = png::Encoder::new(&mut bytes, 64, 48);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Sixteen);
    let data: Vec<u8> = (0..64 * 48).flat_map(|_| mm.to_be_bytes()).collect();
    enc.write_header().unwrap().write_image_data(&data).unwrap();
    base64(&bytes)
}

/// The robot's four views go to a live endpoint; its answer and the robot's depth decide (the paper's rule), a
/// rejection gives the next goal, and the endpoint's key is in no output.
#[test]
fn a_live_verifier_is_shown_the_robots_four_views_and_its_answer_decides() {
    let seen_answer = json!({"target_category": "chair", "target_visible": true, "stop_geometry": "valid",
                             "view_index": 0, "bbox_norm": [0.3, 0.3, 0.7, 0.7], "confidence": 0.9});
    let (url, bodies) = verifier_endpoint(seen_answer);
    let (_d, j) = journal();
    let key = "sk-test-verifier-key-9d2c";
    let args = [
        "--verifier",
        "openai",
        "--verifier-url",
        &url,
        "--verifier-model",
        "stub-vlm",
        "--verifier-key-env",
        "SSTG_TEST_VERIFIER_KEY",
        "--access-log",
    ];
    let server = Server::start(run(), &j, &args, &[("SSTG_TEST_VERIFIER_KEY", key)]);
    let a = server.addr.as_str();
    let (scene, x, y) = scene(a);
    let made =
        post(a, "/v1/requests", &json!({"scene_id": scene, "start": {"x": x, "y": y}, "text": "find the chair"}))
            .json();
    let id = made["id"].as_str().unwrap();
    let g = &made["goals"][0];
    let pose = json!({"x": g["x"], "y": g["y"]});
    let jpeg = base64(&[0xFF, 0xD8, 0xFF, 0xE0, 0, 16, b'J', b'F', b'I', b'F']);
    let view = |mm: u16| json!({"colour": jpeg, "depth": depth_png(mm), "intrinsics": {"fx": 320, "fy": 320, "cx": 32, "cy": 24}});
    let three = json!({"pose": pose, "views": [view(1500), view(1500), view(1500)]});
    let r = post(a, &format!("/v1/requests/{id}/arrival"), &three);
    assert!(r.status == 422 && r.text().contains("expected 4"), "{}", r.text());
    // Seen at 1.5 m: accepted.
    let four = json!({"pose": pose, "views": [view(1500), view(1500), view(1500), view(1500)]});
    let r = post(a, &format!("/v1/requests/{id}/arrival"), &four);
    assert_eq!(r.status, 200, "{}", r.text());
    assert_eq!(r.json()["accepted"], true, "{}", r.text());
    let asked = bodies.lock().unwrap().clone();
    assert_eq!(asked.len(), 1);
    let parts = asked[0]["messages"][0]["content"].as_array().unwrap();
    let images = parts.iter().filter(|p| p["type"] == "image_url").count();
    assert_eq!(images, 4, "{parts:?}");
    assert!(parts[0]["text"].as_str().unwrap().contains("chair"));
    // Seen, but the robot's depth says 4 m: the paper's rule rejects, and the next goal comes back.
    let made =
        post(a, "/v1/requests", &json!({"scene_id": scene, "start": {"x": x, "y": y}, "text": "find the chair"}))
            .json();
    let id = made["id"].as_str().unwrap();
    let far = json!({"pose": pose, "views": [view(4000), view(4000), view(4000), view(4000)]});
    let r = post(a, &format!("/v1/requests/{id}/arrival"), &far).json();
    assert_eq!(r["accepted"], false, "{r}");
    assert!(r["next"].is_object() || r["status"] == "exhausted", "{r}");
    let detail: Value = serde_json::from_str(
        get(a, &format!("/v1/requests/{id}")).json()["legs"][0]["arrival"]["detail"].as_str().unwrap(),
    )
    .unwrap();
    assert_eq!((detail["checks"]["visible"].clone(), detail["checks"]["depth"].clone()), (json!(true), json!(false)));
    std::thread::sleep(Duration::from_millis(200));
    let said = server.said();
    assert!(!said.contains(key), "the key is in the log");
    assert!(!String::from_utf8_lossy(&std::fs::read(&j).unwrap()).contains(key), "the key is in the journal");
}

/// Recorded answers judge a goal as the batch verifier judged it: a goal with no answer says which signature to
/// record, and once recorded it is accepted.
#[test]
fn a_replay_verifier_judges_a_goal_by_its_recorded_answer() {
    let (d, j) = journal();
    let answers = d.path().join("answers.jsonl");
    std::fs::write(&answers, "").unwrap();
    let args = ["--verifier", "replay", "--verifier-answers", p(&answers)];
    let server = Server::start(run(), &j, &args, &[]);
    let a = server.addr.as_str();
    let (scene, x, y) = scene(a);
    let ask = json!({"scene_id": scene, "start": {"x": x, "y": y}, "text": "find the chair"});
    let id = post(a, "/v1/requests", &ask).json()["id"].as_str().unwrap().to_owned();
    let g = get(a, &format!("/v1/requests/{id}")).json()["current_goal"].clone();
    let body = json!({"pose": {"x": g["x"], "y": g["y"]}, "views": "recorded"});
    let missing = post(a, &format!("/v1/requests/{id}/arrival"), &body);
    assert_eq!(missing.status, 422, "{}", missing.text());
    let said = missing.json()["error"].as_str().unwrap().to_owned();
    let signature = said.split("signature \"").nth(1).unwrap().split('"').next().unwrap().to_owned();
    drop(server);
    let raw = json!({"target_visible": true, "stop_geometry": "valid", "view_index": 0, "bbox_norm": [0.3, 0.3, 0.7, 0.7],
                     "confidence": 0.9});
    std::fs::write(&answers, json!({"signature": signature, "raw": raw.to_string(), "depth_m": 1.2}).to_string())
        .unwrap();
    let server = Server::start(run(), &j, &args, &[]);
    let r = post(&server.addr, &format!("/v1/requests/{id}/arrival"), &body);
    assert_eq!(r.status, 200, "{}", r.text());
    assert_eq!(r.json()["accepted"], true);
    assert_eq!(get(&server.addr, &format!("/v1/requests/{id}")).json()["legs"][0]["arrival"]["decided_by"], "replay");
}
