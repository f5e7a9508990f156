//! The server: one thread accepts connections into a bounded queue, a fixed pool of workers answers them. A full
//! queue is answered at once with 429 and `Retry-After`, so a burst of robots slows nobody already queued. SIGTERM
//! or SIGINT stops accepting, lets the workers finish every accepted connection, and returns.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::api::Service;
use crate::error::{Error, Result};
use crate::http::{self, Limits, ReadError, Response};

/// How the server runs.
#[derive(Debug, Clone)]
pub struct Config {
    /// Worker threads.
    pub workers: usize,
    /// Accepted connections waiting for a worker, at most; more are answered 429.
    pub queue: usize,
    /// What one request may be.
    pub limits: Limits,
    /// How long writing a response may wait on a slow reader.
    pub write_within: Duration,
    /// One line per request on stderr.
    pub access_log: bool,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            workers: 4,
            queue: 64,
            limits: Limits::default(),
            write_within: Duration::from_secs(10),
            access_log: false,
        }
    }
}

/// What a stopped server did.
#[derive(Debug, Clone, Copy, Default)]
pub struct Served {
    /// Connections answered by a worker.
    pub answered: u64,
    /// Connections answered 429.
    pub busy: u64,
}

/// Whether an address is on this machine only.
pub fn is_loopback(addr: &SocketAddr) -> bool {
    addr.ip().is_loopback()
}

/// Serves `service` on `listener` until SIGTERM or SIGINT.
pub fn serve(service: &Arc<Service>, listener: &TcpListener, config: &Config) -> Result<Served> {
    let local = listener.local_addr().map_err(|e| Error::Setup(format!("the listening socket: {e}")))?;
    let stop = Arc::new(AtomicBool::new(false));
    watch_signals(stop.clone(), local)?;
    let (tx, rx) = sync_channel::<(TcpStream, Instant)>(config.queue.max(1));
    let rx = Arc::new(Mutex::new(rx));
    let answered = Arc::new(AtomicU64::new(0));
    let mut workers = Vec::new();
    for i in 0..config.workers.max(1) {
        let (rx, service, answered, config) = (rx.clone(), service.clone(), answered.clone(), config.clone());
        let worker = std::thread::Builder::new()
            .name(format!("sstg-serve-{i}"))
            .spawn(move || work(&rx, &service, &answered, &config))
            .map_err(|e| Error::Setup(format!("starting a worker thread: {e}")))?;
        workers.push(worker);
    }
    let mut busy = 0u64;
    for conn in listener.incoming() {
        if stop.load(Ordering::SeqCst) {
            break;
        }
        let Ok(stream) = conn else {
            // Out of file descriptors, or a connection reset before it was accepted: wait a moment, not a spin.
            std::thread::sleep(Duration::from_millis(10));
            continue;
        };
        match tx.try_send((stream, Instant::now())) {
            Ok(()) => {}
            Err(TrySendError::Full((stream, _))) => {
                busy += 1;
                service.metrics.busy();
                turn_away(stream);
            }
            Err(TrySendError::Disconnected(_)) => break,
        }
    }
    drop(tx);
    for w in workers {
        let _ = w.join();
    }
    Ok(Served { answered: answered.load(Ordering::SeqCst), busy })
}

/// A connection the queue has no room for: 429, after taking what the client already sent (closing on unread bytes
/// would reset the connection before the client reads the answer).
fn turn_away(mut stream: TcpStream) {
    let _ = stream.set_nonblocking(true);
    let mut sink = [0u8; 16 * 1024];
    for _ in 0..8 {
        match stream.read(&mut sink) {
            Ok(n) if n > 0 => {}
            _ => break,
        }
    }
    let _ = stream.set_nonblocking(false);
    let _ = stream.set_write_timeout(Some(Duration::from_secs(1)));
    let r = Response::error(429, "the server is busy: every worker is answering and the queue is full")
        .with("Retry-After", "1".into());
    let _ = http::write_response(&mut stream, &r);
    let _ = stream.shutdown(std::net::Shutdown::Write);
}

fn work(rx: &Mutex<Receiver<(TcpStream, Instant)>>, service: &Service, answered: &AtomicU64, config: &Config) {
    loop {
        let next = match rx.lock() {
            Ok(r) => r.recv(),
            Err(_) => return,
        };
        let Ok((mut stream, accepted)) = next else { return };
        answer(&mut stream, accepted, service, config);
        answered.fetch_add(1, Ordering::Relaxed);
    }
}

fn answer(stream: &mut TcpStream, accepted: Instant, service: &Service, config: &Config) {
    let _ = stream.set_nodelay(true);
    let _ = stream.set_write_timeout(Some(config.write_within));
    let started = Instant::now();
    let mut unread = false;
    let (route, method, path, response) = match http::read_request(stream, &config.limits) {
        Ok(req) => {
            // A panic in a handler is a bug; it answers 500 and the worker goes on.
            let handled = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| service.handle(&req)));
            let (route, response) = handled.unwrap_or_else(|_| {
                (
                    "panic",
                    Response::error(500, "internal error (a bug in sstg, please report it); nothing was recorded"),
                )
            });
            (route, req.method, req.path, response)
        }
        Err(ReadError::Closed) => return,
        Err(ReadError::Bad(status, message)) => {
            unread = true;
            ("bad request", String::new(), String::new(), Response::error(status, &message))
        }
    };
    let _ = http::write_response(stream, &response);
    let _ = stream.flush();
    let _ = stream.shutdown(std::net::Shutdown::Write);
    if unread {
        // A request refused part way (too large, too slow): take what the client still sends for a moment, so
        // closing does not reset the connection before it reads the answer.
        let _ = stream.set_read_timeout(Some(Duration::from_millis(200)));
        let mut sink = [0u8; 16 * 1024];
        let until = Instant::now() + Duration::from_secs(1);
        while Instant::now() < until && matches!(stream.read(&mut sink), Ok(n) if n > 0) {}
    }
    let took = started.elapsed();
    service.metrics.response(route, response.status, took);
    if config.access_log || response.status >= 500 {
        eprintln!(
            "{method} {} {} {:.1} ms (queued {:.1} ms){}",
            if path.is_empty() { "-" } else { &path },
            response.status,
            took.as_secs_f64() * 1e3,
            (started - accepted).as_secs_f64() * 1e3,
            if response.status >= 500 {
                format!(": {}", String::from_utf8_lossy(&response.body).trim())
            } else {
                String::new()
            }
        );
    }
}

/// SIGTERM and SIGINT set `stop`, then wake the accept loop with a connection of its own.
fn watch_signals(stop: Arc<AtomicBool>, local: SocketAddr) -> Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_io()
        .build()
        .map_err(|e| Error::Setup(format!("the signal watcher: {e}")))?;
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<std::result::Result<(), String>>();
    std::thread::Builder::new()
        .name("sstg-serve-signals".into())
        .spawn(move || {
            runtime.block_on(async move {
                use tokio::signal::unix::{SignalKind, signal};
                let (term, int) = (signal(SignalKind::terminate()), signal(SignalKind::interrupt()));
                let (mut term, mut int) = match (term, int) {
                    (Ok(t), Ok(i)) => (t, i),
                    (Err(e), _) | (_, Err(e)) => {
                        let _ = ready_tx.send(Err(e.to_string()));
                        return;
                    }
                };
                let _ = ready_tx.send(Ok(()));
                tokio::select! {
                    _ = term.recv() => {}
                    _ = int.recv() => {}
                }
            });
            stop.store(true, Ordering::SeqCst);
            let wake = if local.ip().is_unspecified() {
                SocketAddr::new(std::net::Ipv4Addr::LOCALHOST.into(), local.port())
            } else {
                local
            };
            let _ = TcpStream::connect_timeout(&wake, Duration::from_secs(1));
        })
        .map_err(|e| Error::Setup(format!("starting the signal watcher: {e}")))?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(Error::Setup(format!("listening for SIGTERM: {e}"))),
        Err(_) => Err(Error::Setup("the signal watcher stopped".into())),
    }
}
