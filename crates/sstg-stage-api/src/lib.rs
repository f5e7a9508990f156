//! # sstg-stage-api
//!
//! The stage contract: what every stage of sstg declares and what it is given. A stage is a type implementing
//! [`Stage`] beside its method (the survey in `sstg-world`, fusion in `sstg-stages`, the evaluator's stages in
//! `sstg-eval`, the paper tables in `sstg-sql`): its name, a version bumped when its output changes, typed
//! parameters (the paper's values as defaults, unknown keys refused), the [`Input`]s it reads and the [`Port`]s it
//! writes, whether it needs the navigable space, and its [`Kind`]. It runs with a [`Ctx`] (where to write, where
//! each input is, the navigable space, progress) and returns a [`Report`].
//!
//! The runner (`sstg-pipeline`) keys, caches and runs stages through [`AnyStage`], the same description with its
//! parameters as JSON; it implements none. `sstg stage NAME` and every command that runs a method use the same
//! registry and the same context.
//!
//! It sits below every method crate and depends only on `sstg-tables` (the typed tables a context reads and
//! writes); ARCHITECTURE.md's dependency rules check it.
//!
//! ```
//! use sstg_stage_api::{Ctx, Input, Port, Quiet, Report, Stage};
//!
//! /// A stage that writes nothing and reports one figure.
//! struct Count;
//!
//! impl Stage for Count {
//!     type Params = ();
//!     type Error = sstg_stage_api::Error;
//!     const NAME: &'static str = "count";
//!     const VERSION: u32 = 1;
//!     const ABOUT: &'static str = "Counts nothing";
//!     const OUTPUTS: &'static [Port] = &[];
//!     const NAV: bool = false;
//!     fn inputs(_: &()) -> sstg_stage_api::Result<Vec<Input>> {
//!         Ok(Vec::new())
//!     }
//!     fn run(_: &(), _: &Ctx<'_>) -> sstg_stage_api::Result<Report> {
//!         let mut r = Report::default();
//!         r.figure("items", 0);
//!         Ok(r)
//!     }
//! }
//!
//! let dir = std::env::temp_dir();
//! let ctx = Ctx::new(&dir, &Quiet);
//! let stage: &dyn sstg_stage_api::AnyStage = &sstg_stage_api::entry::<Count>();
//! let report = stage.run(&stage.defaults(), &ctx).unwrap();
//! assert_eq!(report.figures["items"], 0);
//! ```

mod error;
pub mod params;
mod registry;
mod stage;

pub use error::{Error, Result, io};
pub use registry::{AnyStage, Entry, entry, to_json, typed};
pub use stage::{
    Ctx, INCOMPLETE, Input, Kind, NoParams, PHASES, Port, Progress, Quiet, Report, Stage, WARNING, bounded, paths,
};
