//! What each pipeline stage does: read its inputs, call the stage function, write its outputs.
//!
//! The stage functions themselves live in `sstg-stages` and `sstg-eval`; this module only moves tables between
//! cache entries and them, and counts what they kept and dropped for the run's summary.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::Value;
use sstg_eval::studies;
use sstg_stages::navspace::{NavSource, NavSpace};
use sstg_stages::{detect, fuse, ground, ingest, plan, topology, verify};
use sstg_tables::io::{read_table, write_table};
use sstg_tables::{candidates::CandidateRow, variants::VariantRow, views::ViewRow};

use crate::answers::CachedVerifier;
use crate::error::{Error, Result, io};
use crate::spec::{SurveySection, WorldSection};

/// One stage of a pipeline, with its parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum Work {
    /// Generate the embedded world (`world` directory).
    World(WorldSection),
    /// Survey the world into rosbag2 captures (`captures` directory).
    Survey(SurveySection),
    /// Navmesh → nodes, edges.
    Topology(topology::Params),
    /// Captures → scenes, nodes, views, frames.
    Ingest(ingest::Params),
    /// Views → responses, detections.
    Detect(detect::Params),
    /// Detections → candidates.
    Ground(ground::Params),
    /// Candidates → clusters, cluster_members.
    Fuse(fuse::Params),
    /// The world's ObjectNav content → episodes, goals (evaluator lane).
    Episodes,
    /// Episodes and maps → visits, variants.
    Plan(plan::Params),
    /// Visits → verdicts.
    Verify(verify::Params),
    /// Visits, verdicts, goals → outcomes, variants (evaluator lane).
    Evaluate,
    /// The evaluator-side studies → outcomes, variants (evaluator lane).
    Studies(studies::Params),
    /// The paper tables of the run (`tables` directory).
    Tables(Vec<String>),
}

/// The file of a plan's `geodesics` output (see `sstg_stages::plan::Geodesics`).
const GEODESICS_FILE: &str = "geodesics.bin";

/// Version of the world generator and of the survey (bump when their output changes).
/// 2: furniture of parts; the D435 depth camera.
const WORLD_VERSION: u32 = 2;
const SURVEY_VERSION: u32 = 2;
const STUDIES_VERSION: u32 = 1;
const TABLES_VERSION: u32 = 1;

impl Work {
    /// The stage name (the cache directory).
    pub fn name(&self) -> &'static str {
        match self {
            Self::World(_) => "world",
            Self::Survey(_) => "survey",
            Self::Topology(_) => topology::NAME,
            Self::Ingest(_) => ingest::NAME,
            Self::Detect(_) => detect::NAME,
            Self::Ground(_) => ground::NAME,
            Self::Fuse(_) => fuse::NAME,
            Self::Episodes => sstg_eval::episodes::NAME,
            Self::Plan(_) => plan::NAME,
            Self::Verify(_) => verify::NAME,
            Self::Evaluate => sstg_eval::evaluate::NAME,
            Self::Studies(_) => "studies",
            Self::Tables(_) => "tables",
        }
    }

    /// The stage version (part of the key).
    pub fn version(&self) -> u32 {
        match self {
            Self::World(_) => WORLD_VERSION,
            Self::Survey(_) => SURVEY_VERSION,
            Self::Topology(_) => topology::VERSION,
            Self::Ingest(_) => ingest::VERSION,
            Self::Detect(_) => detect::VERSION,
            Self::Ground(_) => ground::VERSION,
            Self::Fuse(_) => fuse::VERSION,
            Self::Episodes => sstg_eval::episodes::VERSION,
            Self::Plan(_) => plan::VERSION,
            Self::Verify(_) => verify::VERSION,
            Self::Evaluate => sstg_eval::evaluate::VERSION,
            Self::Studies(_) => STUDIES_VERSION,
            Self::Tables(_) => TABLES_VERSION,
        }
    }

    /// The canonical parameters (part of the key). The paper tables' SQL text is a parameter of `tables`, so
    /// editing a query re-renders.
    pub fn params(&self) -> Value {
        let v = match self {
            Self::World(p) => serde_json::to_value(p),
            Self::Survey(p) => serde_json::to_value(p),
            Self::Topology(p) => serde_json::to_value(p),
            Self::Ingest(p) => serde_json::to_value(p),
            Self::Detect(p) => serde_json::to_value(p),
            Self::Ground(p) => serde_json::to_value(p),
            Self::Fuse(p) => serde_json::to_value(p),
            Self::Episodes | Self::Evaluate => Ok(Value::Object(serde_json::Map::new())),
            Self::Plan(p) => serde_json::to_value(p),
            Self::Verify(p) => serde_json::to_value(p),
            Self::Studies(p) => serde_json::to_value(p),
            Self::Tables(formats) => {
                let sql: BTreeMap<&str, &str> = sstg_sql::paper_tables::all().iter().map(|t| (t.name, t.sql)).collect();
                Ok(serde_json::json!({ "formats": formats, "sql": sql }))
            }
        };
        v.unwrap_or(Value::Null)
    }

    /// The outputs: table names, or `world`, `captures`, `tables` directories.
    pub fn outputs(&self) -> &'static [&'static str] {
        match self {
            Self::World(_) => &["world"],
            Self::Survey(_) => &["captures"],
            Self::Topology(_) => &["nodes", "edges"],
            Self::Ingest(_) => &["scenes", "nodes", "views", "frames"],
            Self::Detect(_) => &["responses", "detections"],
            Self::Ground(_) => &["candidates"],
            Self::Fuse(_) => &["clusters", "cluster_members"],
            Self::Episodes => &["episodes", "goals"],
            Self::Plan(_) => &["visits", "variants", "geodesics"],
            Self::Verify(_) => &["verdicts"],
            Self::Evaluate | Self::Studies(_) => &["outcomes", "variants"],
            Self::Tables(_) => &["tables"],
        }
    }
}

/// What a stage gets: where to write, where each input is, the navigable space.
pub struct Ctx<'a> {
    /// The entry being built.
    pub out: &'a Path,
    /// Input name → path: for a table, the directory that holds it; else the file or directory itself.
    pub inputs: BTreeMap<String, PathBuf>,
    /// The navigable space, for stages that need it (shared by the stages of a run, so each navmesh is built
    /// once per process).
    pub nav: Option<&'a NavSpace>,
    /// Digest of the verifier's world or answers, for the answer cache.
    pub verifier_key: Option<String>,
    /// The answer cache directory.
    pub answers: PathBuf,
    /// Progress.
    pub progress: &'a indicatif::ProgressBar,
}

/// What a stage reports: rows per output table and counts by status.
pub type Report = BTreeMap<String, Value>;

impl Ctx<'_> {
    fn input(&self, name: &str) -> Result<&Path> {
        self.inputs
            .get(name)
            .map(PathBuf::as_path)
            .ok_or_else(|| Error::Spec(format!("internal: the stage has no input {name:?}")))
    }

    fn space(&self) -> Result<&NavSpace> {
        self.nav.ok_or_else(|| Error::Spec("internal: the stage needs the navigable space".into()))
    }

    fn read<T: sstg_tables::Table>(&self) -> Result<Vec<T>> {
        Ok(read_table::<T>(self.input(T::NAME)?, None)?)
    }
}

fn counts(map: &BTreeMap<String, usize>) -> Value {
    Value::Object(map.iter().map(|(k, v)| (k.clone(), Value::from(*v))).collect())
}

fn put<T: sstg_tables::Table>(ctx: &Ctx<'_>, report: &mut Report, rows: &[T]) -> Result<()> {
    write_table(ctx.out, rows)?;
    report.insert(format!("rows.{}", T::NAME), Value::from(rows.len()));
    Ok(())
}

/// Runs `work` into `ctx.out`.
pub fn run(work: &Work, ctx: &Ctx<'_>) -> Result<Report> {
    let mut r = Report::new();
    match work {
        Work::World(p) => {
            let preset = sstg_world::world::Preset::parse(&p.preset)?;
            ctx.progress.set_message(format!("generating the {} world", p.preset));
            let w = sstg_world::world::generate_world(preset, p.scenes, p.seed, &ctx.out.join("world"))?;
            r.insert("scenes".into(), Value::from(w.manifest.scenes.len()));
            r.insert("episodes".into(), Value::from(w.manifest.episodes));
        }
        Work::Survey(p) => survey(p, ctx, &mut r)?,
        Work::Topology(p) => {
            let scenes = match ctx.space()?.source() {
                NavSource::World(w) => sstg_stages::world_scenes(w)?,
                NavSource::Capture(c) => {
                    sstg_stages::capture_scenes(c)?.into_iter().enumerate().map(|(i, (s, _))| (s, i as u32)).collect()
                }
                NavSource::Map(m) => {
                    vec![(m.file_stem().map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned()), 0)]
                }
            };
            let o = topology::run(&scenes, ctx.space()?, p)?;
            put(ctx, &mut r, &o.nodes)?;
            put(ctx, &mut r, &o.edges)?;
        }
        Work::Ingest(p) => {
            let capture = ctx.input("captures")?;
            let recordings = sstg_stages::capture_scenes(capture)?;
            let world = ctx.inputs.get("world").map(|w| sstg_world::world::World::open(w)).transpose()?;
            let mut captures = Vec::new();
            for (i, (scene, path)) in recordings.iter().enumerate() {
                let scene_index = match &world {
                    Some(w) => w.scene_index(scene)? as u32,
                    None => i as u32,
                };
                captures.push(ingest::Capture { scene_id: scene, scene_index, path });
            }
            ctx.progress.set_message(format!("reading {} recordings", captures.len()));
            let o = ingest::run(&captures, ctx.space()?, p)?;
            put(ctx, &mut r, &o.scenes)?;
            put(ctx, &mut r, &o.nodes)?;
            put(ctx, &mut r, &o.views)?;
            put(ctx, &mut r, &o.frames)?;
            let mut dropped = BTreeMap::new();
            let mut problems = Vec::new();
            for rep in &o.reports {
                for (k, v) in &rep.dropped {
                    *dropped.entry(k.clone()).or_insert(0) += v;
                }
                problems.extend(rep.problems.iter().take(20).map(|p| format!("{}: {p}", rep.scene_id)));
            }
            r.insert("dropped.views".into(), counts(&dropped));
            r.insert("problems".into(), Value::from(o.problem_count()));
            r.insert("problem_examples".into(), Value::from(problems));
        }
        Work::Detect(p) => {
            let views: Vec<ViewRow> = ctx.read()?;
            let detector: Box<dyn detect::Detector> = match p.backend.as_str() {
                "sim" => Box::new(detect::sim::SimDetector::new(
                    &p.profile,
                    p.seed,
                    ctx.input("world")?,
                    ctx.input("captures")?,
                )?),
                "replay" => Box::new(detect::replay::ReplayDetector::open(ctx.input("responses")?)?),
                other => return Err(Error::Spec(format!("detect.backend {other:?}: the backends are sim and replay"))),
            };
            ctx.progress.set_message(format!("{} views", views.len()));
            let o = detect::run(&views, detector.as_ref(), p)?;
            put(ctx, &mut r, &o.responses)?;
            put(ctx, &mut r, &o.detections)?;
            r.insert("responses".into(), counts(&o.response_statuses));
            r.insert("detections".into(), counts(&o.statuses));
            r.insert("notes".into(), Value::from(o.notes.clone()));
        }
        Work::Ground(p) => {
            let (nodes, views, frames, detections) = (ctx.read()?, ctx.read()?, ctx.read()?, ctx.read()?);
            let inputs = ground::Inputs { nodes: &nodes, views: &views, frames: &frames, detections: &detections };
            let o = ground::run(&inputs, ctx.space()?, p)?;
            put(ctx, &mut r, &o.candidates)?;
            r.insert("candidates".into(), counts(&o.statuses));
        }
        Work::Fuse(p) => {
            let candidates: Vec<CandidateRow> = ctx.read()?;
            let o = fuse::run(&candidates, ctx.space()?, p)?;
            put(ctx, &mut r, &o.clusters)?;
            put(ctx, &mut r, &o.members)?;
            r.insert("retained".into(), Value::from(o.clusters.iter().filter(|c| c.retained).count()));
            r.insert("geodesic_calls".into(), Value::from(o.geodesic_calls));
        }
        Work::Episodes => {
            let o = sstg_eval::episodes::from_world(ctx.input("world")?)?;
            put(ctx, &mut r, &o.episodes)?;
            put(ctx, &mut r, &o.goals)?;
        }
        Work::Plan(p) => {
            let (episodes, nodes, edges, detections, candidates) =
                (ctx.read()?, ctx.read()?, ctx.read()?, ctx.read()?, ctx.read()?);
            let clusters = if ctx.inputs.contains_key("clusters") { ctx.read()? } else { Vec::new() };
            let views: Vec<ViewRow> = ctx.read()?;
            let inputs = plan::Inputs {
                episodes: &episodes,
                nodes: &nodes,
                edges: &edges,
                detections: &detections,
                candidates: &candidates,
                clusters: &clusters,
                fov_deg: plan::fov_of(&views),
            };
            let known = match ctx.inputs.get("geodesics") {
                Some(dir) => {
                    let path = dir.join(GEODESICS_FILE);
                    let bytes = std::fs::read(&path).map_err(io("reading", &path))?;
                    Some(plan::Geodesics::from_bytes(&bytes)?)
                }
                None => None,
            };
            let o = plan::run_with(&inputs, ctx.space()?, p, known.as_ref())?;
            put(ctx, &mut r, &o.visits)?;
            put(ctx, &mut r, &o.variants)?;
            let dir = ctx.out.join("geodesics");
            std::fs::create_dir_all(&dir).map_err(io("creating", &dir))?;
            let path = dir.join(GEODESICS_FILE);
            std::fs::write(&path, o.geodesics.to_bytes()).map_err(io("writing", &path))?;
            r.insert("geodesic_calls".into(), Value::from(o.geodesic_calls));
            r.insert("geodesics_known".into(), Value::from(o.geodesics.len()));
        }
        Work::Verify(p) => {
            let (visits, candidates) = (ctx.read()?, ctx.read()?);
            let inner: Box<dyn verify::Verifier> = match p.backend.as_str() {
                "sim" => Box::new(verify::SimVerifier::new(&p.profile, p.seed, p.scale, ctx.input("world")?)?),
                "replay" => Box::new(verify::ReplayVerifier::open(ctx.input("responses")?)?),
                other => return Err(Error::Spec(format!("verify.backend {other:?}: the backends are sim and replay"))),
            };
            let key = ctx.verifier_key.as_deref().unwrap_or("unkeyed");
            let cached = CachedVerifier::new(inner.as_ref(), &ctx.answers.join(key));
            let o = verify::run(&visits, &candidates, &cached, p)?;
            put(ctx, &mut r, &o.verdicts)?;
            r.insert("candidates_verified".into(), Value::from(cached.misses()));
            r.insert("candidates_from_answer_cache".into(), Value::from(cached.hits()));
            r.insert("accepted".into(), Value::from(o.verdicts.iter().filter(|v| v.accept).count()));
        }
        Work::Evaluate => {
            let space = ctx.space()?;
            let (episodes, goal_rows, visits): (Vec<_>, Vec<_>, Vec<_>) = (ctx.read()?, ctx.read()?, ctx.read()?);
            let verdicts = if ctx.inputs.contains_key("verdicts") { ctx.read()? } else { Vec::new() };
            let plan_variants: Vec<VariantRow> = ctx
                .read::<VariantRow>()?
                .into_iter()
                .filter(|v| v.protocol == "paper" && matches!(v.study.as_str(), "single" | "topk"))
                .collect();
            let goals = sstg_eval::metrics::Goals::new(&goal_rows, |s| space.mesh(s).ok());
            let o = sstg_eval::evaluate::run(&episodes, &goals, &visits, &verdicts, &plan_variants, space)?;
            put(ctx, &mut r, &o.outcomes)?;
            put(ctx, &mut r, &o.variants)?;
            r.insert("goal_distance_queries".into(), Value::from(goals.queries()));
        }
        Work::Studies(p) => {
            let space = ctx.space()?;
            let (episodes, goal_rows, nodes): (Vec<_>, Vec<_>, Vec<_>) = (ctx.read()?, ctx.read()?, ctx.read()?);
            let goals = sstg_eval::metrics::Goals::new(&goal_rows, |s| space.mesh(s).ok());
            let o = studies::run(&episodes, &goal_rows, &goals, &nodes, space, p)?;
            put(ctx, &mut r, &o.outcomes)?;
            put(ctx, &mut r, &o.variants)?;
        }
        Work::Tables(formats) => tables(formats, ctx, &mut r)?,
    }
    Ok(r)
}

fn survey(p: &SurveySection, ctx: &Ctx<'_>, r: &mut Report) -> Result<()> {
    let world = sstg_world::world::World::open(ctx.input("world")?)?;
    let out = ctx.out.join("captures");
    std::fs::create_dir_all(&out).map_err(io("creating", &out))?;
    ctx.progress.set_length(world.manifest.scenes.len() as u64);
    ctx.progress.set_position(0);
    let (mut nodes, mut views) = (0, 0);
    for id in &world.manifest.scenes {
        ctx.progress.set_message(id.clone());
        let params = sstg_world::survey::SurveyParams {
            hfov_deg: p.fov_deg,
            scale: p.scale,
            depth_32fc1: p.depth == "32FC1",
            scene_index: world.scene_index(id)? as u64,
            depth_model: p.depth_model,
        };
        let report = sstg_world::survey::survey(&world.house(id)?, &out.join(id), &params)?;
        nodes += report.nodes;
        views += report.views;
        ctx.progress.inc(1);
    }
    r.insert("nodes".into(), Value::from(nodes));
    r.insert("views".into(), Value::from(views));
    Ok(())
}

fn tables(formats: &[String], ctx: &Ctx<'_>, r: &mut Report) -> Result<()> {
    let run = ctx.input("run")?;
    let out = ctx.out.join("tables");
    std::fs::create_dir_all(&out).map_err(io("creating", &out))?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(io("starting the async runtime", Path::new(".")))?;
    let styles: Vec<(sstg_sql::paper_tables::Style, &str)> = formats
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
    r.insert("files".into(), Value::from(written));
    r.insert("skipped".into(), Value::from(skipped));
    Ok(())
}
