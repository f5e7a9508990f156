//! The registry: every stage a pipeline or `sstg stage` can run, each defined once (its `impl Stage`), and the
//! three stages only a pipeline runs (`world`, `survey`, `tables`).
//!
//! Adding a stage: write its module with an `impl Stage`, and add one line to [`STAGES`].

use std::collections::BTreeMap;
use std::marker::PhantomData;
use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;
use sstg_stages::params;
use sstg_stages::stage::{Ctx, Input, Port, Report, Stage, paths};

use crate::error::{Error, Result, io};
use crate::spec::{RearrangeSection, SurveySection, WorldSection};

/// A stage with its parameters as JSON: what the pipeline's DAG and `sstg stage` hold.
pub trait AnyStage: Sync {
    /// [`Stage::NAME`].
    fn name(&self) -> &'static str;
    /// [`Stage::VERSION`].
    fn version(&self) -> u32;
    /// [`Stage::ABOUT`].
    fn about(&self) -> &'static str;
    /// [`Stage::OUTPUTS`].
    fn outputs(&self) -> &'static [Port];
    /// [`Stage::NAV`].
    fn nav(&self) -> bool;
    /// [`Stage::EVALUATOR`].
    fn evaluator(&self) -> bool;
    /// The default parameters.
    fn defaults(&self) -> Value;
    /// `base` (default: the defaults) with `settings` applied, checked against the typed parameters.
    ///
    /// # Errors
    /// An unknown key or a value of the wrong type, with the valid keys.
    fn configure(&self, base: Option<&Value>, settings: &[(String, String)]) -> Result<Value>;
    /// What it reads with `params`.
    ///
    /// # Errors
    /// When the parameters do not parse or name a backend that does not exist.
    fn inputs(&self, params: &Value) -> Result<Vec<Input>>;
    /// Runs it.
    ///
    /// # Errors
    /// The stage's error.
    fn run(&self, params: &Value, ctx: &Ctx<'_>) -> Result<Report>;
}

/// [`AnyStage`] of a typed [`Stage`].
struct Entry<S>(PhantomData<fn() -> S>);

fn typed<S: Stage>(params: &Value) -> Result<S::Params> {
    S::Params::deserialize(params).map_err(|e| Error::Spec(format!("{} parameters: {e}", S::NAME)))
}

/// A stage's parameters as JSON (what its cache key holds).
///
/// # Errors
/// [`Error::Internal`] when they do not serialise (a parameter struct sstg defines badly).
pub fn to_json<P: Serialize + serde::de::DeserializeOwned + PartialEq>(stage: &str, params: &P) -> Result<Value> {
    let v = serde_json::to_value(params)
        .map_err(|e| Error::Internal(format!("{stage} parameters do not serialise: {e}")))?;
    // JSON has no NaN or infinity (serde_json writes them as null), so two different parameter sets would share
    // a cache key: a value that does not come back as it went in is refused.
    if P::deserialize(&v).ok().as_ref() != Some(params) {
        return Err(Error::Spec(format!(
            "{stage} parameters: a number is not finite (NaN or infinity); every parameter must be a finite number"
        )));
    }
    Ok(v)
}

impl<S: Stage> AnyStage for Entry<S>
where
    S::Error: Into<Error>,
{
    fn name(&self) -> &'static str {
        S::NAME
    }
    fn version(&self) -> u32 {
        S::VERSION
    }
    fn about(&self) -> &'static str {
        S::ABOUT
    }
    fn outputs(&self) -> &'static [Port] {
        S::OUTPUTS
    }
    fn nav(&self) -> bool {
        S::NAV
    }
    fn evaluator(&self) -> bool {
        S::EVALUATOR
    }
    fn defaults(&self) -> Value {
        to_json(S::NAME, &S::Params::default()).unwrap_or(Value::Null)
    }
    fn configure(&self, base: Option<&Value>, settings: &[(String, String)]) -> Result<Value> {
        let base = match base {
            Some(v) => typed::<S>(v)?,
            None => S::Params::default(),
        };
        let p = params::apply(S::NAME, &base, settings)?;
        S::check(&p)?;
        to_json(S::NAME, &p)
    }
    fn inputs(&self, params: &Value) -> Result<Vec<Input>> {
        Ok(S::inputs(&typed::<S>(params)?)?)
    }
    fn run(&self, params: &Value, ctx: &Ctx<'_>) -> Result<Report> {
        S::run(&typed::<S>(params)?, ctx).map_err(Into::into)
    }
}

/// Every stage, in pipeline order. Adding a stage is one line here.
pub static STAGES: &[&dyn AnyStage] = &[
    &Entry::<World>(PhantomData),
    &Entry::<Survey>(PhantomData),
    &Entry::<sstg_stages::topology::Topology>(PhantomData),
    &Entry::<sstg_stages::ingest::Ingest>(PhantomData),
    &Entry::<sstg_stages::detect::Detect>(PhantomData),
    &Entry::<sstg_stages::ground::Ground>(PhantomData),
    &Entry::<sstg_stages::fuse::Fuse>(PhantomData),
    &Entry::<sstg_eval::episodes::Episodes>(PhantomData),
    &Entry::<sstg_stages::plan::Plan>(PhantomData),
    &Entry::<sstg_stages::verify::Verify>(PhantomData),
    &Entry::<sstg_eval::evaluate::Evaluate>(PhantomData),
    &Entry::<sstg_eval::studies::Studies>(PhantomData),
    &Entry::<Rearrange>(PhantomData),
    &Entry::<Gather>(PhantomData),
    &Entry::<sstg_eval::changes::Changes>(PhantomData),
    &Entry::<Costs>(PhantomData),
    &Entry::<Tables>(PhantomData),
];

/// The stage `name`.
///
/// # Errors
/// [`Error::Internal`] for a name no stage has (the DAG only names registered stages).
pub fn get(name: &str) -> Result<&'static dyn AnyStage> {
    STAGES.iter().copied().find(|s| s.name() == name).ok_or_else(|| Error::Internal(format!("no stage {name:?}")))
}

/// The stages a person runs alone with `sstg stage NAME` (not the pipeline's own `world`, `survey`,
/// `rearrange`, `gather`, `costs` and `tables`, which have their own commands or only make sense in a
/// pipeline: `sstg world generate`, `sstg world survey`, `sstg world rearrange`, `sstg tables`).
pub fn standalone() -> impl Iterator<Item = &'static dyn AnyStage> {
    STAGES
        .iter()
        .copied()
        .filter(|s| !matches!(s.name(), "world" | "survey" | "rearrange" | "gather" | "costs" | "tables"))
}

/// Generates the embedded world.
pub struct World;

impl Stage for World {
    type Params = WorldSection;
    type Error = Error;
    const NAME: &'static str = "world";
    /// 2: furniture of parts.
    /// 3: geodesics from the corner graph (exact where polyanya was not).
    const VERSION: u32 = 3;
    const ABOUT: &'static str = "The embedded world: houses, their navmeshes and ObjectNav content";
    const OUTPUTS: &'static [Port] = &[Port::Path(paths::WORLD)];
    const NAV: bool = false;

    fn inputs(_: &WorldSection) -> sstg_stages::Result<Vec<Input>> {
        Ok(Vec::new())
    }

    fn run(p: &WorldSection, ctx: &Ctx<'_>) -> Result<Report> {
        let preset = sstg_world::world::Preset::parse(&p.preset)?;
        ctx.progress.message(&format!("generating the {} world", p.preset));
        let w = sstg_world::world::generate_world(preset, p.scenes, p.seed, &ctx.out.join(paths::WORLD))?;
        let mut r = Report::default();
        r.figure("scenes", w.manifest.scenes.len());
        r.figure("episodes", w.manifest.episodes);
        r.summary = format!("world: {} scenes, {} episodes", w.manifest.scenes.len(), w.manifest.episodes);
        Ok(r)
    }
}

/// Surveys the embedded world into rosbag2 captures.
pub struct Survey;

impl Stage for Survey {
    type Params = SurveySection;
    type Error = Error;
    const NAME: &'static str = "survey";
    /// 2: furniture of parts; the D435 depth camera.
    /// 3: views rasterised (`sstg_world::raster`), not ray cast.
    /// 4: the faster rasteriser and depth camera (ziggurat noise from a per-view xoshiro stream), zstd level 1.
    const VERSION: u32 = 4;
    const ABOUT: &'static str = "The survey of the embedded world: one rosbag2 capture per scene";
    const OUTPUTS: &'static [Port] = &[Port::Path(paths::CAPTURES)];
    const NAV: bool = false;

    fn inputs(_: &SurveySection) -> sstg_stages::Result<Vec<Input>> {
        Ok(vec![Input::path(paths::WORLD)])
    }

    fn run(p: &SurveySection, ctx: &Ctx<'_>) -> Result<Report> {
        let world = sstg_world::world::World::open(ctx.path(paths::WORLD)?)?;
        let subset =
            sstg_world::survey::NodeSubset::parse(&p.nodes).map_err(|e| Error::Spec(format!("survey.nodes {e}")))?;
        let epoch = if p.epoch == 0 { world.manifest.epoch } else { p.epoch };
        world.check_survey_epoch(epoch).map_err(|e| Error::Spec(format!("survey.epoch {e}")))?;
        let out = ctx.out.join(paths::CAPTURES);
        std::fs::create_dir_all(&out).map_err(io("creating", &out))?;
        ctx.progress.length(world.manifest.scenes.len() as u64);
        let survey_one = |id: &String| -> Result<sstg_world::survey::SurveyReport> {
            let params = sstg_world::survey::SurveyParams {
                hfov_deg: p.fov_deg,
                scale: p.scale,
                depth_32fc1: p.depth == "32FC1",
                scene_index: world.scene_index(id)? as u64,
                depth_model: p.depth_model,
                epoch,
                nodes: subset,
            };
            let positions = world.survey_positions(id)?;
            let report =
                sstg_world::survey::survey_at(&world.house(id)?, &out.join(id), &params, positions.as_deref())?;
            ctx.progress.step();
            Ok(report)
        };
        // Two scenes at a time: one scene's set-up (its navmesh, topology and scene) and its last batch's writing
        // overlap the other's rendering. Never more than two, so at most two scenes' views are held. Each of the
        // two workers takes the next scene as soon as its own is done (no wait for the slower of a pair); the
        // first failure in scene order is reported, and no scene is started after a failure.
        let scenes = &world.manifest.scenes;
        let next = std::sync::atomic::AtomicUsize::new(0);
        let failed = std::sync::atomic::AtomicBool::new(false);
        let reports: std::sync::Mutex<Vec<Option<Result<sstg_world::survey::SurveyReport>>>> =
            std::sync::Mutex::new((0..scenes.len()).map(|_| None).collect());
        let worker = || {
            use std::sync::atomic::Ordering::SeqCst;
            while !failed.load(SeqCst) {
                let i = next.fetch_add(1, SeqCst);
                let Some(id) = scenes.get(i) else { break };
                ctx.progress.message(id);
                let report = survey_one(id);
                failed.fetch_or(report.is_err(), SeqCst);
                reports.lock().unwrap_or_else(std::sync::PoisonError::into_inner)[i] = Some(report);
            }
        };
        rayon::join(worker, worker);
        // A worker's panic has already been raised again by `join`; the lock is never left poisoned here.
        let reports = reports.into_inner().unwrap_or_else(std::sync::PoisonError::into_inner);
        let (mut nodes, mut views, mut unreachable) = (0, 0, 0);
        for report in reports.into_iter().flatten() {
            let report = report?;
            nodes += report.nodes;
            views += report.views;
            unreachable += report.unreachable;
        }
        let mut r = Report::default();
        r.figure("nodes", nodes);
        r.figure("views", views);
        if unreachable > 0 {
            r.figure("unreachable", unreachable);
        }
        r.summary = format!("survey (epoch {epoch}): {nodes} nodes, {views} views");
        Ok(r)
    }
}

/// The changed world (`sstg world rearrange`): objects moved, removed and added.
pub struct Rearrange;

impl Stage for Rearrange {
    type Params = RearrangeSection;
    type Error = Error;
    const NAME: &'static str = "rearrange";
    const VERSION: u32 = 1;
    const ABOUT: &'static str = "The changed world: the same houses with objects moved, removed and added";
    const OUTPUTS: &'static [Port] = &[Port::Path(paths::WORLD)];
    const NAV: bool = false;

    fn inputs(_: &RearrangeSection) -> sstg_stages::Result<Vec<Input>> {
        Ok(vec![Input::path(paths::WORLD)])
    }

    fn run(p: &RearrangeSection, ctx: &Ctx<'_>) -> Result<Report> {
        let world = sstg_world::world::World::open(ctx.path(paths::WORLD)?)?;
        ctx.progress.message("rearranging the world");
        let params =
            sstg_world::rearrange::RearrangeParams { seed: p.seed, moved: p.moved, removed: p.removed, added: p.added };
        let (w, changes) = sstg_world::rearrange::rearrange_world(&world, &params, &ctx.out.join(paths::WORLD))?;
        let mut r = Report::default();
        let count = |f: fn(&sstg_world::rearrange::Changes) -> usize| changes.iter().map(f).sum::<usize>();
        r.figure("moved", count(|c| c.moved.len()));
        r.figure("removed", count(|c| c.removed.len()));
        r.figure("added", count(|c| c.added.len()));
        r.figure("episodes", w.manifest.episodes);
        r.summary = format!(
            "rearrange: {} moved, {} removed, {} added; {} episodes",
            count(|c| c.moved.len()),
            count(|c| c.removed.len()),
            count(|c| c.added.len()),
            w.manifest.episodes
        );
        Ok(r)
    }
}

/// The input of [`Gather`] that holds the earlier surveys.
pub const EARLIER: &str = "earlier_captures";

/// `gather`'s parameters (none).
pub type NoParams = sstg_eval::episodes::NoParams;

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

    fn inputs(_: &NoParams) -> sstg_stages::Result<Vec<Input>> {
        Ok(vec![Input::path(EARLIER), Input::path(paths::CAPTURES)])
    }

    fn run(_: &NoParams, ctx: &Ctx<'_>) -> Result<Report> {
        let out = ctx.out.join(paths::CAPTURES);
        let mut surveys: BTreeMap<String, Vec<std::path::PathBuf>> = BTreeMap::new();
        for input in [EARLIER, paths::CAPTURES] {
            for (scene, recordings) in sstg_stages::capture_scenes(ctx.path(input)?)? {
                surveys.entry(scene).or_default().extend(recordings);
            }
        }
        let mut r = Report::default();
        let mut linked = 0;
        for (scene, recordings) in &surveys {
            for (i, from) in recordings.iter().enumerate() {
                let ext = if from.is_file() { ".mcap" } else { "" };
                let to = out.join(scene).join(format!("survey-{:02}{ext}", i + 1));
                linked += crate::cache::link_tree(from, &to)?;
            }
        }
        r.figure("scenes", surveys.len());
        r.figure("files", linked);
        r.summary =
            format!("gather: {} scenes, {} recordings", surveys.len(), surveys.values().map(Vec::len).sum::<usize>());
        Ok(r)
    }
}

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
    const VERSION: u32 = 1;
    const ABOUT: &'static str = "A maintenance study's maps → map_costs (views and detector requests each cost)";
    const OUTPUTS: &'static [Port] = &[Port::table::<sstg_tables::map_costs::MapCostRow>()];
    const NAV: bool = false;

    fn inputs(_: &CostsParams) -> sstg_stages::Result<Vec<Input>> {
        // Each lane's views and responses are wired by the maintenance DAG (`views@<lane>`, `responses@<lane>`).
        Ok(Vec::new())
    }

    fn run(p: &CostsParams, ctx: &Ctx<'_>) -> Result<Report> {
        use sstg_tables::responses::ResponseRow;
        use sstg_tables::views::ViewRow;
        let mut rows = Vec::new();
        for (i, l) in p.lanes.iter().enumerate() {
            let views: Vec<ViewRow> = sstg_tables::io::read_table(ctx.path(&l.input("views"))?, None)?;
            let responses: Vec<ResponseRow> = sstg_tables::io::read_table(ctx.path(&l.input("responses"))?, None)?;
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

/// `tables`' parameters: the formats, and the SQL of every paper table (so editing a query re-renders).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TablesParams {
    /// `md`, `tex`, `csv`.
    pub formats: Vec<String>,
    /// Table name → its SQL.
    pub sql: BTreeMap<String, String>,
}

impl TablesParams {
    /// The paper tables in `formats`.
    pub fn new(formats: &[String]) -> Self {
        let sql = sstg_sql::paper_tables::all().into_iter().map(|t| (t.name, t.sql)).collect();
        Self { formats: formats.to_vec(), sql }
    }

    /// Only the tables whose names start with one of `prefixes` (a maintenance run renders Table M1 alone).
    #[must_use]
    pub fn only(mut self, prefixes: &[&str]) -> Self {
        self.sql.retain(|name, _| prefixes.iter().any(|p| name.starts_with(p)));
        self
    }
}

/// The directory of the stage cache that keeps bootstrap intervals between runs.
pub const INTERVALS_DIR: &str = "intervals";

/// The directory of the stage cache that keeps each paper table's query result between runs.
pub const QUERIES_DIR: &str = "tables-queries";

/// The digest of the exposed table `table` from its parts' digests (`<table>#0`, `<table>#1`, …, in part order);
/// `None` when it has no part among `digests`.
fn table_digest(digests: &BTreeMap<String, String>, table: &str) -> Option<String> {
    let parts: Vec<&str> = (0..).map_while(|i| digests.get(&format!("{table}#{i}")).map(String::as_str)).collect();
    (!parts.is_empty()).then(|| parts.join(" "))
}

/// Renders the paper tables of the run being assembled.
pub struct Tables;

impl Stage for Tables {
    type Params = TablesParams;
    type Error = Error;
    const NAME: &'static str = "tables";
    // 2: runs `sql` as given (was: the embedded query of the same name), reports the queries run and kept.
    const VERSION: u32 = 2;
    const ABOUT: &'static str = "The paper tables of the run (md, tex, csv)";
    const OUTPUTS: &'static [Port] = &[Port::Path(paths::TABLES)];
    const NAV: bool = false;

    fn inputs(_: &TablesParams) -> sstg_stages::Result<Vec<Input>> {
        Ok(vec![Input::path(paths::RUN)])
    }

    fn run(p: &TablesParams, ctx: &Ctx<'_>) -> Result<Report> {
        let run = ctx.path(paths::RUN)?;
        let out = ctx.out.join(paths::TABLES);
        std::fs::create_dir_all(&out).map_err(io("creating", &out))?;
        let rt = tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()
            .map_err(io("starting the async runtime", Path::new(".")))?;
        let styles: Vec<(sstg_sql::paper_tables::Style, &str)> = p
            .formats
            .iter()
            .map(|f| {
                let style = match f.as_str() {
                    "tex" => sstg_sql::paper_tables::Style::Latex,
                    "csv" => sstg_sql::paper_tables::Style::Csv,
                    _ => sstg_sql::paper_tables::Style::Markdown,
                };
                (style, f.as_str())
            })
            .collect();
        // Bootstrap intervals are kept beside the cache entries, so a re-run after one parameter changed redraws
        // only those whose rows changed (`sstg_sql::functions::keep_intervals_in`).
        sstg_sql::functions::keep_intervals_in(ctx.answers.as_ref().map(|root| root.join(INTERVALS_DIR)));
        // Each query's result is kept too, keyed by its text and the digests of the tables it reads (every part
        // of an exposed table is one of this stage's inputs, `<table>#<part>`), so a run in which one query or
        // one table changed runs only the queries that see the change.
        let tables: Vec<sstg_sql::paper_tables::PaperTable> =
            p.sql.iter().map(|(name, sql)| sstg_sql::paper_tables::PaperTable::parse(name, sql)).collect();
        let digest = |table: &str| table_digest(&ctx.digests, table);
        let dir = ctx.answers.as_ref().map(|root| root.join(QUERIES_DIR));
        let kept = dir.as_deref().map(|dir| sstg_sql::paper_tables::Kept { dir, digest: &digest });
        let rendered = rt.block_on(async {
            let session = sstg_sql::Session::open_run(run)?;
            Ok::<_, Error>(sstg_sql::paper_tables::write_all(&session, &out, &styles, &tables, kept.as_ref()).await?)
        });
        sstg_sql::functions::keep_intervals_in(None);
        let done = rendered?;
        let written = done.files;
        let mut r = Report::default();
        r.figure("files", written);
        r.figure("skipped", done.skipped);
        r.figure("queries_run", done.ran);
        r.figure("queries_kept", done.kept);
        r.summary = format!("tables: {written} files");
        Ok(r)
    }
}
