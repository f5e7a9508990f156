//! `mcnemar_p(gains, losses)`: the exact two-sided McNemar p-value of a paired comparison.
//!
//! Gains are episodes where variant a fails and b succeeds; losses the reverse.
//!
//! ```sql
//! SELECT mcnemar_p(93, 8);    -- 1.7405890e-19 (Table S7)
//! SELECT round(mcnemar_p(28, 22), 3);   -- 0.48
//! ```

use std::sync::LazyLock;

use datafusion::logical_expr::{Documentation, ScalarUDF};

use super::counts::CountsFunction;

static DOC: LazyLock<Documentation> = LazyLock::new(|| {
    Documentation::builder(
        super::DOC_SECTION,
        "Exact two-sided McNemar p-value: min(1, 2·Σ_{i≤min(g,l)} C(g+l, i)/2^(g+l)); 1 with no discordant pairs.",
        "mcnemar_p(gains, losses)",
    )
    .with_argument("gains", "Discordant pairs where the first variant fails and the second succeeds.")
    .with_argument("losses", "Discordant pairs where the first variant succeeds and the second fails.")
    .with_sql_example("SELECT mcnemar_p(93, 8); -- 1.740589e-19")
    .build()
});

/// The `mcnemar_p` function.
pub fn udf() -> ScalarUDF {
    ScalarUDF::new_from_impl(CountsFunction::new("mcnemar_p", &DOC, sstg_core::stats::mcnemar_checked))
}
