//! `bootstrap_hi(x, seed, n_boot [, order_key])`: the 97.5 % bound of the percentile bootstrap interval of the mean, drawn exactly as NumPy's default_rng(seed).choice.
//!
//! ```sql
//! SELECT round(bootstrap_hi(x, 0, 10000, k), 2) FROM (VALUES (0.1, 1), (0.5, 2), (0.9, 3), (0.0, 4), (1.0, 5)) AS t(x, k); -- 0.86
//! ```

use std::sync::LazyLock;

use datafusion::logical_expr::{AggregateUDF, Documentation};

use super::bootstrap::{BootstrapAggregate, Bound};

static DOC: LazyLock<Documentation> = LazyLock::new(|| {
    Documentation::builder(super::DOC_SECTION, "The 97.5 % bound of the percentile bootstrap interval of the mean, drawn exactly as NumPy's default_rng(seed).choice.", "bootstrap_hi(x, seed, n_boot [, order_key])")
        .with_argument("x", "The values (NULLs are skipped).")
        .with_argument("seed", "Seed of NumPy's default_rng (constant per group).")
        .with_argument("n_boot", "Number of resamples (the paper uses 10000; constant per group).")
        .with_argument("order_key", "Optional: the order rows are resampled in (e.g. episode_key); without it, values are sorted.")
        .with_sql_example("SELECT round(bootstrap_hi(x, 0, 10000, k), 2) FROM (VALUES (0.1, 1), (0.5, 2), (0.9, 3), (0.0, 4), (1.0, 5)) AS t(x, k); -- 0.86")
        .build()
});

/// The `bootstrap_hi` aggregate.
pub fn udaf() -> AggregateUDF {
    AggregateUDF::new_from_impl(BootstrapAggregate::new("bootstrap_hi", Bound::Hi, false, &DOC))
}
