//! # sstg-eval
//!
//! The evaluator lane: the only code that reads goals (a world's `content/` files and the `goals` table). It
//! turns a world's content into `episodes` (what a planner may know) and `goals` ([`episodes`]), scores every
//! planned variant per episode and per k ([`evaluate`], REFERENCE.md §6.4, §7, §8) and runs the paper's
//! evaluator-side studies ([`studies`], §1.4, §9). Measures: DTG as the geodesic to the nearest goal viewpoint,
//! success at ≤ 1.0 m (the paper's protocol) or < 0.1 m (habitat-lab's, a labelled alternative), SPL =
//! S·ℓ/max(ℓ, p) ([`metrics`]).
//!
//! Nothing in the mapping or planning lane may depend on this crate (`tests/check_dependencies.py`).

pub mod changes;
pub mod costs;
pub mod dtg_store;
pub mod episodes;
mod error;
pub mod evaluate;
pub mod metrics;
pub mod pyrandom;
pub mod studies;

pub use error::{Error, Result};
