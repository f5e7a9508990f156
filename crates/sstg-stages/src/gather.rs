//! `gather`: several surveys of each scene as one captures directory, for a map-maintenance study's updated maps.

use std::collections::BTreeMap;

use sstg_stage_api::{Ctx, Input, Kind, NoParams, Port, Report, Stage, paths};

use crate::error::{Error, Result};

/// The input of [`Gather`] that holds the earlier surveys.
pub const EARLIER: &str = "earlier_captures";

/// Several surveys of each scene as one captures directory: `captures/<scene>/survey-NN/`, the earlier
/// surveys' recordings first, then the new one (files hard-linked, not copied, where the file system allows).
pub struct Gather;

impl Stage for Gather {
    type Params = NoParams;
    type Error = Error;
    const NAME: &'static str = "gather";
    const VERSION: u32 = 1;
    const ABOUT: &'static str = "Earlier surveys + a new one → one captures directory, several surveys per scene";
    const OUTPUTS: &'static [Port] = &[Port::Path(paths::CAPTURES)];
    const NAV: bool = false;
    const KIND: Kind = Kind::Pipeline;

    fn inputs(_: &NoParams) -> Result<Vec<Input>> {
        Ok(vec![Input::path(EARLIER), Input::path(paths::CAPTURES)])
    }

    fn run(_: &NoParams, ctx: &Ctx<'_>) -> Result<Report> {
        let out = ctx.output(paths::CAPTURES);
        let mut surveys: BTreeMap<String, Vec<std::path::PathBuf>> = BTreeMap::new();
        for input in [EARLIER, paths::CAPTURES] {
            for (scene, recordings) in crate::capture_scenes(ctx.path(input)?)? {
                surveys.entry(scene).or_default().extend(recordings);
            }
        }
        let mut r = Report::default();
        let mut linked = 0;
        for (scene, recordings) in &surveys {
            for (i, from) in recordings.iter().enumerate() {
                let ext = if from.is_file() { ".mcap" } else { "" };
                let to = out.join(scene).join(format!("survey-{:02}{ext}", i + 1));
                linked += sstg_core::fsx::link_tree(from, &to).map_err(crate::error::io("linking", from))?;
            }
        }
        r.figure("scenes", surveys.len());
        r.figure("files", linked);
        r.summary =
            format!("gather: {} scenes, {} recordings", surveys.len(), surveys.values().map(Vec::len).sum::<usize>());
        Ok(r)
    }
}
