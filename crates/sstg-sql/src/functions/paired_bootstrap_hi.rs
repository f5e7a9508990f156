//! `paired_bootstrap_hi(a, b, seed, n_boot [, order_key])`: the 97.5 % bound of the paired bootstrap interval of mean(b − a): rows are resampled as pairs (tools/compare_variants.py; the paper uses seed 20260719).
//!
//! ```sql
//! SELECT round(paired_bootstrap_hi(a, b, 20260719, 10000, k), 3) FROM (VALUES (0.0, 0.1, 1), (0.2, 0.0, 2), (0.0, 0.3, 3), (0.5, 0.5, 4)) AS t(a, b, k); -- 0.225
//! ```

use std::sync::LazyLock;

use datafusion::logical_expr::{AggregateUDF, Documentation};

use super::bootstrap::{BootstrapAggregate, Bound};

static DOC: LazyLock<Documentation> = LazyLock::new(|| {
    Documentation::builder(super::DOC_SECTION, "The 97.5 % bound of the paired bootstrap interval of mean(b − a): rows are resampled as pairs (tools/compare_variants.py; the paper uses seed 20260719).", "paired_bootstrap_hi(a, b, seed, n_boot [, order_key])")
        .with_argument("a", "Per-row value of the first variant (e.g. SPL).")
        .with_argument("b", "Per-row value of the second variant, on the same row.")
        .with_argument("seed", "Seed of NumPy's default_rng (constant per group).")
        .with_argument("n_boot", "Number of resamples (the paper uses 10000; constant per group).")
        .with_argument("order_key", "Optional: the order rows are resampled in (e.g. episode_key); without it, values are sorted.")
        .with_sql_example("SELECT round(paired_bootstrap_hi(a, b, 20260719, 10000, k), 3) FROM (VALUES (0.0, 0.1, 1), (0.2, 0.0, 2), (0.0, 0.3, 3), (0.5, 0.5, 4)) AS t(a, b, k); -- 0.225")
        .build()
});

/// The `paired_bootstrap_hi` aggregate.
pub fn udaf() -> AggregateUDF {
    AggregateUDF::new_from_impl(BootstrapAggregate::new("paired_bootstrap_hi", Bound::Hi, true, &DOC))
}
