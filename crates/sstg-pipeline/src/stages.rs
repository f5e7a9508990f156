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
use crate::spec::{SurveySection, WorldSection};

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
    &Entry::<Tables>(PhantomData),
];

/// The stage `name`.
///
/// # Errors
/// [`Error::Internal`] for a name no stage has (the DAG only names registered stages).
pub fn get(name: &str) -> Result<&'static dyn AnyStage> {
    STAGES.iter().copied().find(|s| s.name() == name).ok_or_else(|| Error::Internal(format!("no stage {name:?}")))
}

/// The stages a person runs alone with `sstg stage NAME` (not the pipeline's own `world`, `survey`, `tables`,
/// which have their own commands: `sstg world generate`, `sstg world survey`, `sstg tables`).
pub fn standalone() -> impl Iterator<Item = &'static dyn AnyStage> {
    STAGES.iter().copied().filter(|s| !matches!(s.name(), "world" | "survey" | "tables"))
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
    const VERSION: u32 = 3;
    const ABOUT: &'static str = "The survey of the embedded world: one rosbag2 capture per scene";
    const OUTPUTS: &'static [Port] = &[Port::Path(paths::CAPTURES)];
    const NAV: bool = false;

    fn inputs(_: &SurveySection) -> sstg_stages::Result<Vec<Input>> {
        Ok(vec![Input::path(paths::WORLD)])
    }

    fn run(p: &SurveySection, ctx: &Ctx<'_>) -> Result<Report> {
        let world = sstg_world::world::World::open(ctx.path(paths::WORLD)?)?;
        let out = ctx.out.join(paths::CAPTURES);
        std::fs::create_dir_all(&out).map_err(io("creating", &out))?;
        ctx.progress.length(world.manifest.scenes.len() as u64);
        let (mut nodes, mut views) = (0, 0);
        for id in &world.manifest.scenes {
            ctx.progress.message(id);
            let params = sstg_world::survey::SurveyParams {
                hfov_deg: p.fov_deg,
                scale: p.scale,
                depth_32fc1: p.depth == "32FC1",
                scene_index: world.scene_index(id)? as u64,
                depth_model: p.depth_model,
                ..Default::default()
            };
            let report = sstg_world::survey::survey(&world.house(id)?, &out.join(id), &params)?;
            nodes += report.nodes;
            views += report.views;
            ctx.progress.step();
        }
        let mut r = Report::default();
        r.figure("nodes", nodes);
        r.figure("views", views);
        r.summary = format!("survey: {nodes} nodes, {views} views");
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
        let sql = sstg_sql::paper_tables::all().iter().map(|t| (t.name.to_owned(), t.sql.to_owned())).collect();
        Self { formats: formats.to_vec(), sql }
    }
}

/// Renders the paper tables of the run being assembled.
pub struct Tables;

impl Stage for Tables {
    type Params = TablesParams;
    type Error = Error;
    const NAME: &'static str = "tables";
    const VERSION: u32 = 1;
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
        let (written, skipped) = rt.block_on(async {
            let session = sstg_sql::Session::open_run(run)?;
            Ok::<_, Error>(sstg_sql::paper_tables::write_all(&session, &out, &styles).await?)
        })?;
        let mut r = Report::default();
        r.figure("files", written);
        r.figure("skipped", skipped);
        r.summary = format!("tables: {written} files");
        Ok(r)
    }
}
