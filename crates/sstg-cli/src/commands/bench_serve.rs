//! `sstg bench serve`: `sstg serve` under load, on loopback only and bounded in time. The server is this binary in a
//! child process; clients are threads speaking plain HTTP/1.1. Each phase runs N clients for a fixed time, each
//! looping over a request, a rejected arrival and a read-back; then a fault run kills the server with SIGKILL under
//! load, restarts it on the same journal, and counts the acknowledged operations it lost.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};

/// The routes timed, in the order printed.
const ROUTES: [&str; 3] = ["POST /v1/requests", "POST /v1/requests/{id}/arrival", "GET /v1/requests/{id}"];

struct Server {
    child: Child,
    addr: String,
    _log: Receiver<String>,
}

impl Server {
    fn start(run: &Path, journal: &Path, workers: usize) -> Result<Self> {
        let exe = std::env::current_exe().context("finding the sstg binary")?;
        let mut child = Command::new(exe)
            .args(["serve", "--run"])
            .arg(run)
            .args(["--addr", "127.0.0.1:0", "--workers", &workers.to_string(), "--journal"])
            .arg(journal)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .context("starting sstg serve")?;
        let stderr = child.stderr.take().context("the server's stderr")?;
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let mut said = Vec::new();
        loop {
            let Ok(line) = rx.recv_timeout(Duration::from_mins(5)) else {
                let _ = child.kill();
                bail!("sstg serve did not start: {}", said.join("\n"));
            };
            if let Some((_, rest)) = line.split_once("on http://") {
                let addr = rest.split('/').next().unwrap_or_default().to_owned();
                return Ok(Self { child, addr, _log: rx });
            }
            said.push(line);
        }
    }

    /// Resident and peak memory, MiB (`/proc/PID/status`).
    fn memory(&self) -> (f64, f64) {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id())).unwrap_or_default();
        let kib = |key: &str| {
            status
                .lines()
                .find_map(|l| l.strip_prefix(key))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
                .unwrap_or(0.0)
        };
        (kib("VmRSS:") / 1024.0, kib("VmHWM:") / 1024.0)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One HTTP exchange: status and body; `None` when no whole answer came.
fn exchange(addr: &str, method: &str, path: &str, body: Option<&Value>) -> Option<(u16, Vec<u8>)> {
    let body = body.map(Value::to_string).unwrap_or_default();
    let mut s = TcpStream::connect(addr).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(30))).ok()?;
    let _ = s.set_nodelay(true);
    let head = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
        body.len()
    );
    s.write_all(head.as_bytes()).ok()?;
    s.write_all(body.as_bytes()).ok()?;
    let mut out = Vec::new();
    s.read_to_end(&mut out).ok()?;
    let split = out.windows(4).position(|w| w == b"\r\n\r\n")?;
    let head = String::from_utf8_lossy(&out[..split]);
    let status = head.split(' ').nth(1)?.parse().ok()?;
    let length: usize = head.lines().find_map(|l| l.strip_prefix("Content-Length: ")).and_then(|v| v.parse().ok())?;
    let body = out[split + 4..].to_vec();
    (body.len() == length).then_some((status, body))
}

/// What one client may ask: scenes, their starts and categories.
#[derive(Clone)]
struct Workload {
    asks: Vec<Value>,
}

impl Workload {
    fn read(addr: &str) -> Result<Self> {
        let (status, body) = exchange(addr, "GET", "/v1/scenes", None).context("GET /v1/scenes")?;
        if status != 200 {
            bail!("GET /v1/scenes answered {status}");
        }
        let scenes: Value = serde_json::from_slice(&body)?;
        let mut asks = Vec::new();
        for s in scenes["scenes"].as_array().into_iter().flatten() {
            for c in s["categories"].as_array().into_iter().flatten() {
                asks.push(json!({"scene_id": s["scene_id"], "start": s["suggested_start"],
                                 "text": format!("find the {}", c.as_str().unwrap_or_default().replace('_', " "))}));
            }
        }
        if asks.is_empty() {
            bail!("the run has no scene with a category to ask for");
        }
        Ok(Self { asks })
    }
}

/// What a client saw.
#[derive(Default)]
struct Seen {
    /// Route index → latencies, seconds.
    latency: [Vec<f64>; 3],
    busy: u64,
    errors: u64,
    /// Acknowledged: request id, its goals, and the next goal its acknowledged rejection gave.
    acked: Vec<(String, Value, Option<Value>)>,
}

fn client(addr: &str, work: &Workload, seed: usize, until: Instant) -> Seen {
    let mut seen = Seen::default();
    let mut i = seed.wrapping_mul(7919);
    let timed = |route: usize, method: &str, path: &str, body: Option<&Value>, seen: &mut Seen| {
        let t = Instant::now();
        let got = exchange(addr, method, path, body);
        match &got {
            Some((429, _)) => seen.busy += 1,
            Some((s, _)) if *s < 400 => seen.latency[route].push(t.elapsed().as_secs_f64()),
            _ => seen.errors += 1,
        }
        got
    };
    while Instant::now() < until {
        i = i.wrapping_add(1);
        let ask = &work.asks[i % work.asks.len()];
        let Some((201, body)) = timed(0, "POST", "/v1/requests", Some(ask), &mut seen) else { continue };
        let Ok(made) = serde_json::from_slice::<Value>(&body) else { continue };
        let id = made["id"].as_str().unwrap_or_default().to_owned();
        seen.acked.push((id.clone(), made["goals"].clone(), None));
        let g = &made["goals"][0];
        let arrival = json!({"leg": 0, "pose": {"x": g["x"], "y": g["y"]}, "verdict": "reject"});
        if let Some((200, body)) = timed(1, "POST", &format!("/v1/requests/{id}/arrival"), Some(&arrival), &mut seen)
            && let Ok(r) = serde_json::from_slice::<Value>(&body)
            && let Some(last) = seen.acked.last_mut()
        {
            last.2 = Some(r["next"].clone());
        }
        timed(2, "GET", &format!("/v1/requests/{id}"), None, &mut seen);
    }
    seen
}

fn load(addr: &str, work: &Workload, clients: usize, seconds: f64) -> Seen {
    let until = Instant::now() + Duration::from_secs_f64(seconds);
    let handles: Vec<_> = (0..clients)
        .map(|c| {
            let (addr, work) = (addr.to_owned(), work.clone());
            std::thread::spawn(move || client(&addr, &work, c, until))
        })
        .collect();
    let mut all = Seen::default();
    for h in handles {
        if let Ok(s) = h.join() {
            for (a, b) in all.latency.iter_mut().zip(s.latency) {
                a.extend(b);
            }
            all.busy += s.busy;
            all.errors += s.errors;
            all.acked.extend(s.acked);
        }
    }
    all
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// Acknowledged operations the restarted server does not have.
fn lost(addr: &str, acked: &[(String, Value, Option<Value>)]) -> (usize, usize) {
    let (mut lost, mut ops) = (0, 0);
    for (id, goals, next) in acked {
        ops += 1 + usize::from(next.is_some());
        let Some((200, body)) = exchange(addr, "GET", &format!("/v1/requests/{id}"), None) else {
            lost += 1 + usize::from(next.is_some());
            continue;
        };
        let now: Value = serde_json::from_slice(&body).unwrap_or(Value::Null);
        if now["goals"] != *goals {
            lost += 1;
        }
        if let Some(next) = next {
            let kept = now["legs"][0]["arrival"]["accepted"] == false
                && (next.is_null() && now["status"] == "exhausted" || now["legs"][1]["goal"] == *next);
            lost += usize::from(!kept);
        }
    }
    (lost, ops)
}

/// `sstg bench serve`.
pub fn run(run: &Path, seconds: f64, clients: &[usize], workers: usize, fault_seconds: f64) -> Result<ExitCode> {
    if !(seconds > 0.0 && seconds <= 600.0 && fault_seconds > 0.0 && fault_seconds <= 600.0) {
        bail!("--seconds and --fault-seconds: expected (0, 600]");
    }
    let scratch = tempfile::Builder::new().prefix("sstg-bench-serve-").tempdir()?;
    let journal = scratch.path().join("journal");
    let started = Instant::now();
    let server = Server::start(run, &journal, workers)?;
    let load_s = started.elapsed().as_secs_f64();
    let (rss0, _) = server.memory();
    let work = Workload::read(&server.addr)?;
    println!(
        "sstg serve on {}: {} asks over the run's scenes; loaded in {load_s:.1} s, {rss0:.0} MiB resident; {workers} \
         workers; {seconds} s a phase, loopback only",
        run.display(),
        work.asks.len()
    );
    println!();
    println!(
        "| clients | requests/s | operations/s | request p50 / p99 ms | arrival p50 / p99 ms | read p50 / p99 ms | \
         429 | errors | RSS / peak MiB |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut p99_one: Option<[f64; 3]> = None;
    let mut ratios = Vec::new();
    for &n in clients {
        let seen = load(&server.addr, &work, n, seconds);
        let (rss, peak) = server.memory();
        let mut p = [[0.0; 2]; 3];
        for (k, lat) in seen.latency.iter().enumerate() {
            let mut l = lat.clone();
            l.sort_by(f64::total_cmp);
            p[k] = [quantile(&l, 0.5) * 1e3, quantile(&l, 0.99) * 1e3];
        }
        let ops: usize = seen.latency.iter().map(Vec::len).sum();
        println!(
            "| {n} | {:.0} | {:.0} | {:.1} / {:.1} | {:.1} / {:.1} | {:.1} / {:.1} | {} | {} | {rss:.0} / {peak:.0} |",
            seen.latency[0].len() as f64 / seconds,
            ops as f64 / seconds,
            p[0][0],
            p[0][1],
            p[1][0],
            p[1][1],
            p[2][0],
            p[2][1],
            seen.busy,
            seen.errors
        );
        let p99 = [p[0][1], p[1][1], p[2][1]];
        match p99_one {
            None => p99_one = Some(p99),
            Some(one) => ratios.push((n, [p99[0] / one[0], p99[1] / one[1], p99[2] / one[2]])),
        }
    }
    println!();
    for (n, r) in &ratios {
        println!(
            "p99 at {n} clients against one client: {}",
            ROUTES.iter().zip(r).map(|(route, x)| format!("{route} {x:.1}x")).collect::<Vec<_>>().join(", ")
        );
    }
    drop(server);

    // The fault run: SIGKILL under load, then a restart on the same journal.
    let fault_journal = scratch.path().join("fault-journal");
    let server = Server::start(run, &fault_journal, workers)?;
    let addr = server.addr.clone();
    let killer = {
        let half = Duration::from_secs_f64(fault_seconds / 2.0);
        let mut server = server;
        std::thread::spawn(move || {
            std::thread::sleep(half);
            let _ = server.child.kill();
            let _ = server.child.wait();
        })
    };
    let seen = load(&addr, &work, 8, fault_seconds);
    let _ = killer.join();
    let restarted = Instant::now();
    let server = Server::start(run, &fault_journal, workers)?;
    let restart_s = restarted.elapsed().as_secs_f64();
    let (lost, ops) = lost(&server.addr, &seen.acked);
    println!();
    println!(
        "fault run: 8 clients, SIGKILL after {:.0} s, restart in {restart_s:.1} s: {lost} of {ops} acknowledged \
         operations lost ({} requests, {} rejected arrivals)",
        fault_seconds / 2.0,
        seen.acked.len(),
        seen.acked.iter().filter(|a| a.2.is_some()).count()
    );
    drop(server);
    Ok(if lost == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
