//! Statistics of the paper's tables, reproducing the authors' numbers to the printed digits.
//!
//! * [`wilson`]: the Wilson score interval, z = 1.96 (`experiments.py:wilson`).
//! * [`mcnemar_exact`]: the exact two-sided McNemar test (`tools/compare_variants.py`).
//! * [`bootstrap_mean_ci`] and [`paired_bootstrap_delta_ci`]: percentile bootstrap intervals drawn with
//!   NumPy's `default_rng(seed)` (PCG64 seeded through `SeedSequence`) exactly, so the same seed gives the
//!   same interval as the authors' Python.

mod bootstrap;
mod mcnemar;
pub mod numpy;
mod wilson;

pub use bootstrap::{BOOTSTRAP_LEVEL, bootstrap_mean_ci, paired_bootstrap_delta_ci};
pub use mcnemar::{MAX_MCNEMAR_PAIRS, mcnemar_checked, mcnemar_exact};
pub use wilson::{WILSON_Z, wilson};

/// A two-sided interval `[lo, hi]`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Interval {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl Interval {
    /// Whether `x` lies in `[lo, hi]`.
    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }
}
