//! # sstg-serve
//!
//! `sstg serve`: a run's map as a persistent service a robot's task layer talks to over HTTP/1.1 and JSON. It loads
//! the map once (every scene's nodes, detections, candidates, fused hypotheses and navmesh with its corner graph),
//! answers a request with the ranked STOP poses `sstg nav` prints, takes the robot's arrivals and answers with
//! accept or the next goal, planned from where the robot stands, and keeps every request, arrival and verdict in a
//! journal that survives `kill -9`.
//!
//! - [`api`]: the routes (`assets/openapi.json` describes them; `assets/index.html` is the page at `/`);
//! - [`server`]: the listener, the worker pool, the bounded queue and shutdown on SIGTERM;
//! - [`http`]: HTTP/1.1 requests within limits;
//! - [`state`] and [`journal`]: the interaction state and its append-only, checksummed journal;
//! - [`metrics`]: counters and latencies in Prometheus's format.

pub mod api;
mod error;
pub mod http;
pub mod journal;
pub mod metrics;
pub mod server;
pub mod state;
pub mod views;

pub use error::{Error, Result};
