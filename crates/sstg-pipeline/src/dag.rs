//! From a pipeline file to the stage DAG: which stages run, on what, and which of their tables the run shows.
//!
//! The main lane is `world → survey → ingest → detect → ground → fuse`, with `topology` beside `ingest` and the
//! evaluator's `episodes` from the world. Planning is split in two lanes so that a change to fusion leaves the
//! other alone: `plan.raw` (camera-node and raw variants, which never read clusters) and `plan.fused` (fused
//! and fusion-aware), each with its own `verify` and `evaluate`. The `studies` read only episodes, goals and
//! nodes. Each `[[control]]` adds its own survey (when its FoV or pose error differs), detection, grounding, fusion, plan and
//! evaluation on the controls world. Stage ids are the names `--explain`, the summary and `run.lock` use.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde_json::Value;
use sstg_eval::{episodes::Episodes, evaluate::Evaluate, studies::Studies};
use sstg_stage_api::{Port, Stage, paths};
use sstg_stages::{detect::Detect, fuse::Fuse, ground::Ground, ingest::Ingest, plan, topology::Topology, verify};

use crate::error::{Error, Result};
use crate::spec::{MaintenanceSection, Pipeline, SurveySection, WorldSection};
use crate::stages::{
    CostLane, Costs, CostsParams, EARLIER, Example, Figures, Gather, Rearrange, Survey, Tables, TablesParams, World,
    to_json,
};

/// Where an input comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Src {
    /// Output `1` of node `0`.
    Out(String, &'static str),
    /// A file or directory given by the pipeline (hashed by content).
    Path(PathBuf),
    /// The run directory being assembled (the `tables` stage reads it).
    Run,
}

/// Which input holds the navigable space, and of what kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NavKind {
    /// `world:` the input `world`.
    World,
    /// `map:` the input `nav`.
    Map,
    /// `capture:` the input `nav`.
    Capture,
}

/// One stage in the DAG.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// Id, unique in the DAG (`fuse`, `plan.fused`, `control.qwen3b_fov90.detect`).
    pub id: String,
    /// The stage (a name in [`crate::stages::STAGES`]).
    pub stage: &'static str,
    /// Its parameters (part of the cache key).
    pub params: Value,
    /// Input name → source; a table input is named after the table.
    pub inputs: Vec<(String, Src)>,
    /// The navigable space, when the stage needs it.
    pub nav: Option<NavKind>,
}

/// The stages in a runnable order, and the tables the run directory shows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Dag {
    /// Stages, each after its inputs.
    pub nodes: Vec<Node>,
    /// Table → the nodes whose rows it shows, in part order.
    pub exposed: Vec<(&'static str, Vec<String>)>,
    /// The node whose `world` output (or the world directory) the run links as `RUN/world`.
    pub world: Option<Src>,
}

/// The navigable space of a lane: its kind and the inputs that hold it.
#[derive(Debug, Clone)]
struct Space {
    kind: NavKind,
    inputs: Vec<(&'static str, Src)>,
}

/// What the stages added so far provide to the next: port name → source, and the navigable space. A stage's
/// declared inputs are looked up here, and its outputs replace what was there (ingest's `nodes` replace
/// topology's, as the survey's nodes are the ones the views belong to).
#[derive(Debug, Clone)]
struct Lane {
    provides: BTreeMap<String, Src>,
    space: Space,
}

impl Lane {
    fn new(space: Space) -> Self {
        Self { provides: BTreeMap::new(), space }
    }

    fn with(mut self, port: &str, src: Src) -> Self {
        self.provides.insert(port.to_owned(), src);
        self
    }
}

/// What to write in the pipeline file when a stage's input is not provided.
fn hint(stage: &str, port: &str) -> String {
    match port {
        paths::WORLD => format!(
            "{stage}.backend = \"sim\" is the embedded world's; with [capture] use \"replay\" and [replay] {stage} = \
             FILE.jsonl"
        ),
        paths::REPLAY => format!("{stage}.backend = \"replay\" reads [replay] {stage} = FILE.jsonl"),
        other => format!("no stage before it writes {other}"),
    }
}

impl Dag {
    fn has(&self, id: &str) -> bool {
        self.nodes.iter().any(|n| n.id == id)
    }

    /// Adds stage `S` as `id` (once: a second add of the same id only reads its outputs), its inputs looked up
    /// in `lane`, its outputs put there.
    fn add<S: Stage>(&mut self, id: &str, params: &S::Params, lane: &mut Lane) -> Result<String> {
        if !self.has(id) {
            S::check(params).map_err(|e| Error::Spec(format!("stage {id}: {e}")))?;
            let mut inputs: Vec<(String, Src)> = Vec::new();
            for input in S::inputs(params).map_err(|e| Error::Spec(format!("stage {id}: {e}")))? {
                if let Port::Family(_) = input.port {
                    // Every input the lane provides under a matching name (`views@stale`, `nodes#0`).
                    let matching = lane.provides.iter().filter(|(name, _)| input.port.matches(name));
                    inputs.extend(matching.map(|(name, src)| (name.clone(), src.clone())));
                    continue;
                }
                let name = input.port.name();
                match lane.provides.get(name) {
                    Some(src) => inputs.push((name.to_owned(), src.clone())),
                    None if input.optional => {}
                    None => return Err(Error::Spec(format!("stage {id} reads {name}: {}", hint(S::NAME, name)))),
                }
            }
            if S::NAV {
                for (k, v) in &lane.space.inputs {
                    if !inputs.iter().any(|(m, _)| m == k) {
                        inputs.push(((*k).to_owned(), v.clone()));
                    }
                }
            }
            let nav = S::NAV.then_some(lane.space.kind);
            self.nodes.push(Node { id: id.to_owned(), stage: S::NAME, params: to_json(S::NAME, params)?, inputs, nav });
        }
        for o in S::OUTPUTS {
            lane.provides.insert(o.name().to_owned(), out(id, o.name()));
        }
        Ok(id.to_owned())
    }

    fn expose(&mut self, table: &'static str, node: &str) {
        match self.exposed.iter_mut().find(|(t, _)| *t == table) {
            Some((_, v)) => v.push(node.to_owned()),
            None => self.exposed.push((table, vec![node.to_owned()])),
        }
    }

    fn expose_all<S: Stage>(&mut self, node: &str) {
        for o in S::OUTPUTS.iter().filter(|o| o.is_table()) {
            self.expose(o.name(), node);
        }
    }

    /// The node `id`.
    pub fn node(&self, id: &str) -> Option<&Node> {
        self.nodes.iter().find(|n| n.id == id)
    }
}

fn out(id: &str, output: &'static str) -> Src {
    Src::Out(id.to_owned(), output)
}

/// A world: generated (a `world` stage) or a directory.
fn world_src(dag: &mut Dag, id: &str, w: &WorldSection) -> Result<Src> {
    if let Some(d) = &w.dir {
        return Ok(Src::Path(d.clone()));
    }
    let mut lane = Lane::new(Space { kind: NavKind::World, inputs: Vec::new() });
    let id = dag.add::<World>(id, &WorldSection { dir: None, ..w.clone() }, &mut lane)?;
    Ok(out(&id, paths::WORLD))
}

/// Detection, grounding and fusion over one ingested survey, into `lane`.
fn mapping(
    dag: &mut Dag,
    prefix: &str,
    p: &Pipeline,
    lane: &mut Lane,
    (detect, fuse): (&sstg_stages::detect::Params, &sstg_stages::fuse::Params),
) -> Result<()> {
    if let Some(f) = &p.replay.detect {
        lane.provides.insert(paths::REPLAY.to_owned(), Src::Path(f.clone()));
    }
    dag.add::<Detect>(&format!("{prefix}detect"), detect, lane)?;
    lane.provides.remove(paths::REPLAY);
    dag.add::<Ground>(&format!("{prefix}ground"), &p.ground, lane)?;
    dag.add::<Fuse>(&format!("{prefix}fuse"), fuse, lane)?;
    Ok(())
}

/// What plan's `retention` column says for these fusion parameters.
fn retention(f: &sstg_stages::fuse::Params) -> String {
    format!("min_support={} or best>={}", f.min_support, f.keep_single_confidence)
}

/// The evaluation of a plan lane (its studies run as their own stage).
fn evaluate_params() -> sstg_eval::evaluate::Params {
    sstg_eval::evaluate::Params { studies: false, ..Default::default() }
}

/// The navigable space of `p`'s main lane.
fn main_space(p: &Pipeline, world: Option<&Src>, captures: &Src) -> Result<Space> {
    use sstg_stages::navspace::NavSource;
    Ok(match (world, p.capture.as_ref().and_then(|c| c.nav.as_deref())) {
        (Some(w), _) => Space { kind: NavKind::World, inputs: vec![(paths::WORLD, w.clone())] },
        (None, Some(spec)) => match NavSource::parse(spec)? {
            NavSource::Map(f) => Space { kind: NavKind::Map, inputs: vec![("nav", Src::Path(f))] },
            NavSource::Capture(c) => Space { kind: NavKind::Capture, inputs: vec![("nav", Src::Path(c))] },
            NavSource::World(d) => Space { kind: NavKind::World, inputs: vec![(paths::WORLD, Src::Path(d))] },
        },
        (None, None) => Space { kind: NavKind::Capture, inputs: vec![("nav", captures.clone())] },
    })
}

/// The DAG of `p`.
pub fn build(p: &Pipeline) -> Result<Dag> {
    if let Some(m) = &p.maintenance {
        return maintenance(p, m);
    }
    let mut dag = Dag::default();
    let world = p.world.as_ref().map(|w| world_src(&mut dag, "world", w)).transpose()?;
    let captures = if let Some(c) = &p.capture {
        Src::Path(c.path.clone())
    } else {
        let w = world.clone().ok_or_else(|| Error::Spec("the survey needs [world]".into()))?;
        let mut lane = Lane::new(Space { kind: NavKind::World, inputs: Vec::new() }).with(paths::WORLD, w);
        let id = dag.add::<Survey>("survey", &p.survey, &mut lane)?;
        out(&id, paths::CAPTURES)
    };
    let mut lane = Lane::new(main_space(p, world.as_ref(), &captures)?).with(paths::CAPTURES, captures);
    if let Some(w) = &world {
        lane.provides.insert(paths::WORLD.to_owned(), w.clone());
    }
    let topology = dag.add::<Topology>("topology", &p.topology, &mut lane)?;
    let ingest = dag.add::<Ingest>("ingest", &p.ingest, &mut lane)?;
    mapping(&mut dag, "", p, &mut lane, (&p.detect, &p.fuse))?;
    dag.expose_all::<Ingest>(&ingest);
    dag.expose(Port::table::<sstg_tables::edges::EdgeRow>().name(), &topology);
    dag.expose_all::<Detect>("detect");
    dag.expose_all::<Ground>("ground");
    dag.expose_all::<Fuse>("fuse");
    dag.world.clone_from(&world);

    // Planning and evaluation need episodes, which only the embedded world has.
    if world.is_none() {
        return finish(dag, p);
    }
    let episodes = dag.add::<Episodes>("episodes", &sstg_eval::episodes::NoParams {}, &mut lane)?;
    dag.expose_all::<Episodes>(&episodes);
    let planned = crate::spec::policies(&p.plan.variants)?;
    let mut raw_geodesics = None;
    for (name, fused) in [("raw", false), ("fused", true)] {
        let policies: Vec<plan::Policy> =
            planned.iter().filter(|x| x.representation.fusion() == fused).cloned().collect();
        if policies.is_empty() {
            continue;
        }
        let names: Vec<String> = policies.iter().map(|x| x.name.clone()).collect();
        // The raw lane never reads clusters, so its rows must not name fusion's parameters either.
        let retention = if fused { retention(&p.fuse) } else { "not fused".into() };
        let mut branch = lane.clone();
        // The fused lane ranks the same residual candidates the raw lane measured (fusion-aware backups).
        if let Some(g) = &raw_geodesics {
            branch.provides.insert(paths::GEODESICS.to_owned(), Src::clone(g));
        }
        let plan_id = dag.add::<plan::Plan>(
            &format!("plan.{name}"),
            &plan::Params { policies, retention, lane: "main".into() },
            &mut branch,
        )?;
        if !fused {
            raw_geodesics = Some(out(&plan_id, paths::GEODESICS));
        }
        dag.expose(Port::table::<sstg_tables::visits::VisitRow>().name(), &plan_id);
        let verify_variants: Vec<String> = p.verify.variants.iter().filter(|v| names.contains(v)).cloned().collect();
        if !verify_variants.is_empty() {
            if let Some(f) = &p.replay.verify {
                branch.provides.insert(paths::REPLAY.to_owned(), Src::Path(f.clone()));
            }
            let params = verify::Params { variants: verify_variants, ..p.verify.clone() };
            let id = dag.add::<verify::Verify>(&format!("verify.{name}"), &params, &mut branch)?;
            dag.expose_all::<verify::Verify>(&id);
        }
        let eval = dag.add::<Evaluate>(&format!("evaluate.{name}"), &evaluate_params(), &mut branch)?;
        dag.expose_all::<Evaluate>(&eval);
    }
    if p.evaluate.studies {
        let studies = dag.add::<Studies>("studies", &p.evaluate.study, &mut lane.clone())?;
        dag.expose_all::<Studies>(&studies);
    }
    controls(&mut dag, p)?;
    finish(dag, p)
}

/// Table 5's controls: each a lane from survey to single-shot scores on the controls world.
fn controls(dag: &mut Dag, p: &Pipeline) -> Result<()> {
    if p.controls.is_empty() {
        return Ok(());
    }
    let cw = p.controls_world.clone().unwrap_or_default();
    let world = world_src(dag, "controls.world", &cw)?;
    let space = Space { kind: NavKind::World, inputs: vec![(paths::WORLD, world.clone())] };
    let mut base = Lane::new(space).with(paths::WORLD, world);
    dag.add::<Episodes>("controls.episodes", &sstg_eval::episodes::NoParams {}, &mut base)?;
    for c in &p.controls {
        let fov = c.fov_deg.unwrap_or(p.survey.fov_deg);
        let pose_noise = c.pose_noise.unwrap_or(p.survey.pose_noise);
        let survey = crate::spec::SurveySection { fov_deg: fov, pose_noise, ..p.survey.clone() };
        // One survey per camera and pose error: `fov120`, `fov120.drift0p0002-0-0`.
        let tag = if pose_noise.is_off() {
            format!("fov{fov}")
        } else {
            let n = format!("{}-{}-{}", pose_noise.drift_per_m, pose_noise.drift_per_rad, pose_noise.loop_closure_m);
            format!("fov{fov}.drift{}", n.replace('.', "p"))
        };
        let mut lane = base.clone();
        dag.add::<Survey>(&format!("controls.survey.{tag}"), &survey, &mut lane)?;
        let detect = c.detect.clone().unwrap_or_else(|| p.detect.clone());
        let fuse = c.fuse.clone().unwrap_or_else(|| p.fuse.clone());
        // The survey, topology and ingest of one camera are shared by every control that uses it.
        dag.add::<Topology>("controls.topology", &p.topology, &mut lane)?;
        dag.add::<Ingest>(&format!("controls.ingest.{tag}"), &p.ingest, &mut lane)?;
        let prefix = format!("control.{}.", c.name);
        mapping(dag, &prefix, p, &mut lane, (&detect, &fuse))?;
        let policies: Vec<plan::Policy> = crate::spec::policies(&["camera_node".into(), "raw".into(), "fused".into()])?
            .into_iter()
            .map(|x| plan::Policy { name: format!("{}/{}", c.name, x.name), ..x })
            .collect();
        let params = plan::Params { policies, retention: retention(&fuse), lane: c.name.clone() };
        dag.add::<plan::Plan>(&format!("{prefix}plan"), &params, &mut lane)?;
        let eval = dag.add::<Evaluate>(&format!("{prefix}evaluate"), &evaluate_params(), &mut lane)?;
        dag.expose_all::<Evaluate>(&eval);
    }
    Ok(())
}

/// The `nodes` setting of a re-survey of fraction `f`.
fn resurvey_nodes(f: f64) -> String {
    if f >= 1.0 { "all".into() } else { format!("{f}") }
}

/// A map-maintenance study: the world (W) and its rearranged copy (W2); the first survey of W; re-surveys of
/// W2 at each fraction of the first survey's places; then one lane per map, each from ingest to evaluation on
/// W2's episodes: `stale` (survey 1), `updated-<f>` (survey 1 + the re-survey of fraction f, gathered into one
/// capture of two surveys per scene) and `fresh` (the full re-survey alone). Every lane maps and plans on W2's
/// navigable space, as a robot returning to the changed house would; the simulated detector answers each view
/// with the house of its survey's epoch.
fn maintenance(p: &Pipeline, m: &MaintenanceSection) -> Result<Dag> {
    let mut dag = Dag::default();
    let w = p.world.as_ref().ok_or_else(|| Error::Spec("[maintenance] needs [world]".into()))?;
    let before = world_src(&mut dag, "world", w)?;
    let nowhere = || Lane::new(Space { kind: NavKind::World, inputs: Vec::new() });
    let rearranged =
        dag.add::<Rearrange>("rearrange", &m.rearrange(), &mut nowhere().with(paths::WORLD, before.clone()))?;
    let after = out(&rearranged, paths::WORLD);
    let first_survey = SurveySection { nodes: "all".into(), epoch: 0, ..p.survey.clone() };
    let first = dag.add::<Survey>("survey", &first_survey, &mut nowhere().with(paths::WORLD, before.clone()))?;
    let first = out(&first, paths::CAPTURES);

    let space = Space { kind: NavKind::World, inputs: vec![(paths::WORLD, after.clone())] };
    let mut base = Lane::new(space).with(paths::WORLD, after.clone());
    let topology = dag.add::<Topology>("topology", &p.topology, &mut base)?;
    dag.expose(Port::table::<sstg_tables::edges::EdgeRow>().name(), &topology);
    let episodes = dag.add::<Episodes>("episodes", &sstg_eval::episodes::NoParams {}, &mut base)?;
    dag.expose_all::<Episodes>(&episodes);
    let changes = dag.add::<sstg_eval::changes::Changes>("changes", &sstg_eval::episodes::NoParams {}, &mut base)?;
    dag.expose_all::<sstg_eval::changes::Changes>(&changes);
    dag.world = Some(after.clone());

    let mut lanes: Vec<(CostLane, Src)> =
        vec![(CostLane { lane: "stale".into(), resurvey: None, reuses_first: true }, first.clone())];
    let mut full = None;
    for &f in &m.resurvey {
        let survey = SurveySection { nodes: resurvey_nodes(f), epoch: 0, ..p.survey.clone() };
        let id =
            dag.add::<Survey>(&format!("resurvey.{f:?}"), &survey, &mut nowhere().with(paths::WORLD, after.clone()))?;
        let again = out(&id, paths::CAPTURES);
        if f >= 1.0 {
            full = Some(again.clone());
        }
        let mut lane = nowhere().with(EARLIER, first.clone()).with(paths::CAPTURES, again);
        let gathered = dag.add::<Gather>(&format!("gather.{f:?}"), &sstg_stage_api::NoParams {}, &mut lane)?;
        lanes.push((
            CostLane { lane: format!("updated-{f:?}"), resurvey: Some(f), reuses_first: true },
            out(&gathered, paths::CAPTURES),
        ));
    }
    let full = if let Some(s) = full {
        s
    } else {
        let survey = SurveySection { nodes: "all".into(), epoch: 0, ..p.survey.clone() };
        let id = dag.add::<Survey>("resurvey.1.0", &survey, &mut nowhere().with(paths::WORLD, after.clone()))?;
        out(&id, paths::CAPTURES)
    };
    lanes.push((CostLane { lane: "fresh".into(), resurvey: Some(1.0), reuses_first: false }, full));

    let policies = crate::spec::policies(&m.variants)?;
    let mut cost_inputs = Vec::new();
    for (cost, captures) in &lanes {
        let name = &cost.lane;
        let mut lane = base.clone().with(paths::CAPTURES, captures.clone());
        let ingest = dag.add::<Ingest>(&format!("{name}.ingest"), &p.ingest, &mut lane)?;
        let prefix = format!("{name}.");
        mapping(&mut dag, &prefix, p, &mut lane, (&p.detect, &p.fuse))?;
        let named: Vec<plan::Policy> =
            policies.iter().map(|x| plan::Policy { name: format!("{name}/{}", x.name), ..x.clone() }).collect();
        let params = plan::Params { policies: named, retention: retention(&p.fuse), lane: name.clone() };
        dag.add::<plan::Plan>(&format!("{prefix}plan"), &params, &mut lane)?;
        let eval = dag.add::<Evaluate>(&format!("{prefix}evaluate"), &evaluate_params(), &mut lane)?;
        dag.expose_all::<Evaluate>(&eval);
        cost_inputs.push((cost.input("views"), out(&ingest, Port::table::<sstg_tables::views::ViewRow>().name())));
        cost_inputs.push((
            cost.input("responses"),
            out(&format!("{prefix}detect"), Port::table::<sstg_tables::responses::ResponseRow>().name()),
        ));
    }
    let params = CostsParams { lanes: lanes.iter().map(|(c, _)| c.clone()).collect() };
    let mut costs_lane = nowhere();
    costs_lane.provides.extend(cost_inputs);
    let costs = dag.add::<Costs>("costs", &params, &mut costs_lane)?;
    dag.expose_all::<Costs>(&costs);
    finish(dag, p)
}

fn finish(mut dag: Dag, p: &Pipeline) -> Result<Dag> {
    let mut lane = Lane::new(Space { kind: NavKind::World, inputs: Vec::new() }).with(paths::RUN, Src::Run);
    // The tables read the run directory; every part of every table it shows is an input too (`<table>#<part>`,
    // the family the stage declares), so the key changes with them.
    for (table, nodes) in &dag.exposed {
        for (i, n) in nodes.iter().enumerate() {
            lane.provides.insert(format!("{table}#{i}"), Src::Out(n.clone(), table));
        }
    }
    let tables = TablesParams::new(&p.outputs.tables);
    let tables = if p.maintenance.is_some() { tables.only(&["m1_"]) } else { tables };
    dag.add::<Tables>("tables", &tables, &mut lane)?;
    // The figures are drawn from the evaluator's outcomes and the maps; a run without outcomes has none to draw.
    // The maps are drawn over the world's navigable space.
    if p.outputs.figures
        && dag.exposed.iter().any(|(t, _)| *t == "outcomes")
        && let Some(world) = dag.world.clone()
    {
        lane.space = Space { kind: NavKind::World, inputs: vec![(paths::WORLD, world)] };
        dag.add::<Figures>("figures", &sstg_stage_api::NoParams {}, &mut lane)?;
    }
    // The example request is answered from the run's maps and episodes, over the world's navigable space.
    if p.outputs.example
        && dag.exposed.iter().any(|(t, _)| *t == "episodes")
        && let Some(world) = dag.world.clone()
    {
        lane.space = Space { kind: NavKind::World, inputs: vec![(paths::WORLD, world)] };
        dag.add::<Example>("example", &sstg_stage_api::NoParams {}, &mut lane)?;
    }
    Ok(dag)
}
