//! `example`: the demo's example request, answered from the run as a user would with `sstg nav`: the first
//! episode's words ("find the sofa") from its start, planned on the fusion-aware map, written as a Nav2 bag with
//! its picture (`RUN/example/nav_bag`, `request.png` and `.svg`).

use nalgebra::Point3;
use sstg_stage_api::{Ctx, Input, Kind, NoParams, Port, Report, Stage, paths};
use sstg_stages::execute;
use sstg_stages::navspace::NavSpace;
use sstg_stages::plan::Map;
use sstg_stages::request::{self, Request, Synonyms};
use sstg_tables::episodes::EpisodeRow;
use sstg_tables::io::read_table;
use sstg_tables::variants::Representation;

use crate::error::{Error, Result};

/// The bag inside the output directory.
pub const BAG: &str = "nav_bag";
/// The picture inside the output directory (`.png` and `.svg`).
pub const PICTURE: &str = "request";

/// The report's figure that names the request answered.
pub const REQUEST: &str = "request";

/// Answers the first episode's request from the run being assembled.
pub struct Example;

impl Stage for Example {
    type Params = NoParams;
    type Error = Error;
    const NAME: &'static str = "example";
    const VERSION: u32 = 1;
    const ABOUT: &'static str =
        "The demo's example request: the first episode's words answered from the run, as a Nav2 bag and a picture";
    const OUTPUTS: &'static [Port] = &[Port::Path(paths::EXAMPLE)];
    /// The request is planned over the navigable space.
    const NAV: bool = true;
    const KIND: Kind = Kind::Pipeline;

    fn inputs(_: &NoParams) -> Result<Vec<Input>> {
        // The run directory and every part of every table it shows, as for the figures: the example is answered
        // again exactly when a table it could be answered from changed.
        Ok(vec![Input::path(paths::RUN), Input::family("*#*")])
    }

    fn run(_: &NoParams, ctx: &Ctx<'_>) -> Result<Report> {
        let run = ctx.path(paths::RUN)?;
        let out = ctx.output(paths::EXAMPLE);
        let mut r = Report::default();
        let episodes: Vec<EpisodeRow> = read_table(run, None)?;
        let Some(e) = episodes.first() else {
            r.notes.push("no episode to make an example request from".into());
            r.summary = "example: none (no episode)".into();
            return Ok(r);
        };
        ctx.progress.message("answering the example request");
        let text = format!("find the {}", e.category.replace('_', " "));
        let what = format!("\"{text}\" in {} (episode {})", e.scene_id, e.episode_key);
        let map = Map::read(run, &e.scene_id)?;
        let space = ctx.nav::<NavSpace>()?;
        let representation = Representation::FusionAware;
        let synonyms = Synonyms::builtin();
        let request = Request {
            scene: &e.scene_id,
            start: (Point3::new(e.start_x_m, e.start_y_m, e.start_z_m), e.start_yaw_rad),
            text: &text,
            representation,
            k: 3,
            separation_m: 2.0,
            synonyms: &synonyms,
        };
        // A request the map cannot answer is the map's finding, not a failure of the run.
        let answer = match request::answer(&map, space, &request) {
            Ok(a) => a,
            Err(sstg_stages::Error::BadInput(why)) => {
                r.notes.push(format!("the example request {what} has no answer: {why}"));
                r.summary = "example: no answer".into();
                return Ok(r);
            }
            Err(e) => return Err(e.into()),
        };
        std::fs::create_dir_all(&out).map_err(sstg_core::fsx::io("creating", &out))?;
        let picture = crate::maps::request(&answer.mesh, &answer.episode, representation.as_str(), 40.0);
        picture.save(&out.join(PICTURE))?;
        let bag = execute::write_bag_on(
            &out.join(BAG),
            std::slice::from_ref(&answer.episode),
            Some(&answer.mesh),
            &execute::Params::default(),
        )?;
        r.figure(REQUEST, what.clone());
        r.figure("visits", answer.visits.len());
        r.figure("goals", bag.goals);
        r.figure("messages", bag.messages);
        r.summary = format!("example: {what}, {} visits", answer.visits.len());
        Ok(r)
    }
}
