//! The registry: every stage a pipeline or a command can run, in pipeline order. Each is defined once, beside
//! its method, as an `impl Stage` (`sstg-stage-api`): the world, survey and rearrange stages in `sstg-world`,
//! the mapping and planning stages and `gather` in `sstg-stages`, the evaluator's stages and `costs` in
//! `sstg-eval`, the paper tables in `sstg-sql`, the figures and the example request in `sstg-figures`. This crate
//! implements none; it resolves, keys, caches and runs them.
//!
//! Adding a stage: write its module with an `impl Stage`, and add one line to [`STAGES`].

use sstg_stage_api::{AnyStage, Kind, entry};

pub use sstg_episodes::rearrange::Rearrange;
pub use sstg_episodes::world::GenerateWorld as World;
pub use sstg_eval::costs::{CostLane, Costs, CostsParams};
pub use sstg_figures::example::Example;
pub use sstg_figures::stage::Figures;
pub use sstg_sql::tables_stage::{INTERVALS_DIR, QUERIES_DIR, Tables, TablesParams};
pub use sstg_stage_api::NoParams;
pub use sstg_stage_api::to_json;
pub use sstg_stages::gather::{EARLIER, Gather};
pub use sstg_world::survey::Survey;

use crate::error::{Error, Result};

/// Every stage, in pipeline order. Adding a stage is one line here.
pub static STAGES: &[&dyn AnyStage] = &[
    &entry::<World>(),
    &entry::<Survey>(),
    &entry::<sstg_stages::topology::Topology>(),
    &entry::<sstg_stages::ingest::Ingest>(),
    &entry::<sstg_stages::detect::Detect>(),
    &entry::<sstg_stages::ground::Ground>(),
    &entry::<sstg_stages::fuse::Fuse>(),
    &entry::<sstg_eval::episodes::Episodes>(),
    &entry::<sstg_stages::plan::Plan>(),
    &entry::<sstg_stages::verify::Verify>(),
    &entry::<sstg_eval::evaluate::Evaluate>(),
    &entry::<sstg_eval::studies::Studies>(),
    &entry::<Rearrange>(),
    &entry::<Gather>(),
    &entry::<sstg_eval::changes::Changes>(),
    &entry::<Costs>(),
    &entry::<Tables>(),
    &entry::<Figures>(),
    &entry::<Example>(),
];

/// The stage `name`.
///
/// # Errors
/// [`Error::Internal`] for a name no stage has (the DAG only names registered stages).
pub fn get(name: &str) -> Result<&'static dyn AnyStage> {
    STAGES.iter().copied().find(|s| s.name() == name).ok_or_else(|| Error::Internal(format!("no stage {name:?}")))
}

/// The stages a person runs alone with `sstg stage NAME` (their [`Kind`] is `Stage`); the others have a command
/// of their own (`sstg world generate`, `sstg tables`) or only make sense in a pipeline (`gather`, `costs`).
pub fn standalone() -> impl Iterator<Item = &'static dyn AnyStage> {
    STAGES.iter().copied().filter(|s| s.kind() == Kind::Stage)
}
