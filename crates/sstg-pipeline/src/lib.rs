//! `sstg-pipeline`: pipeline files, the stage DAG, the content-addressed stage cache, runs and their reports.
//!
//! A pipeline file (`pipelines/minival.toml`, `full.toml`, `paper.toml`) names the inputs (the embedded world,
//! or a recorded capture), every stage's parameters and the variants. [`run::run`] walks the stage DAG
//! ([`dag`]): a stage whose key (name, version, canonical parameters, digests of its inputs) is in the cache
//! ([`cache`]) is not run again, so changing `fuse.cluster_radius_m` re-runs only fusion and what reads it.
//! Verification answers are also kept per candidate (`sstg_stages::verify::answers`), so a re-fusion verifies only candidates
//! that moved. The run directory links the cache's tables and records every key in `run.lock`.
//!
//! It owns no method: the stages are `sstg-stages` (mapping, planning) and `sstg-eval` (the evaluator lane,
//! the only reader of goals). It is a leaf crate (it renders the paper tables through `sstg-sql`, so it builds
//! DataFusion); only `sstg-cli` depends on it.
//!
//! ```no_run
//! use sstg_pipeline::{run, spec::Pipeline};
//! let mut p = Pipeline::read("pipelines/minival.toml".as_ref())?;
//! p.set("fuse.cluster_radius_m=1.5")?;
//! let opts = run::Options {
//!     cache: "data/cache".into(),
//!     out: "data/runs/minival".into(),
//!     settings: vec!["fuse.cluster_radius_m=1.5".into()],
//!     progress: true,
//! };
//! for plan in run::explain(&p, &opts)? {
//!     println!("{} {} {}", plan.id, if plan.runs { "runs" } else { "cached" }, plan.why.join("; "));
//! }
//! let summary = run::run(&p, &opts)?;
//! println!("ran {:?} in {:.1} s", summary.ran(), summary.seconds);
//! # Ok::<(), sstg_pipeline::Error>(())
//! ```

pub mod cache;
pub mod dag;
pub mod error;
pub mod fuzz;
pub mod memory;
pub mod perception;
pub mod report;
pub mod run;
pub mod spec;
pub mod stages;

pub use error::{Error, Result};
