//! From a pipeline file to the stage DAG: which stages run, on what, and which of their tables the run shows.
//!
//! The main lane is `world → survey → ingest → detect → ground → fuse`, with `topology` beside `ingest` and the
//! evaluator's `episodes` from the world. Planning is split in two lanes so that a change to fusion leaves the
//! other alone: `plan.raw` (camera-node and raw variants, which never read clusters) and `plan.fused` (fused
//! and fusion-aware), each with its own `verify` and `evaluate`. The `studies` read only episodes, goals and
//! nodes. Each `[[control]]` adds its own survey (when its FoV differs), detection, grounding, fusion, plan and
//! evaluation on the controls world. Stage ids are the names `--explain`, the summary and `run.lock` use.

use std::path::PathBuf;

use sstg_stages::{plan, verify};

use crate::error::{Error, Result};
use crate::spec::{Pipeline, WorldSection};
use crate::work::Work;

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
    /// What it does.
    pub work: Work,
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

impl Dag {
    fn has(&self, id: &str) -> bool {
        self.nodes.iter().any(|n| n.id == id)
    }

    fn add(&mut self, id: &str, work: Work, inputs: Vec<(&str, Src)>, nav: Option<NavKind>) -> String {
        if !self.has(id) {
            let inputs = inputs.into_iter().map(|(k, v)| (k.to_owned(), v)).collect();
            self.nodes.push(Node { id: id.to_owned(), work, inputs, nav });
        }
        id.to_owned()
    }

    fn expose(&mut self, table: &'static str, node: &str) {
        match self.exposed.iter_mut().find(|(t, _)| *t == table) {
            Some((_, v)) => v.push(node.to_owned()),
            None => self.exposed.push((table, vec![node.to_owned()])),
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
fn world_src(dag: &mut Dag, id: &str, w: &WorldSection) -> Src {
    if let Some(d) = &w.dir {
        return Src::Path(d.clone());
    }
    let id = dag.add(id, Work::World(WorldSection { dir: None, ..w.clone() }), vec![], None);
    out(&id, "world")
}

/// The mapping lane's node ids.
struct Mapping {
    topology: String,
    ingest: String,
    detect: String,
    ground: String,
    fuse: String,
}

/// Inputs every mapping stage shares: the navigable space and where it is.
struct Space {
    kind: NavKind,
    inputs: Vec<(&'static str, Src)>,
}

impl Space {
    fn with(&self, mut more: Vec<(&'static str, Src)>) -> Vec<(&'static str, Src)> {
        for (k, v) in &self.inputs {
            if !more.iter().any(|(m, _)| m == k) {
                more.push((k, v.clone()));
            }
        }
        more
    }
}

/// The `ingest` stage of one survey.
fn ingest(dag: &mut Dag, id: &str, p: &Pipeline, world: Option<&Src>, captures: &Src, space: &Space) -> String {
    let mut inputs = vec![("captures", captures.clone())];
    if let Some(w) = world {
        inputs.push(("world", w.clone()));
    }
    dag.add(id, Work::Ingest(p.ingest.clone()), space.with(inputs), Some(space.kind))
}

/// Detection, grounding and fusion over one ingested survey.
#[allow(clippy::too_many_arguments)]
fn mapping(
    dag: &mut Dag,
    prefix: &str,
    p: &Pipeline,
    world: Option<&Src>,
    captures: &Src,
    space: &Space,
    (detect, fuse): (&sstg_stages::detect::Params, &sstg_stages::fuse::Params),
    (topology, ingest): (String, String),
) -> Result<Mapping> {
    let mut detect_inputs = vec![("views", out(&ingest, "views"))];
    match detect.backend.as_str() {
        "sim" => {
            let w = world.ok_or_else(|| {
                Error::Spec(
                    "detect.backend = \"sim\" is the embedded world's detector; with [capture] use \"replay\" and \
                     [replay] detect = FILE.jsonl"
                        .into(),
                )
            })?;
            detect_inputs.push(("world", w.clone()));
            detect_inputs.push(("captures", captures.clone()));
        }
        "replay" => {
            let f =
                p.replay.detect.clone().ok_or_else(|| {
                    Error::Spec("detect.backend = \"replay\" reads [replay] detect = FILE.jsonl".into())
                })?;
            detect_inputs.push(("responses", Src::Path(f)));
        }
        other => return Err(Error::Spec(format!("detect.backend {other:?}: the backends are sim and replay"))),
    }
    let detect = dag.add(&format!("{prefix}detect"), Work::Detect(detect.clone()), detect_inputs, None);
    let ground = dag.add(
        &format!("{prefix}ground"),
        Work::Ground(p.ground.clone()),
        space.with(vec![
            ("nodes", out(&ingest, "nodes")),
            ("views", out(&ingest, "views")),
            ("frames", out(&ingest, "frames")),
            ("detections", out(&detect, "detections")),
        ]),
        Some(space.kind),
    );
    let fuse = dag.add(
        &format!("{prefix}fuse"),
        Work::Fuse(fuse.clone()),
        space.with(vec![("candidates", out(&ground, "candidates"))]),
        Some(space.kind),
    );
    Ok(Mapping { topology, ingest, detect, ground, fuse })
}

/// What plan's `retention` column says for these fusion parameters.
fn retention(f: &sstg_stages::fuse::Params) -> String {
    format!("min_support={} or best>={}", f.min_support, f.keep_single_confidence)
}

fn plan_inputs(m: &Mapping, episodes: &str, fused: bool) -> Vec<(&'static str, Src)> {
    let mut v = vec![
        ("episodes", out(episodes, "episodes")),
        ("nodes", out(&m.ingest, "nodes")),
        ("edges", out(&m.topology, "edges")),
        ("detections", out(&m.detect, "detections")),
        ("candidates", out(&m.ground, "candidates")),
        ("views", out(&m.ingest, "views")),
    ];
    if fused {
        v.push(("clusters", out(&m.fuse, "clusters")));
    }
    v
}

fn evaluate_inputs(episodes: &str, plan: &str, verify: Option<&str>) -> Vec<(&'static str, Src)> {
    let mut v = vec![
        ("episodes", out(episodes, "episodes")),
        ("goals", out(episodes, "goals")),
        ("visits", out(plan, "visits")),
        ("variants", out(plan, "variants")),
    ];
    if let Some(vf) = verify {
        v.push(("verdicts", out(vf, "verdicts")));
    }
    v
}

/// The DAG of `p`.
pub fn build(p: &Pipeline) -> Result<Dag> {
    let mut dag = Dag::default();
    let world = p.world.as_ref().map(|w| world_src(&mut dag, "world", w));
    let captures = if let Some(c) = &p.capture {
        Src::Path(c.path.clone())
    } else {
        let w = world.clone().ok_or_else(|| Error::Spec("the survey needs [world]".into()))?;
        let id = dag.add("survey", Work::Survey(p.survey.clone()), vec![("world", w)], None);
        out(&id, "captures")
    };
    let space = match (&world, p.capture.as_ref().and_then(|c| c.nav.as_deref())) {
        (Some(w), _) => Space { kind: NavKind::World, inputs: vec![("world", w.clone())] },
        (None, Some(spec)) => match sstg_stages::navspace::NavSource::parse(spec)? {
            sstg_stages::navspace::NavSource::Map(f) => {
                Space { kind: NavKind::Map, inputs: vec![("nav", Src::Path(f))] }
            }
            sstg_stages::navspace::NavSource::Capture(c) => {
                Space { kind: NavKind::Capture, inputs: vec![("nav", Src::Path(c))] }
            }
            sstg_stages::navspace::NavSource::World(d) => {
                Space { kind: NavKind::World, inputs: vec![("world", Src::Path(d))] }
            }
        },
        (None, None) => Space { kind: NavKind::Capture, inputs: vec![("nav", captures.clone())] },
    };
    let topology = dag.add("topology", Work::Topology(p.topology), space.with(vec![]), Some(space.kind));
    let ingest_id = ingest(&mut dag, "ingest", p, world.as_ref(), &captures, &space);
    let m = mapping(&mut dag, "", p, world.as_ref(), &captures, &space, (&p.detect, &p.fuse), (topology, ingest_id))?;
    for t in ["scenes", "nodes", "views", "frames"] {
        dag.expose(t, &m.ingest);
    }
    dag.expose("edges", &m.topology);
    dag.expose("responses", &m.detect);
    dag.expose("detections", &m.detect);
    dag.expose("candidates", &m.ground);
    dag.expose("clusters", &m.fuse);
    dag.expose("cluster_members", &m.fuse);
    dag.world.clone_from(&world);

    // Planning and evaluation need episodes, which only the embedded world has.
    let Some(world) = world else { return Ok(finish(dag, p)) };
    let episodes = dag.add("episodes", Work::Episodes, vec![("world", world.clone())], None);
    dag.expose("episodes", &episodes);
    dag.expose("goals", &episodes);
    let planned = crate::spec::policies(&p.plan.variants)?;
    for (lane, fused) in [("raw", false), ("fused", true)] {
        let policies: Vec<plan::Policy> = planned
            .iter()
            .filter(|x| matches!(x.representation.as_str(), "fused" | "fusion_aware") == fused)
            .cloned()
            .collect();
        if policies.is_empty() {
            continue;
        }
        let names: Vec<String> = policies.iter().map(|x| x.name.clone()).collect();
        // The raw lane never reads clusters, so its rows must not name fusion's parameters either.
        let retention = if fused { retention(&p.fuse) } else { "not fused".into() };
        let mut inputs = plan_inputs(&m, &episodes, fused);
        // The fused lane ranks the same residual candidates the raw lane measured (fusion-aware backups).
        if fused && dag.has("plan.raw") {
            inputs.push(("geodesics", out("plan.raw", "geodesics")));
        }
        let plan_id = dag.add(
            &format!("plan.{lane}"),
            Work::Plan(plan::Params { policies, retention }),
            space.with(inputs),
            Some(space.kind),
        );
        dag.expose("visits", &plan_id);
        let verify_variants: Vec<String> = p.verify.variants.iter().filter(|v| names.contains(v)).cloned().collect();
        let verify_id = if verify_variants.is_empty() {
            None
        } else {
            let mut inputs = vec![("visits", out(&plan_id, "visits")), ("candidates", out(&m.ground, "candidates"))];
            match p.verify.backend.as_str() {
                "sim" => inputs.push(("world", world.clone())),
                "replay" => inputs.push((
                    "responses",
                    Src::Path(p.replay.verify.clone().ok_or_else(|| {
                        Error::Spec("verify.backend = \"replay\" reads [replay] verify = FILE.jsonl".into())
                    })?),
                )),
                other => return Err(Error::Spec(format!("verify.backend {other:?}: the backends are sim and replay"))),
            }
            let params = verify::Params { variants: verify_variants, ..p.verify.clone() };
            let id = dag.add(&format!("verify.{lane}"), Work::Verify(params), inputs, None);
            dag.expose("verdicts", &id);
            Some(id)
        };
        let eval = dag.add(
            &format!("evaluate.{lane}"),
            Work::Evaluate,
            space.with(evaluate_inputs(&episodes, &plan_id, verify_id.as_deref())),
            Some(space.kind),
        );
        dag.expose("outcomes", &eval);
        dag.expose("variants", &eval);
    }
    if p.evaluate.studies {
        let studies = dag.add(
            "studies",
            Work::Studies(p.evaluate.study.clone()),
            space.with(vec![
                ("episodes", out(&episodes, "episodes")),
                ("goals", out(&episodes, "goals")),
                ("nodes", out(&m.ingest, "nodes")),
            ]),
            Some(space.kind),
        );
        dag.expose("outcomes", &studies);
        dag.expose("variants", &studies);
    }
    controls(&mut dag, p)?;
    Ok(finish(dag, p))
}

/// Table 5's controls: each a lane from survey to single-shot scores on the controls world.
fn controls(dag: &mut Dag, p: &Pipeline) -> Result<()> {
    if p.controls.is_empty() {
        return Ok(());
    }
    let cw = p.controls_world.clone().unwrap_or_default();
    let world = world_src(dag, "controls.world", &cw);
    let space = Space { kind: NavKind::World, inputs: vec![("world", world.clone())] };
    let episodes = dag.add("controls.episodes", Work::Episodes, vec![("world", world.clone())], None);
    for c in &p.controls {
        let fov = c.fov_deg.unwrap_or(p.survey.fov_deg);
        let survey = crate::spec::SurveySection { fov_deg: fov, ..p.survey.clone() };
        let tag = format!("fov{fov}");
        let survey_id =
            dag.add(&format!("controls.survey.{tag}"), Work::Survey(survey), vec![("world", world.clone())], None);
        let captures = out(&survey_id, "captures");
        let detect = c.detect.clone().unwrap_or_else(|| p.detect.clone());
        let fuse = c.fuse.clone().unwrap_or_else(|| p.fuse.clone());
        // The survey, topology and ingest of one camera are shared by every control that uses it.
        let topology = dag.add("controls.topology", Work::Topology(p.topology), space.with(vec![]), Some(space.kind));
        let ingest_id = ingest(dag, &format!("controls.ingest.{tag}"), p, Some(&world), &captures, &space);
        let prefix = format!("control.{}.", c.name);
        let m = mapping(dag, &prefix, p, Some(&world), &captures, &space, (&detect, &fuse), (topology, ingest_id))?;
        let policies: Vec<plan::Policy> = crate::spec::policies(&["camera_node".into(), "raw".into(), "fused".into()])?
            .into_iter()
            .map(|x| plan::Policy { name: format!("{}/{}", c.name, x.name), ..x })
            .collect();
        let plan_id = dag.add(
            &format!("{prefix}plan"),
            Work::Plan(plan::Params { policies, retention: retention(&fuse) }),
            space.with(plan_inputs(&m, &episodes, true)),
            Some(space.kind),
        );
        let eval = dag.add(
            &format!("{prefix}evaluate"),
            Work::Evaluate,
            space.with(evaluate_inputs(&episodes, &plan_id, None)),
            Some(space.kind),
        );
        dag.expose("outcomes", &eval);
        dag.expose("variants", &eval);
    }
    Ok(())
}

fn finish(mut dag: Dag, p: &Pipeline) -> Dag {
    let mut inputs = vec![("run".to_owned(), Src::Run)];
    for (table, nodes) in &dag.exposed {
        for (i, n) in nodes.iter().enumerate() {
            inputs.push((format!("{table}#{i}"), Src::Out(n.clone(), table)));
        }
    }
    dag.nodes.push(Node { id: "tables".into(), work: Work::Tables(p.outputs.tables.clone()), inputs, nav: None });
    dag
}
