//! A chat-completions server for tests: a real HTTP/1.1 listener on a loopback port whose answers follow a
//! script, recording what it was sent (shared by `sstg-stages` and `sstg-cli` tests, included by path).
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpListener;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::{Value, json};

/// What the server sends for one request.
pub struct Reply {
    pub status: u16,
    pub body: String,
    pub delay: Duration,
    pub retry_after: Option<&'static str>,
}

/// A request as the server saw it.
#[derive(Clone)]
pub struct Seen {
    pub body: Value,
    pub authorization: Option<String>,
}

pub type Script = dyn Fn(usize, &Value) -> Reply + Send + Sync;

/// A chat-completions server on 127.0.0.1 answering each request (numbered from 0) by `script`.
pub struct Server {
    pub base_url: String,
    pub seen: Arc<Mutex<Vec<Seen>>>,
}

pub fn serve(script: Box<Script>) -> Server {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let base_url = format!("http://{}/v1", listener.local_addr().unwrap());
    let seen = Arc::new(Mutex::new(Vec::new()));
    let count = Arc::new(AtomicUsize::new(0));
    let script: Arc<Script> = Arc::from(script);
    let log = seen.clone();
    std::thread::spawn(move || {
        for stream in listener.incoming() {
            let Ok(mut stream) = stream else { continue };
            let (script, log, count) = (script.clone(), log.clone(), count.clone());
            std::thread::spawn(move || {
                let mut reader = BufReader::new(stream.try_clone().unwrap());
                let mut line = String::new();
                reader.read_line(&mut line).unwrap();
                assert!(line.starts_with("POST /v1/chat/completions "), "{line}");
                let (mut length, mut authorization) = (0usize, None);
                loop {
                    let mut h = String::new();
                    reader.read_line(&mut h).unwrap();
                    let h = h.trim_end();
                    if h.is_empty() {
                        break;
                    }
                    let (k, v) = h.split_once(':').unwrap();
                    match k.to_ascii_lowercase().as_str() {
                        "content-length" => length = v.trim().parse().unwrap(),
                        "authorization" => authorization = Some(v.trim().to_owned()),
                        _ => {}
                    }
                }
                let mut body = vec![0; length];
                reader.read_exact(&mut body).unwrap();
                let body: Value = serde_json::from_slice(&body).unwrap();
                let n = count.fetch_add(1, Ordering::SeqCst);
                log.lock().unwrap().push(Seen { body: body.clone(), authorization });
                let reply = script(n, &body);
                std::thread::sleep(reply.delay);
                let mut extra = reply.retry_after.map(|s| format!("Retry-After: {s}\r\n")).unwrap_or_default();
                // A redirect's body is where it points.
                if (300..400).contains(&reply.status) {
                    extra = format!("{extra}Location: {}\r\n", reply.body);
                }
                let head = format!(
                    "HTTP/1.1 {} X\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n{extra}\r\n",
                    reply.status,
                    reply.body.len()
                );
                // The client may have given up (a timeout): a failed write is its business.
                let _ = stream.write_all(head.as_bytes()).and_then(|()| stream.write_all(reply.body.as_bytes()));
            });
        }
    });
    Server { base_url, seen }
}

/// The simulated model: one detection in VIEW 0 whose category follows the first image's bytes; asked about an
/// arrival (the prompt names ARRIVAL VIEW), the target seen in view 0 at a valid stop.
pub fn answer(body: &Value) -> String {
    let parts = body["messages"][0]["content"].as_array().unwrap();
    if parts.iter().any(|p| p["text"].as_str().is_some_and(|t| t.starts_with("ARRIVAL VIEW"))) {
        let raw = json!({"target_visible": true, "stop_geometry": "valid", "view_index": 0,
                         "bbox_norm": [0.3, 0.3, 0.7, 0.7], "confidence": 0.9});
        return json!({"model": "sim-vlm-1", "choices": [{"message": {"content": raw.to_string()}}]}).to_string();
    }
    let first = body["messages"][0]["content"].as_array().unwrap().iter().find_map(|p| p["image_url"]["url"].as_str());
    let h = first.unwrap().bytes().fold(0u64, |h, b| h.wrapping_mul(31).wrapping_add(u64::from(b)));
    let category = ["chair", "sofa", "bed", "plant"][(h % 4) as usize];
    let raw = json!({"detections": [{"view_index": 0, "category": category, "bbox_norm": [0.2, 0.3, 0.5, 0.9], "confidence": 0.9}]});
    json!({"model": "sim-vlm-1", "choices": [{"message": {"role": "assistant", "content": raw.to_string()}}],
           "usage": {"prompt_tokens": 812, "completion_tokens": 40}})
    .to_string()
}

pub fn ok(body: &Value) -> Reply {
    Reply { status: 200, body: answer(body), delay: Duration::ZERO, retry_after: None }
}
