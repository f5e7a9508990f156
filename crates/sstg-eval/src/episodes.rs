//! **episodes** → `episodes`, `goals`: a world's ObjectNav content (`content/<scene>.json.gz`, Habitat's
//! format) as tables. `episodes` holds what a planner may know (start pose, category, optimal length);
//! `goals` holds the objects and their viewpoints, which only this crate reads.

use std::path::Path;

use sstg_core::ids::episode_key;
use sstg_episodes::content::read_content;
use sstg_tables::episodes::EpisodeRow;
use sstg_tables::goals::GoalRow;
use sstg_world::world::World;

use crate::error::{Error, Result};
use sstg_stage_api::{Ctx, Input, Port, Report, Stage, paths};

/// Stage name.
pub const NAME: &str = <Episodes as Stage>::NAME;

/// The stage.
pub struct Episodes;

pub use sstg_stage_api::NoParams;

impl Stage for Episodes {
    type Params = NoParams;
    type Error = Error;
    const NAME: &'static str = "episodes";
    const VERSION: u32 = 1;
    const ABOUT: &'static str = "Evaluator lane: a world's ObjectNav content → episodes (start, category, ℓ) and goals";
    const OUTPUTS: &'static [Port] = &[Port::table::<EpisodeRow>(), Port::table::<GoalRow>()];
    const NAV: bool = false;
    const EVALUATOR: bool = true;

    fn inputs(_: &NoParams) -> Result<Vec<Input>> {
        Ok(vec![Input::path(paths::WORLD)])
    }

    fn run(_: &NoParams, ctx: &Ctx<'_>) -> Result<Report> {
        let o = from_world(ctx.path(paths::WORLD)?)?;
        let mut r = Report::default();
        ctx.put(&mut r, &o.episodes)?;
        ctx.put(&mut r, &o.goals)?;
        r.summary = format!("episodes: {} episodes, {} goal viewpoint rows", o.episodes.len(), o.goals.len());
        Ok(r)
    }
}

/// Both tables.
#[derive(Debug, Clone, Default)]
pub struct Output {
    /// `episodes`.
    pub episodes: Vec<EpisodeRow>,
    /// `goals`.
    pub goals: Vec<GoalRow>,
}

/// Reads every scene's content of the world in `dir`.
pub fn from_world(dir: &Path) -> Result<Output> {
    let world = World::open(dir)?;
    let mut out = Output::default();
    for scene in &world.manifest.scenes {
        let content = read_content(&world.dir.join("content").join(format!("{scene}.json.gz")))?;
        for e in &content.episodes {
            out.episodes.push(EpisodeRow {
                scene_id: scene.clone(),
                episode_key: episode_key(scene, &e.category, &e.episode_id),
                episode_id: e.episode_id.clone(),
                category: e.category.clone(),
                start_x_m: e.start.x,
                start_y_m: e.start.y,
                start_z_m: e.start.z,
                start_yaw_rad: e.start_yaw_rad,
                optimal_m: e.geodesic_m,
            });
        }
        for (category, goals) in &content.goals {
            for g in goals {
                let base = GoalRow {
                    scene_id: scene.clone(),
                    category: category.clone(),
                    object_id: i64::from(g.object_id),
                    object_x_m: g.position.x,
                    object_y_m: g.position.y,
                    object_z_m: g.position.z,
                    viewpoint_index: None,
                    viewpoint_x_m: None,
                    viewpoint_y_m: None,
                    viewpoint_z_m: None,
                    viewpoint_yaw_rad: None,
                    iou: None,
                };
                if g.view_points.is_empty() {
                    out.goals.push(base);
                    continue;
                }
                for (i, v) in g.view_points.iter().enumerate() {
                    out.goals.push(GoalRow {
                        viewpoint_index: Some(i as u32),
                        viewpoint_x_m: Some(v.position.x),
                        viewpoint_y_m: Some(v.position.y),
                        viewpoint_z_m: Some(v.position.z),
                        viewpoint_yaw_rad: Some(v.yaw_rad),
                        iou: Some(v.iou),
                        ..base.clone()
                    });
                }
            }
        }
    }
    Ok(out)
}
