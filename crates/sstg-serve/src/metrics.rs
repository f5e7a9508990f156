//! Counters and latency histograms, written in Prometheus's text format at `/metrics`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::Mutex;
use std::time::Duration;

/// Upper bounds of the latency buckets, seconds.
const BUCKETS: [f64; 14] = [0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0];

#[derive(Debug, Default)]
struct Histogram {
    counts: [u64; BUCKETS.len()],
    sum: f64,
    count: u64,
}

#[derive(Debug, Default)]
struct Inner {
    /// (route, status) → responses.
    responses: BTreeMap<(&'static str, u16), u64>,
    latency: BTreeMap<&'static str, Histogram>,
    verifier_calls: BTreeMap<(String, &'static str), u64>,
    busy: u64,
}

/// The service's counters.
#[derive(Debug, Default)]
pub struct Metrics {
    inner: Mutex<Inner>,
}

impl Metrics {
    /// One response on `route` (a route pattern such as `POST /v1/requests`, never a raw path).
    pub fn response(&self, route: &'static str, status: u16, took: Duration) {
        let Ok(mut m) = self.inner.lock() else { return };
        *m.responses.entry((route, status)).or_default() += 1;
        let h = m.latency.entry(route).or_default();
        let s = took.as_secs_f64();
        for (i, b) in BUCKETS.iter().enumerate() {
            if s <= *b {
                h.counts[i] += 1;
            }
        }
        h.sum += s;
        h.count += 1;
    }

    /// A connection turned away because the queue was full.
    pub fn busy(&self) {
        if let Ok(mut m) = self.inner.lock() {
            m.busy += 1;
        }
    }

    /// One call to a verifier backend, `ok` or `error`.
    pub fn verifier_call(&self, backend: &str, outcome: &'static str) {
        if let Ok(mut m) = self.inner.lock() {
            *m.verifier_calls.entry((backend.to_owned(), outcome)).or_default() += 1;
        }
    }

    /// The text format, with the gauges given.
    pub fn render(&self, gauges: &[(&str, &str, f64)]) -> String {
        let Ok(m) = self.inner.lock() else { return String::new() };
        let mut out = String::new();
        out.push_str("# HELP sstg_http_responses_total Responses by route and status.\n");
        out.push_str("# TYPE sstg_http_responses_total counter\n");
        for ((route, status), n) in &m.responses {
            let _ = writeln!(out, "sstg_http_responses_total{{route=\"{route}\",status=\"{status}\"}} {n}");
        }
        out.push_str("# HELP sstg_http_request_seconds Time from a request's first byte read to its response.\n");
        out.push_str("# TYPE sstg_http_request_seconds histogram\n");
        for (route, h) in &m.latency {
            for (b, n) in BUCKETS.iter().zip(h.counts) {
                let _ = writeln!(out, "sstg_http_request_seconds_bucket{{route=\"{route}\",le=\"{b}\"}} {n}");
            }
            let _ = writeln!(out, "sstg_http_request_seconds_bucket{{route=\"{route}\",le=\"+Inf\"}} {}", h.count);
            let _ = writeln!(out, "sstg_http_request_seconds_sum{{route=\"{route}\"}} {}", h.sum);
            let _ = writeln!(out, "sstg_http_request_seconds_count{{route=\"{route}\"}} {}", h.count);
        }
        out.push_str("# HELP sstg_verifier_calls_total Calls to the verifier backend by outcome.\n");
        out.push_str("# TYPE sstg_verifier_calls_total counter\n");
        for ((backend, outcome), n) in &m.verifier_calls {
            let _ = writeln!(out, "sstg_verifier_calls_total{{backend=\"{backend}\",outcome=\"{outcome}\"}} {n}");
        }
        out.push_str("# HELP sstg_busy_total Connections answered 429 because the queue was full.\n");
        out.push_str("# TYPE sstg_busy_total counter\n");
        let _ = writeln!(out, "sstg_busy_total {}", m.busy);
        for (name, help, value) in gauges {
            let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} gauge\n{name} {value}");
        }
        out
    }
}
