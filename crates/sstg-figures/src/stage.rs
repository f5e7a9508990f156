//! `figures`: the paper's figures of a run, drawn from its tables (PNG and SVG).

use sstg_stage_api::{Ctx, Input, Kind, NoParams, Port, Report, Stage, paths};
use sstg_stages::navspace::NavSpace;

use crate::error::{Error, Result};

/// Draws the figures of the run being assembled.
pub struct Figures;

impl Stage for Figures {
    type Params = NoParams;
    type Error = Error;
    const NAME: &'static str = "figures";
    // 2: the charts' queries are kept with the tables stage's (the same drawings); the maps drawn in parallel.
    // 3: PNGs packed with the PNG-tuned deflate (the same pixels, other bytes).
    const VERSION: u32 = 3;
    const ABOUT: &'static str =
        "The paper's figures of the run: semantic maps, results, per category, density, corruption";
    const OUTPUTS: &'static [Port] = &[Port::Path(paths::FIGURES)];
    /// The semantic maps are drawn over the navigable space.
    const NAV: bool = true;
    const KIND: Kind = Kind::Command("sstg figures");

    fn inputs(_: &NoParams) -> Result<Vec<Input>> {
        // The run directory, and every part of every table it shows (`<table>#<part>`): the figures are redrawn
        // exactly when a table they could be drawn from changed.
        Ok(vec![Input::path(paths::RUN), Input::family("*#*")])
    }

    fn run(_: &NoParams, ctx: &Ctx<'_>) -> Result<Report> {
        let run = ctx.path(paths::RUN)?;
        let out = ctx.output(paths::FIGURES);
        ctx.progress.message("drawing the figures");
        // A pipeline always gives the world's navigable space; `sstg figures` on a run that recorded none draws
        // the charts alone.
        let space = if ctx.nav.is_some() { Some(ctx.nav::<NavSpace>()?) } else { None };
        // The charts' queries and bootstrap intervals are kept where the tables stage keeps them, under the same
        // keys, so after it (or a run with the same tables) they are read back, not run.
        let drawn = sstg_sql::tables_stage::with_kept(ctx, |kept| crate::render_with(run, &out, space, kept))?;
        let mut r =
            Report { phases: drawn.phases.iter().map(|(k, s)| ((*k).to_owned(), *s)).collect(), ..Report::default() };
        if space.is_none() {
            r.notes.push("no navigable space recorded in the run (give --nav): semantic maps skipped".into());
        }
        r.figure("figures", drawn.written.len());
        if !drawn.problems.is_empty() {
            r.figure("layout_problems", drawn.problems.len());
            r.notes.extend(drawn.problems.iter().map(|p| format!("figure layout: {p}")));
        }
        r.summary = format!("figures: {}", drawn.written.join(", "));
        Ok(r)
    }
}
