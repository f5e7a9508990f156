//! The live detector against a real HTTP server on a loopback port, speaking chat completions: the success
//! path, 429 then success (honouring Retry-After), 500 until the retries are spent, a timeout, a body that is not
//! JSON, a budget that runs out, and an interrupted run resumed from the answer cache with only the missing
//! requests sent. Failed requests are recorded as failed responses and the run goes on.
#![allow(clippy::unwrap_used)]

#[path = "common/chat_server.rs"]
mod chat_server;
mod common;

use std::sync::{Arc, Mutex};
use std::time::Duration;

use chat_server::{Reply, Server, answer, ok, serve};
use serde_json::Value;
use sstg_stages::chat::ChatParams;
use sstg_stages::detect::openai::OpenAiDetector;
use sstg_stages::detect::{Params, run};
use sstg_tables::responses::Status;
use sstg_tables::views::ViewRow;

/// Three nodes of four views, each node's images distinct; their frames written to a table in `dir`.
fn nodes(dir: &std::path::Path) -> Vec<ViewRow> {
    let (mut views, mut frames) = (Vec::new(), Vec::new());
    for node in 0..3u32 {
        for i in 0..4u32 {
            let (v, mut f) = common::view(node, i, f64::from(node), 0.0, f64::from(i) * 90.0, 2.0);
            f.rgb.iter_mut().enumerate().for_each(|(k, b)| *b = (k as u32 * (node + 1) * 7 + i * 13) as u8);
            views.push(v);
            frames.push(f);
        }
    }
    sstg_tables::io::write_table(dir, &frames).unwrap();
    views
}

fn chat(server: &Server) -> ChatParams {
    ChatParams {
        base_url: server.base_url.clone(),
        model: "sim-vlm".into(),
        api_key_env: "SSTG_TEST_UNSET_KEY".into(),
        backoff_s: 0.01,
        max_backoff_s: 0.05,
        max_retries: 2,
        timeout_s: 5.0,
        ..ChatParams::default()
    }
}

fn detect(
    views: &[ViewRow],
    dir: &std::path::Path,
    chat: &ChatParams,
    cache: &std::path::Path,
) -> sstg_stages::detect::Output {
    let params = Params { backend: sstg_stages::backend::Backend::Openai, openai: chat.clone(), ..Params::default() };
    let detector = OpenAiDetector::new(chat, &params.prompt, params.layout, dir, Some(cache)).unwrap();
    run(views, &detector, &params).unwrap()
}

fn statuses(o: &sstg_stages::detect::Output) -> Vec<Status> {
    o.responses.iter().map(|r| r.status).collect()
}

#[test]
fn answers_are_parsed_recorded_and_cached() {
    let dir = tempfile::tempdir().unwrap();
    let views = nodes(dir.path());
    let server = serve(Box::new(|_, b| ok(b)));
    let cache = dir.path().join("answers");
    let o = detect(&views, dir.path(), &chat(&server), &cache);
    assert_eq!(statuses(&o), vec![Status::Ok; 3]);
    let r = &o.responses[0];
    assert_eq!(
        (r.backend.as_str(), r.model.as_str(), r.prompt_version.as_str()),
        ("openai", "sim-vlm-1", "sstg-grounding-v1")
    );
    assert_eq!((r.prompt_tokens, r.completion_tokens, r.detections_kept), (Some(812), Some(40), 1));
    assert!(r.latency_s.is_some_and(|l| l >= 0.0));
    assert_eq!(o.detections.len(), 3);
    // The request: the prompt, then VIEW k: and a JPEG data URL for each view, at temperature 0.
    let seen = server.seen.lock().unwrap().clone();
    assert_eq!(seen.len(), 3);
    let b = &seen[0].body;
    assert_eq!(
        (b["model"].as_str(), b["temperature"].as_i64(), b["max_tokens"].as_u64()),
        (Some("sim-vlm"), Some(0), Some(1600))
    );
    let parts = b["messages"][0]["content"].as_array().unwrap();
    assert_eq!(parts.len(), 1 + 2 * 4);
    assert!(parts[0]["text"].as_str().unwrap().contains("tv_monitor"));
    assert_eq!(parts[1]["text"], "VIEW 0:");
    assert!(parts[2]["image_url"]["url"].as_str().unwrap().starts_with("data:image/jpeg;base64,/9j/"));
    assert!(seen[0].authorization.is_none(), "no key in the environment, no header");
    // A second run sends nothing and gives the same rows.
    let again = detect(&views, dir.path(), &chat(&server), &cache);
    assert_eq!(server.seen.lock().unwrap().len(), 3);
    assert_eq!(again.responses, o.responses);
    assert_eq!(again.detections, o.detections);
}

#[test]
fn rate_limits_and_server_errors_are_retried_then_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let views = nodes(dir.path());
    // The first request gets 429 (Retry-After 0); node 1's (the third request and its retries) get 500 always.
    let first_images = Arc::new(Mutex::new(None::<String>));
    let script = {
        let node1 = first_images.clone();
        move |n: usize, b: &Value| {
            let url = b["messages"][0]["content"][2]["image_url"]["url"].as_str().unwrap().to_owned();
            if n == 0 {
                return Reply {
                    status: 429,
                    body: "{\"error\":\"slow down\"}".into(),
                    delay: Duration::ZERO,
                    retry_after: Some("0"),
                };
            }
            let mut g = node1.lock().unwrap();
            if n == 2 && g.is_none() {
                *g = Some(url.clone());
            }
            if g.as_deref() == Some(url.as_str()) {
                return Reply {
                    status: 500,
                    body: "{\"error\":\"boom\"}".into(),
                    delay: Duration::ZERO,
                    retry_after: None,
                };
            }
            ok(b)
        }
    };
    let server = serve(Box::new(script));
    let mut c = chat(&server);
    c.concurrency = 1;
    let o = detect(&views, dir.path(), &c, &dir.path().join("answers"));
    let failed: Vec<_> = o.responses.iter().filter(|r| r.status == Status::RequestError).collect();
    assert_eq!(failed.len(), 1, "{:?}", o.responses);
    let why = failed[0].error.as_deref().unwrap();
    assert!(why.contains("HTTP 500") && why.contains("after 3 attempts"), "{why}");
    assert_eq!(o.responses.iter().filter(|r| r.status == Status::Ok).count(), 2);
    // 429 + retry, then 500 × 3, then the last node: 6 requests.
    assert_eq!(server.seen.lock().unwrap().len(), 6);
    // The failed node is asked again on the next run (failures are not cached); the others are not.
    let before = server.seen.lock().unwrap().len();
    let _ = detect(&views, dir.path(), &c, &dir.path().join("answers"));
    assert_eq!(server.seen.lock().unwrap().len() - before, 3, "only the failed node is re-requested (3 attempts)");
}

#[test]
fn a_timeout_and_a_body_that_is_not_json() {
    let dir = tempfile::tempdir().unwrap();
    let views = nodes(dir.path());
    // Request 0 stalls past the timeout (its retry, request 1, is answered); request 2 (node 1) answers HTML.
    let server = serve(Box::new(|n, b| match n {
        0 => Reply { status: 200, body: answer(b), delay: Duration::from_millis(1500), retry_after: None },
        2 => Reply { status: 200, body: "<html>bad gateway</html>".into(), delay: Duration::ZERO, retry_after: None },
        _ => ok(b),
    }));
    let mut c = chat(&server);
    c.timeout_s = 0.5;
    c.concurrency = 1;
    let o = detect(&views, dir.path(), &c, &dir.path().join("answers"));
    assert_eq!(statuses(&o), vec![Status::Ok, Status::RequestError, Status::Ok], "{:?}", o.responses);
    let why = o.responses[1].error.as_deref().unwrap();
    assert!(why.contains("not JSON") && why.contains("bad gateway"), "{why}");
    // The timed-out request was retried once; the HTML answer was not retried.
    assert_eq!(server.seen.lock().unwrap().len(), 4);
}

#[test]
fn a_budget_that_runs_out_and_a_resumed_run() {
    let dir = tempfile::tempdir().unwrap();
    let views = nodes(dir.path());
    let server = serve(Box::new(|_, b| ok(b)));
    let cache = dir.path().join("answers");
    let mut c = chat(&server);
    c.budget = 2;
    c.concurrency = 1;
    let o = detect(&views, dir.path(), &c, &cache);
    assert_eq!(statuses(&o), vec![Status::Ok, Status::Ok, Status::RequestError]);
    assert!(o.responses[2].error.as_deref().unwrap().contains("budget (2 requests) is spent"));
    assert_eq!(server.seen.lock().unwrap().len(), 2);
    // The interrupted run resumes: only the missing node is asked for, and the rows are those of one clean run.
    c.budget = 0;
    let resumed = detect(&views, dir.path(), &c, &cache);
    assert_eq!(server.seen.lock().unwrap().len(), 3);
    assert_eq!(statuses(&resumed), vec![Status::Ok; 3]);
    let fresh = detect(&views, dir.path(), &c, &tempfile::tempdir().unwrap().path().join("a"));
    assert_eq!(resumed.detections, fresh.detections);
}

/// Standard base64 back to bytes (the test's own decoder, to read the image a request carried).
fn unbase64(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        _ => 63,
    };
    let digits: Vec<u8> = text.bytes().filter(|c| *c != b'=').map(value).collect();
    let mut out = Vec::new();
    for chunk in digits.chunks(4) {
        let n = chunk.iter().enumerate().fold(0u32, |n, (i, d)| n | (u32::from(*d) << (18 - 6 * i)));
        out.extend_from_slice(&n.to_be_bytes()[1..chunk.len()]);
    }
    out
}

/// On the 2×2 panorama the request is the panorama prompt and one 1280×720 JPEG with view k in tile k (each
/// view's colour where its tile is), and a box in the bottom-right tile of the answer is view 3's.
#[test]
fn the_panorama_layout_sends_one_tiled_image_and_reads_boxes_by_tile() {
    let dir = tempfile::tempdir().unwrap();
    let (mut views, mut frames) = (Vec::new(), Vec::new());
    let colours = [[200u8, 30, 30], [30, 200, 30], [30, 30, 200], [220, 220, 40]];
    for i in 0..4u32 {
        let (v, mut f) = common::view(0, i, 0.0, 0.0, f64::from(i) * 90.0, 2.0);
        f.rgb = colours[i as usize].repeat(f.rgb.len() / 3);
        views.push(v);
        frames.push(f);
    }
    sstg_tables::io::write_table(dir.path(), &frames).unwrap();
    let server = serve(Box::new(|_, _| Reply {
        status: 200,
        body: serde_json::json!({"model": "qwen", "choices": [{"message": {"content":
            "[{\"bbox_2d\":[700,400,900,600],\"label\":\"chair\",\"confidence\":0.8}]"}}]})
        .to_string(),
        delay: Duration::ZERO,
        retry_after: None,
    }));
    let chat = chat(&server);
    let params = Params {
        backend: sstg_stages::backend::Backend::Openai,
        openai: chat.clone(),
        layout: sstg_world::detector::Layout::Panorama2x2,
        parser: sstg_stages::detect::local::PANORAMA_VERSION.into(),
        prompt: "sstg-grounding-panorama-v1".into(),
        ..Params::default()
    };
    <sstg_stages::detect::Detect as sstg_stage_api::Stage>::check(&params).unwrap();
    let detector = OpenAiDetector::new(&chat, &params.prompt, params.layout, dir.path(), None).unwrap();
    let o = run(&views, &detector, &params).unwrap();
    assert_eq!(o.detections.len(), 1);
    assert_eq!((o.detections[0].view_index, o.detections[0].category.as_deref()), (Some(3), Some("chair")));
    let seen = server.seen.lock().unwrap().clone();
    let parts = seen[0].body["messages"][0]["content"].as_array().unwrap().clone();
    assert_eq!(parts.len(), 2, "the prompt and one image");
    assert!(parts[0]["text"].as_str().unwrap().contains("tiled 2x2"));
    assert!(seen[0].body.get("response_format").is_none_or(|f| f["type"] != "json_schema"));
    let url = parts[1]["image_url"]["url"].as_str().unwrap();
    let jpeg = unbase64(url.trim_start_matches("data:image/jpeg;base64,"));
    let mut d = jpeg_decoder::Decoder::new(jpeg.as_slice());
    let px = d.decode().unwrap();
    let info = d.info().unwrap();
    assert_eq!((info.width, info.height), (1280, 720));
    for (k, c) in colours.iter().enumerate() {
        let (x, y) = (320 + 640 * (k % 2), 180 + 360 * (k / 2));
        let at = &px[3 * (y * 1280 + x)..3 * (y * 1280 + x) + 3];
        assert!(at.iter().zip(c).all(|(a, b)| a.abs_diff(*b) < 12), "tile {k}: {at:?} against {c:?}");
    }
    // A views prompt with the panorama layout, or the panorama layout with the views parser, is refused.
    let check =
        |p: &Params| <sstg_stages::detect::Detect as sstg_stage_api::Stage>::check(p).map_err(|e| e.to_string());
    let err = check(&Params { prompt: "sstg-grounding-v1".into(), ..params.clone() }).unwrap_err();
    assert!(err.contains("sstg-grounding-panorama-v1"), "{err}");
    let err = check(&Params { parser: "bbox-norm-or-1000-v2".into(), ..params }).unwrap_err();
    assert!(err.contains("qwen-panorama-v1"), "{err}");
}

/// A vocabulary of one's own on a live endpoint: the open prompt lists it, and the answer's `toy` is kept.
#[test]
fn a_vocabulary_of_ones_own_is_asked_for_and_kept() {
    let dir = tempfile::tempdir().unwrap();
    let views = nodes(dir.path());
    let server = serve(Box::new(|_, _| {
        let raw = serde_json::json!({"detections": [{"view_index": 1, "category": "toy",
                                     "bbox_norm": [0.2, 0.3, 0.5, 0.9], "confidence": 0.9}]});
        let body = serde_json::json!({"model": "sim-vlm-1", "choices": [{"message": {"content": raw.to_string()}}]});
        Reply { status: 200, body: body.to_string(), delay: Duration::ZERO, retry_after: None }
    }));
    let chat = chat(&server);
    let params = Params {
        backend: sstg_stages::backend::Backend::Openai,
        openai: chat.clone(),
        prompt: "sstg-grounding-open-v1".into(),
        categories: vec!["chair".into(), "toy".into()],
        ..Params::default()
    };
    let detector = OpenAiDetector::new(&chat, &params.prompt, params.layout, dir.path(), None)
        .unwrap()
        .with_categories(&params.categories);
    let o = run(&views, &detector, &params).unwrap();
    let text = server.seen.lock().unwrap()[0].body["messages"][0]["content"][0]["text"].as_str().unwrap().to_owned();
    assert!(text.contains("categories: chair, toy.") && !text.contains("{categories}"), "{text}");
    assert!(
        o.detections
            .iter()
            .all(|d| d.category.as_deref() == Some("toy") && d.status == sstg_tables::detections::Status::Ok)
    );
}
