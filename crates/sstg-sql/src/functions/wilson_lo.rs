//! `wilson_lo(successes, n)`: the lower bound of the 95 % Wilson score interval (z = 1.96).
//!
//! ```sql
//! SELECT round(wilson_lo(926, 1000), 3);   -- 0.908 (Table S5)
//! SELECT variant, wilson_lo(sum(CAST(success AS BIGINT)), count(*)) FROM outcomes GROUP BY variant;
//! ```

use std::sync::LazyLock;

use datafusion::logical_expr::{Documentation, ScalarUDF};

use super::counts::CountsFunction;

static DOC: LazyLock<Documentation> = LazyLock::new(|| {
    Documentation::builder(
        super::DOC_SECTION,
        "Lower bound of the 95 % Wilson score interval (z = 1.96), clipped at 0.",
        "wilson_lo(successes, n)",
    )
    .with_argument("successes", "Number of successes, 0 ≤ successes ≤ n.")
    .with_argument("n", "Number of trials, n ≥ 1; n = 0 is an error.")
    .with_sql_example("SELECT round(wilson_lo(926, 1000), 3); -- 0.908")
    .build()
});

/// The `wilson_lo` function.
pub fn udf() -> ScalarUDF {
    ScalarUDF::new_from_impl(CountsFunction::new("wilson_lo", &DOC, |s, n| {
        sstg_core::stats::wilson(s, n).map(|ci| ci.lo).map_err(|e| e.to_string())
    }))
}
