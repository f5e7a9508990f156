//! The paper's statistics as SQL functions, one file each.
//!
//! | function | kind | what |
//! |---|---|---|
//! | [`wilson_lo`]`(successes, n)` | scalar | lower bound of the 95 % Wilson interval |
//! | [`wilson_hi`]`(successes, n)` | scalar | upper bound of the 95 % Wilson interval |
//! | [`mcnemar_p`]`(gains, losses)` | scalar | exact two-sided McNemar p-value |
//! | [`bootstrap_lo`]`(x, seed, n_boot [, order_key])` | aggregate | 2.5 % percentile bootstrap bound of the mean |
//! | [`bootstrap_hi`]`(x, seed, n_boot [, order_key])` | aggregate | 97.5 % bound |
//! | [`paired_bootstrap_lo`]`(a, b, seed, n_boot [, order_key])` | aggregate | 2.5 % bound of mean(b − a), rows resampled as pairs |
//! | [`paired_bootstrap_hi`]`(a, b, seed, n_boot [, order_key])` | aggregate | 97.5 % bound |
//!
//! All of them call `sstg-core::stats`, so an ad-hoc query gets exactly the intervals of the paper tables.
//! Bad input (n = 0, negative counts, successes > n, a non-constant seed) is an error naming the function
//! and the row; NULL inputs give NULL (scalars) or are skipped (aggregates, as `avg` does).

mod args;
mod bootstrap;
pub use bootstrap::keep_intervals_in;
pub mod bootstrap_hi;
pub mod bootstrap_lo;
mod counts;
pub mod mcnemar_p;
pub mod paired_bootstrap_hi;
pub mod paired_bootstrap_lo;
pub mod wilson_hi;
pub mod wilson_lo;

use datafusion::logical_expr::{AggregateUDF, ScalarUDF};
use datafusion::prelude::SessionContext;

/// The documentation section all `sstg` functions are listed under.
pub const DOC_SECTION: datafusion::logical_expr::DocSection =
    datafusion::logical_expr::DocSection { include: true, label: "sstg statistics", description: None };

/// Every scalar function.
pub fn scalar_functions() -> Vec<ScalarUDF> {
    vec![wilson_lo::udf(), wilson_hi::udf(), mcnemar_p::udf()]
}

/// Every aggregate function.
pub fn aggregate_functions() -> Vec<AggregateUDF> {
    vec![bootstrap_lo::udaf(), bootstrap_hi::udaf(), paired_bootstrap_lo::udaf(), paired_bootstrap_hi::udaf()]
}

/// Registers every function in `ctx`.
pub fn register_all(ctx: &SessionContext) {
    for f in scalar_functions() {
        ctx.register_udf(f);
    }
    for f in aggregate_functions() {
        ctx.register_udaf(f);
    }
}
