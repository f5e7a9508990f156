//! # sstg-sql
//!
//! A DataFusion session over a run's tables, with the paper's statistics as SQL functions.
//!
//! * [`Session::open_run`] registers every `sstg` table found under a run directory as a hive-partitioned
//!   listing table (`scene_id` from the directory name), so `WHERE scene_id = '…'` prunes files.
//! * [`functions`] adds `wilson_lo`, `wilson_hi`, `mcnemar_p` and the bootstrap aggregates, each in its own
//!   file with its documentation and examples; they call `sstg-core` so SQL and Rust agree to the bit.
//!
//! This is the workspace's heavy leaf (DataFusion compiles for minutes): nothing but `sstg-pipeline` and
//! `sstg-cli` may depend on it. Its dependency rules are ARCHITECTURE.md's `dependency-rules` block (checked by `tests/check_dependencies.py`).
//!
//! ```
//! # tokio::runtime::Runtime::new()?.block_on(async {
//! let session = sstg_sql::Session::new();
//! let batches = session.sql("SELECT round(wilson_lo(926, 1000), 3) AS lo").await?;
//! let lo = batches[0].column(0).as_any().downcast_ref::<arrow::array::Float64Array>().unwrap().value(0);
//! assert_eq!(lo, 0.908); // Table S5
//! # Ok::<(), sstg_sql::Error>(())
//! # })?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod error;
pub mod functions;
pub mod paper_tables;
mod recursion;
mod session;
pub mod tables_stage;

pub use error::{Error, Result};
pub use recursion::MAX_RECURSIVE_ROWS;
pub use session::{DEFAULT_MEMORY_LIMIT, MAX_STATEMENT_BYTES, Session, TableSummary, next_batch};
