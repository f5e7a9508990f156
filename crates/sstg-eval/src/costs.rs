//! `costs`: what each map of a maintenance study cost, in views and detector requests.

use serde::{Deserialize, Serialize};
use sstg_stage_api::{Ctx, Input, Kind, Port, Report, Stage};

use crate::error::{Error, Result};

/// `costs`' parameters: the lanes of a maintenance study, in row order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CostsParams {
    /// Each lane: its name, its re-survey fraction, and whether its first survey is the one already paid for.
    pub lanes: Vec<CostLane>,
}

/// One lane of [`CostsParams`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CostLane {
    /// Lane name.
    pub lane: String,
    /// Re-survey fraction (none for the stale map).
    pub resurvey: Option<f64>,
    /// Whether the lane's first survey is the first survey of the study (paid for already).
    pub reuses_first: bool,
}

impl CostLane {
    /// The input holding the lane's table `table` (`views@stale`).
    pub fn input(&self, table: &str) -> String {
        format!("{table}@{}", self.lane)
    }
}

/// What each map of a maintenance study cost: views and detector requests, in all and beyond the first survey.
pub struct Costs;

impl Stage for Costs {
    type Params = CostsParams;
    type Error = Error;
    const NAME: &'static str = "costs";
    /// 2: each lane's views and responses are a declared family (`views@*`, `responses@*`; the same bytes).
    const VERSION: u32 = 2;
    const ABOUT: &'static str = "A maintenance study's maps → map_costs (views and detector requests each cost)";
    const OUTPUTS: &'static [Port] = &[Port::table::<sstg_tables::map_costs::MapCostRow>()];
    const NAV: bool = false;
    const KIND: Kind = Kind::Pipeline;

    fn inputs(_: &CostsParams) -> Result<Vec<Input>> {
        // Each lane's views and responses: `views@<lane>`, `responses@<lane>` (the maintenance DAG names them).
        Ok(vec![Input::family("views@*"), Input::family("responses@*")])
    }

    fn run(p: &CostsParams, ctx: &Ctx<'_>) -> Result<Report> {
        use sstg_tables::responses::ResponseRow;
        use sstg_tables::views::ViewRow;
        let mut rows = Vec::new();
        for (i, l) in p.lanes.iter().enumerate() {
            let views: Vec<ViewRow> =
                sstg_tables::io::read_table(ctx.path(&l.input("views"))?, None).map_err(sstg_stages::Error::from)?;
            let responses: Vec<ResponseRow> = sstg_tables::io::read_table(ctx.path(&l.input("responses"))?, None)
                .map_err(sstg_stages::Error::from)?;
            let epoch_of: std::collections::HashMap<(&str, u32), u32> =
                views.iter().map(|v| ((v.scene_id.as_str(), v.node_id), v.epoch)).collect();
            let new =
                |scene: &str, node: u32| !l.reuses_first || epoch_of.get(&(scene, node)).copied().unwrap_or(1) > 1;
            let count = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
            rows.push(sstg_tables::map_costs::MapCostRow {
                position: i as u32,
                lane: l.lane.clone(),
                resurvey: l.resurvey,
                surveys: views.iter().map(|v| v.epoch).max().unwrap_or(0),
                views: count(views.len()),
                requests: count(responses.len()),
                views_new: count(views.iter().filter(|v| new(&v.scene_id, v.node_id)).count()),
                requests_new: count(responses.iter().filter(|r| new(&r.scene_id, r.node_id)).count()),
            });
        }
        let mut r = Report::default();
        ctx.put(&mut r, &rows)?;
        r.summary = format!("costs: {} maps", rows.len());
        Ok(r)
    }
}
