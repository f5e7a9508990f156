//! `sstg serve` in a child process on a loopback port, and a plain HTTP/1.1 client for it.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use serde_json::Value;

use super::p;

/// A running server; killed when dropped.
pub struct Server {
    pub child: Child,
    pub addr: String,
    pub log: std::sync::mpsc::Receiver<String>,
}

impl Server {
    pub fn start(run: &Path, journal: &Path, extra: &[&str], env: &[(&str, &str)]) -> Self {
        let mut c = Command::new(env!("CARGO_BIN_EXE_sstg"));
        c.args(["serve", "--run", p(run), "--addr", "127.0.0.1:0", "--journal", p(journal)]).args(extra);
        for (k, v) in env {
            c.env(k, v);
        }
        let child = c.stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        let mut server = Self { child, addr: String::new(), log: rx };
        let stderr = server.child.stderr.take().unwrap();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let mut said = Vec::new();
        loop {
            let line = server.log.recv_timeout(Duration::from_mins(2)).unwrap_or_else(|_| panic!("no start: {said:?}"));
            if let Some(rest) = line.split_once("on http://").map(|(_, r)| r) {
                rest.split('/').next().unwrap().clone_into(&mut server.addr);
                return server;
            }
            said.push(line);
        }
    }

    pub fn kill9(mut self) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }

    /// Everything it has said on stderr since it started.
    pub fn said(&self) -> String {
        self.log.try_iter().collect::<Vec<_>>().join("\n")
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// An HTTP answer.
#[derive(Debug)]
pub struct Answer {
    pub status: u16,
    pub head: String,
    pub body: Vec<u8>,
}

impl Answer {
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&self.body)))
    }
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }
}

/// Sends raw bytes and reads the whole answer (the server closes after one); `None` when there is no whole answer.
pub fn try_raw(addr: &str, bytes: &[u8]) -> Option<Answer> {
    let mut s = TcpStream::connect(addr).ok()?;
    s.set_read_timeout(Some(Duration::from_mins(1))).ok()?;
    let _ = s.write_all(bytes);
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    let split = out.windows(4).position(|w| w == b"\r\n\r\n")?;
    let head = String::from_utf8_lossy(&out[..split]).into_owned();
    let status = head.split(' ').nth(1)?.parse().ok()?;
    let length: usize =
        head.lines().find_map(|l| l.strip_prefix("Content-Length: ")).and_then(|v| v.trim().parse().ok())?;
    let body = out[split + 4..].to_vec();
    (body.len() == length).then_some(Answer { status, head, body })
}

pub fn raw(addr: &str, bytes: &[u8]) -> Answer {
    try_raw(addr, bytes).unwrap_or_else(|| panic!("no whole answer from {addr}"))
}

pub fn request_bytes(addr: &str, method: &str, path: &str, body: Option<&Value>, headers: &[&str]) -> Vec<u8> {
    let body = body.map(Value::to_string).unwrap_or_default();
    let mut req = format!("{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Length: {}\r\n", body.len());
    if !body.is_empty() {
        req.push_str("Content-Type: application/json\r\n");
    }
    for h in headers {
        req.push_str(h);
        req.push_str("\r\n");
    }
    req.push_str("\r\n");
    req.push_str(&body);
    req.into_bytes()
}

pub fn call(addr: &str, method: &str, path: &str, body: Option<&Value>, headers: &[&str]) -> Answer {
    raw(addr, &request_bytes(addr, method, path, body, headers))
}

pub fn get(addr: &str, path: &str) -> Answer {
    call(addr, "GET", path, None, &[])
}

pub fn post(addr: &str, path: &str, body: &Value) -> Answer {
    call(addr, "POST", path, Some(body), &[])
}
