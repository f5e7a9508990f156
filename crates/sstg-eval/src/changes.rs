//! **changes** → `object_changes`: what a changed world (`sstg world rearrange`) moved, removed and added, from
//! its `content/changes/<scene>.json` (the evaluator lane: it names objects). A world never rearranged has none.

use sstg_tables::object_changes::{Change, ObjectChangeRow};
use sstg_world::world::World;

use crate::episodes::NoParams;
use crate::error::{Error, Result};
use sstg_stage_api::{Ctx, Input, Port, Report, Stage, paths};

/// The stage.
pub struct Changes;

impl Stage for Changes {
    type Params = NoParams;
    type Error = Error;
    const NAME: &'static str = "changes";
    const VERSION: u32 = 1;
    const ABOUT: &'static str =
        "Evaluator lane: a changed world's content/changes → object_changes (moved, removed, added)";
    const OUTPUTS: &'static [Port] = &[Port::table::<ObjectChangeRow>()];
    const NAV: bool = false;
    const EVALUATOR: bool = true;

    fn inputs(_: &NoParams) -> Result<Vec<Input>> {
        Ok(vec![Input::path(paths::WORLD)])
    }

    fn run(_: &NoParams, ctx: &Ctx<'_>) -> Result<Report> {
        let rows = from_world(&World::open(ctx.path(paths::WORLD)?)?)?;
        let mut r = Report::default();
        ctx.put(&mut r, &rows)?;
        let mut counts = std::collections::BTreeMap::new();
        for row in &rows {
            *counts.entry(row.change.as_str().to_owned()).or_insert(0) += 1;
        }
        r.count("object_changes", &counts);
        r.summary = format!("changes: {}", r.counts_line("object_changes"));
        Ok(r)
    }
}

/// Every scene's changes, in key order.
///
/// # Errors
/// When a changes file cannot be read or parsed.
pub fn from_world(world: &World) -> Result<Vec<ObjectChangeRow>> {
    let mut rows = Vec::new();
    for scene in &world.manifest.scenes {
        let Some(c) = sstg_episodes::rearrange::read_changes(world, scene)? else { continue };
        let row = |id: u32, category: &str, change: Change| ObjectChangeRow {
            scene_id: scene.clone(),
            object_id: id,
            category: category.to_owned(),
            change,
            from_x_m: None,
            from_y_m: None,
            to_x_m: None,
            to_y_m: None,
        };
        for (id, category, from, to) in &c.moved {
            rows.push(ObjectChangeRow {
                from_x_m: Some(from[0]),
                from_y_m: Some(from[1]),
                to_x_m: Some(to[0]),
                to_y_m: Some(to[1]),
                ..row(*id, category, Change::Moved)
            });
        }
        rows.extend(c.removed.iter().map(|(id, category)| row(*id, category, Change::Removed)));
        rows.extend(c.added.iter().map(|(id, category)| row(*id, category, Change::Added)));
    }
    rows.sort_by(|a, b| (&a.scene_id, a.object_id).cmp(&(&b.scene_id, b.object_id)));
    Ok(rows)
}
