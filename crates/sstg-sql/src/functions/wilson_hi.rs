//! `wilson_hi(successes, n)`: the upper bound of the 95 % Wilson score interval (z = 1.96).
//!
//! ```sql
//! SELECT round(wilson_hi(926, 1000), 3);   -- 0.941 (Table S5)
//! ```

use std::sync::LazyLock;

use datafusion::logical_expr::{Documentation, ScalarUDF};

use super::counts::CountsFunction;

static DOC: LazyLock<Documentation> = LazyLock::new(|| {
    Documentation::builder(
        super::DOC_SECTION,
        "Upper bound of the 95 % Wilson score interval (z = 1.96), clipped at 1.",
        "wilson_hi(successes, n)",
    )
    .with_argument("successes", "Number of successes, 0 ≤ successes ≤ n.")
    .with_argument("n", "Number of trials, n ≥ 1; n = 0 is an error.")
    .with_sql_example("SELECT round(wilson_hi(926, 1000), 3); -- 0.941")
    .build()
});

/// The `wilson_hi` function.
pub fn udf() -> ScalarUDF {
    ScalarUDF::new_from_impl(CountsFunction::new("wilson_hi", &DOC, |s, n| {
        sstg_core::stats::wilson(s, n).map(|ci| ci.hi).map_err(|e| e.to_string())
    }))
}
