//! **detect** → `responses`, `detections`: one detector request per topology node over its four views,
//! the raw answer recorded unchanged, and every item of it parsed by the parser version named in the row.
//!
//! Backends implement [`Detector`]:
//! * [`sim::SimDetector`]: the embedded world's simulated detector (profiles `gpt54`, `mimo`, `qwen3b`), which
//!   reads the capture's simulation-only semantic images and the world's objects. It is the only code in the
//!   mapping lane that sees either.
//! * [`replay::ReplayDetector`]: recorded answers in JSON Lines (`{"scene_id", "node_id", "model",
//!   "prompt_version", "raw"}`, optional `latency_s`, `error`), how a user brings GPT-5.4 or Qwen answers.
//! * [`openai::OpenAiDetector`]: a live chat-completions endpoint (vLLM, SGLang, llama.cpp, Ollama, hosted
//!   services): the node's four views from `frames` with the grounding prompt, through the answer cache
//!   ([`crate::chat`]); `sstg stage detect --export-replay F` writes its answers as replay JSON Lines.
//!
//! Parsing always re-runs from the raw text, so a parser change needs no new requests.

pub mod json;
pub mod local;
pub mod openai;
pub mod parser;
pub mod replay;
pub mod sim;

use std::collections::BTreeMap;

use sstg_tables::detections::DetectionRow;
use sstg_tables::responses::{ResponseRow, Status as ResponseStatus};
use sstg_tables::views::ViewRow;

use crate::backend::Backend;
use crate::error::{Error, Result};
use parser::{Item, PARSER_VERSION};
use sstg_stage_api::{Ctx, Input, Port, Report, Stage, paths};

/// Stage name.
pub const NAME: &str = <Detect as Stage>::NAME;
/// Stage version.
pub const VERSION: u32 = <Detect as Stage>::VERSION;

/// The stage.
pub struct Detect;

impl Stage for Detect {
    type Params = Params;
    type Error = Error;
    const NAME: &'static str = "detect";
    /// 2: the simulated detector's correlated errors and the gpt54/mimo/qwen3b profiles.
    /// 3: `responses` carries `prompt_tokens` and `completion_tokens`; the live `openai` backend.
    /// 4: several surveys: the simulated detector answers each view with the house of its epoch, and keeps its
    /// answers by content; one survey's output unchanged.
    /// 5: the simulated detector's errors arise from mechanisms (`sstg_world::detector::MODEL_VERSION` 2).
    /// 6: … and its localisation from the view (`MODEL_VERSION` 3).
    /// 7: … and phantoms in rooms (`MODEL_VERSION` 4). Every bump of the simulated model's version
    /// bumps this one (a test checks the two move together).
    /// 8: … and wall features taken for objects (`MODEL_VERSION` 5); `layout` (the 2×2 panorama, with wrong-tile
    /// boxes) and `tuning`.
    const VERSION: u32 = 8;
    const ABOUT: &'static str =
        "Views → responses, detections (backend sim, replay or openai; parser bbox-norm-or-1000-v2)";
    const OUTPUTS: &'static [Port] = &[Port::table::<ResponseRow>(), Port::table::<DetectionRow>()];
    const NAV: bool = false;

    fn check(params: &Params) -> Result<()> {
        check_categories(params)?;
        if params.backend == Backend::Openai {
            params.openai.check("detect.openai")?;
            let prompt = openai::prompt(&params.prompt)?;
            if prompt.layout != params.layout {
                return Err(Error::BadInput(format!(
                    "detect.prompt {:?} is written for the {:?} layout, and detect.layout is {:?}: use detect.prompt = \
                     {:?}",
                    params.prompt,
                    prompt.layout,
                    params.layout,
                    openai::PROMPTS.iter().find(|p| p.layout == params.layout).map_or("", |p| p.version)
                )));
            }
        }
        if params.backend != Backend::Replay {
            // What the model is sent decides what its answer looks like, hence the parser.
            let panorama_parser = params.parser == local::PANORAMA_VERSION;
            if panorama_parser != (params.layout == sstg_world::detector::Layout::Panorama2x2) {
                return Err(Error::BadInput(format!(
                    "detect.layout {:?} with detect.parser {:?}: the 2×2 panorama's answers are read by {} and four \
                     views' by {PARSER_VERSION}; set both (layout = \"panorama2x2\" with parser = \"{}\", or the \
                     defaults)",
                    params.layout,
                    params.parser,
                    local::PANORAMA_VERSION,
                    local::PANORAMA_VERSION
                )));
            }
        }
        Ok(())
    }

    fn inputs(params: &Params) -> Result<Vec<Input>> {
        let mut v = vec![Input::table::<ViewRow>()];
        if params.backend == Backend::Openai {
            v.push(Input::table::<sstg_tables::frames::FrameRow>());
        }
        v.extend(params.backend.inputs(&[paths::WORLD, paths::CAPTURES]));
        Ok(v)
    }

    fn run(params: &Params, ctx: &Ctx<'_>) -> Result<Report> {
        let views: Vec<ViewRow> = ctx.read()?;
        let detector: Box<dyn Detector> = match params.backend {
            Backend::Sim => Box::new(
                sim::SimDetector::new(
                    &params.profile,
                    params.seed,
                    ctx.path(paths::WORLD)?,
                    ctx.path(paths::CAPTURES)?,
                    ctx.answers.as_ref().map(|a| a.join("sim-answers")).as_deref(),
                )?
                .tuned(params.tuning, params.layout)?,
            ),
            Backend::Replay => Box::new(replay::ReplayDetector::open(ctx.path(paths::REPLAY)?)?),
            Backend::Openai => Box::new(
                openai::OpenAiDetector::new(
                    &params.openai,
                    &params.prompt,
                    params.layout,
                    ctx.path(<sstg_tables::frames::FrameRow as sstg_tables::Table>::NAME)?,
                    Some(&ctx.answers.clone().unwrap_or_else(|| ctx.out.to_path_buf()).join("chat-answers")),
                )?
                .with_categories(&params.categories),
            ),
        };
        ctx.progress.message(&format!("{} views", views.len()));
        let o = run(&views, detector.as_ref(), params)?;
        let mut r = Report::default();
        ctx.put(&mut r, &o.responses)?;
        ctx.put(&mut r, &o.detections)?;
        r.count("responses", &o.response_statuses);
        r.count("detections", &o.statuses);
        r.notes.clone_from(&o.notes);
        r.incomplete = params.backend == Backend::Openai
            && o.response_statuses.get(ResponseStatus::RequestError.as_str()).is_some_and(|n| *n > 0);
        r.details.push(format!("responses: {}", r.counts_line("responses")));
        r.details.push(format!("detections: {}", r.counts_line("detections")));
        r.summary = format!(
            "detect ({}): {} responses, {} detections ({} kept)",
            params.backend_label(),
            o.responses.len(),
            o.detections.len(),
            o.statuses.get(parser::statuses::OK.as_str()).copied().unwrap_or(0),
        );
        Ok(r)
    }
}

/// The authors' prompt version for the 4-view grounding request.
pub const PROMPT_VERSION: &str = "peterai-gpt-rgbd-grounding-v2-variable-resolution";

/// Parameters.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// `sim` or `replay`.
    pub backend: Backend,
    /// Simulated detector profile: `gpt54` (like GPT-5.4), `mimo` (MiMo-v2.5) or `qwen3b` (Qwen2.5-VL-3B).
    pub profile: String,
    /// Seed of the simulated detector.
    pub seed: u64,
    /// Parser: `bbox-norm-or-1000-v2` (GPT-5.4, MiMo) or `qwen-panorama-v1` (local Qwen, 90° camera).
    pub parser: String,
    /// The `backend` column; empty: `sim-<profile>`, `replay` or `openai`.
    pub label: String,
    /// The live endpoint (`backend = "openai"`).
    pub openai: crate::chat::ChatParams,
    /// The grounding prompt's version (`pipelines/prompts/<version>.txt`), for `backend = "openai"`.
    pub prompt: String,
    /// Multipliers on the simulated detector's free knobs (`sim`; all 1 by default, the documented profiles;
    /// set `verify.tuning` to the same, as `sstg bench perception --sensitivity` does).
    #[serde(skip_serializing_if = "sstg_world::detector::Tuning::is_default")]
    pub tuning: sstg_world::detector::Tuning,
    /// How a node's views reach the model (`sim`, `openai`): `views` (four images, the default) or
    /// `panorama2x2` (one 1280×720 image tiling them 2×2, as the paper's local Qwen lane is sent; read with
    /// parser `qwen-panorama-v1`, and for `openai` the prompt `sstg-grounding-panorama-v1`).
    #[serde(skip_serializing_if = "sstg_world::detector::Layout::is_views")]
    pub layout: sstg_world::detector::Layout,
    /// The categories the model is asked for and the parser keeps: the paper's six by default. A robot's own
    /// (`["chair", "toy"]`) need a backend that can see them (`replay` or `openai`, not `sim`) and, for `openai`,
    /// a prompt that lists them (`{categories}` in its text: `sstg-grounding-open-v1`).
    #[serde(skip_serializing_if = "is_benchmark_vocabulary")]
    pub categories: Vec<String>,
}

#[allow(clippy::ptr_arg)] // serde's signature
fn is_benchmark_vocabulary(categories: &Vec<String>) -> bool {
    sstg_core::categories::is_benchmark_vocabulary(categories)
}

impl Default for Params {
    fn default() -> Self {
        Self {
            backend: Backend::Sim,
            profile: "gpt54".into(),
            seed: 0,
            parser: PARSER_VERSION.into(),
            label: String::new(),
            openai: crate::chat::ChatParams::default(),
            prompt: "sstg-grounding-v1".into(),
            tuning: sstg_world::detector::Tuning::default(),
            layout: sstg_world::detector::Layout::Views,
            categories: sstg_core::categories::benchmark_vocabulary(),
        }
    }
}

impl Params {
    /// The `backend` column value.
    pub fn backend_label(&self) -> String {
        if !self.label.is_empty() {
            return self.label.clone();
        }
        match self.backend {
            Backend::Sim => format!("sim-{}", self.profile),
            Backend::Replay | Backend::Openai => self.backend.as_str().to_owned(),
        }
    }
}

/// One answer of a detector.
#[derive(Debug, Clone, PartialEq)]
pub struct Answer {
    /// The raw text; `None` when the request failed or was never made.
    pub raw: Option<String>,
    /// Why there is no usable answer.
    pub error: Option<String>,
    /// `ok`, `request_error` or `missing` (a parse error is found by the stage).
    pub status: ResponseStatus,
    /// Model name.
    pub model: String,
    /// Prompt version.
    pub prompt_version: String,
    /// Seconds the request took.
    pub latency_s: Option<f64>,
    /// Prompt tokens, when the endpoint reported usage.
    pub prompt_tokens: Option<u32>,
    /// Completion tokens, when reported.
    pub completion_tokens: Option<u32>,
}

/// A detector backend.
pub trait Detector: Sync {
    /// Answers for one node, given its views (in view order).
    fn respond(&self, scene: &str, node_id: u32, views: &[&ViewRow]) -> Result<Answer>;
    /// Things the backend noticed that are not per-node (unused recorded lines, ...).
    fn notes(&self) -> Vec<String> {
        Vec::new()
    }
    /// Every node of `scene` has been answered: what the backend loaded for it can go. Nodes are asked for
    /// scene by scene, so a backend holds one scene at a time.
    fn release(&self, _scene: &str) {}
    /// The `backend` column the answers themselves name (a replay of an exported live run), used when
    /// `label` is not set.
    fn label(&self) -> Option<String> {
        None
    }
    /// Requests to have in flight at once, for a backend that waits on the network (else the CPU threads).
    fn concurrency(&self) -> Option<usize> {
        None
    }
}

/// Tables and counts.
#[derive(Debug, Clone, Default)]
pub struct Output {
    /// `responses`.
    pub responses: Vec<ResponseRow>,
    /// `detections`.
    pub detections: Vec<DetectionRow>,
    /// Items by status.
    pub statuses: BTreeMap<String, usize>,
    /// Responses by status.
    pub response_statuses: BTreeMap<String, usize>,
    /// Backend notes.
    pub notes: Vec<String>,
}

/// `detect.categories`: labels, no repeats, and a backend and prompt that can use a vocabulary of their own.
fn check_categories(params: &Params) -> Result<()> {
    let list = &params.categories;
    let bad = |why: String| Err(Error::BadInput(format!("detect.categories {list:?}: {why}")));
    if list.is_empty() {
        return bad("expected at least one category".into());
    }
    if let Some(c) = list.iter().find(|c| !sstg_core::categories::is_label(c)) {
        return bad(format!("{c:?} is not a label (1–40 lower-case letters, digits and _, e.g. \"toy\")"));
    }
    if let Some(c) = list.iter().enumerate().find_map(|(i, c)| list[..i].contains(c).then_some(c)) {
        return bad(format!("{c:?} is listed twice"));
    }
    if sstg_core::categories::is_benchmark_vocabulary(list) {
        return Ok(());
    }
    match params.backend {
        Backend::Sim => {
            bad("the simulated detector sees the six benchmark categories only; a vocabulary of your own needs \
             detect.backend = \"replay\" (recorded answers) or \"openai\" (a live model)"
                .into())
        }
        Backend::Openai if !openai::prompt(&params.prompt)?.text.contains(openai::CATEGORIES_SLOT) => bad(format!(
            "detect.prompt {:?} names the six benchmark categories; use a prompt with {} in its text, such as \
             \"sstg-grounding-open-v1\"",
            params.prompt,
            openai::CATEGORIES_SLOT
        )),
        _ => Ok(()),
    }
}

/// Parses `raw` with the parser `version`, keeping the six benchmark categories.
pub fn parse_with(version: &str, raw: &str) -> Result<Result<Vec<Item>, String>> {
    parse_keeping(version, raw, &sstg_core::categories::benchmark_vocabulary())
}

/// Parses `raw` with the parser `version`, keeping `categories`.
pub fn parse_keeping(version: &str, raw: &str, categories: &[String]) -> Result<Result<Vec<Item>, String>> {
    let accepts = |c: &str| categories.iter().any(|k| k == c);
    match version {
        PARSER_VERSION => Ok(parser::parse_in(raw, &accepts)),
        local::PANORAMA_VERSION => Ok(local::parse_panorama_in(raw, &accepts)),
        other => Err(Error::BadInput(format!(
            "detect.parser {other:?}: the parsers are {PARSER_VERSION} and {}",
            local::PANORAMA_VERSION
        ))),
    }
}

/// Runs `detector` on every node that has views, parsing with `params.parser`.
pub fn run(views: &[ViewRow], detector: &dyn Detector, params: &Params) -> Result<Output> {
    use rayon::prelude::*;
    let _ = parse_with(&params.parser, "{}")?; // an unknown parser fails before any request
    let mut by_node: BTreeMap<(&str, u32), Vec<&ViewRow>> = BTreeMap::new();
    for v in views {
        by_node.entry((v.scene_id.as_str(), v.node_id)).or_default().push(v);
    }
    for list in by_node.values_mut() {
        list.sort_by_key(|v| v.view_index);
    }
    let backend = if params.label.is_empty() {
        detector.label().unwrap_or_else(|| params.backend_label())
    } else {
        params.backend_label()
    };
    let keys: Vec<(&str, u32)> = by_node.keys().copied().collect();
    // Scene by scene (its nodes in parallel), so a backend that loads a scene holds one at a time.
    let mut answers: Vec<Result<Answer>> = Vec::with_capacity(keys.len());
    let pool = match detector.concurrency() {
        Some(n) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| Error::Internal(format!("starting {n} request threads: {e}")))?,
        ),
        None => None,
    };
    for scene_keys in keys.chunk_by(|a, b| a.0 == b.0) {
        let ask = || scene_keys.par_iter().map(|k| detector.respond(k.0, k.1, &by_node[k])).collect::<Vec<_>>();
        answers.extend(match &pool {
            Some(p) => p.install(ask),
            None => ask(),
        });
        detector.release(scene_keys[0].0);
    }
    let mut out = Output { notes: detector.notes(), ..Default::default() };
    for ((scene, node), answer) in keys.into_iter().zip(answers) {
        let a = answer?;
        let mut row = ResponseRow {
            scene_id: scene.to_owned(),
            node_id: node,
            backend: backend.clone(),
            model: a.model,
            prompt_version: a.prompt_version,
            parser_version: params.parser.clone(),
            status: a.status,
            raw: a.raw.clone(),
            error: a.error,
            latency_s: a.latency_s,
            prompt_tokens: a.prompt_tokens,
            completion_tokens: a.completion_tokens,
            detections_kept: 0,
            detections_rejected: 0,
        };
        if let Some(raw) = &a.raw {
            match parse_keeping(&params.parser, raw, &params.categories)? {
                Ok(items) => {
                    for (i, it) in items.iter().enumerate() {
                        *out.statuses.entry(it.status.as_str().to_owned()).or_default() += 1;
                        if it.status == parser::statuses::OK {
                            row.detections_kept += 1;
                        } else {
                            row.detections_rejected += 1;
                        }
                        out.detections.push(DetectionRow {
                            scene_id: scene.to_owned(),
                            node_id: node,
                            backend: backend.clone(),
                            det_index: i as u32,
                            status: it.status,
                            view_index: it.view_index,
                            category: it.category.clone(),
                            confidence: it.confidence,
                            x1: it.bbox.map(|b| b[0]),
                            y1: it.bbox.map(|b| b[1]),
                            x2: it.bbox.map(|b| b[2]),
                            y2: it.bbox.map(|b| b[3]),
                            scaled_from_1000: it.scaled_from_1000,
                        });
                    }
                }
                Err(why) => {
                    row.status = ResponseStatus::ParseError;
                    row.error = Some(why);
                }
            }
        }
        *out.response_statuses.entry(row.status.as_str().to_owned()).or_default() += 1;
        out.responses.push(row);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::{Backend, Params, check_categories, parse_keeping};

    /// A vocabulary of one's own: checked, sent in the open prompt, and kept by the parser.
    #[test]
    fn a_vocabulary_of_ones_own_is_checked_prompted_and_parsed() {
        let own = |backend, prompt: &str| Params {
            backend,
            prompt: prompt.into(),
            categories: vec!["chair".into(), "toy".into()],
            ..Params::default()
        };
        assert!(check_categories(&Params::default()).is_ok());
        assert!(check_categories(&own(Backend::Replay, "sstg-grounding-v1")).is_ok());
        assert!(check_categories(&own(Backend::Openai, "sstg-grounding-open-v1")).is_ok());
        let err = |p: &Params| check_categories(p).unwrap_err().to_string();
        assert!(err(&own(Backend::Openai, "sstg-grounding-v1")).contains("sstg-grounding-open-v1"));
        assert!(err(&own(Backend::Sim, "sstg-grounding-v1")).contains("simulated detector"));
        let twice =
            Params { categories: vec!["toy".into(), "toy".into()], backend: Backend::Replay, ..Params::default() };
        assert!(err(&twice).contains("listed twice"));
        let none = Params { categories: Vec::new(), ..Params::default() };
        assert!(err(&none).contains("at least one"));
        // The open prompt lists the categories; the benchmark's is sent as written.
        let open = super::openai::prompt("sstg-grounding-open-v1").unwrap().text;
        assert!(open.contains(super::openai::CATEGORIES_SLOT));
        assert!(!super::openai::prompt("sstg-grounding-v1").unwrap().text.contains(super::openai::CATEGORIES_SLOT));
        let raw =
            r#"{"detections":[{"view_index":0,"category":"toy","bbox_norm":[0.1,0.1,0.3,0.3],"confidence":0.9}]}"#;
        let status = |cats: &[String]| parse_keeping(super::PARSER_VERSION, raw, cats).unwrap().unwrap()[0].status;
        assert_eq!(status(&own(Backend::Replay, "").categories), super::parser::statuses::OK);
        assert_eq!(status(&sstg_core::categories::benchmark_vocabulary()), super::parser::statuses::CATEGORY);
        // The default list is left out of the stage's parameters, so the benchmark's cache keys are unchanged.
        let shown = serde_json::to_string(&Params::default()).unwrap();
        assert!(!shown.contains("categories"), "{shown}");
    }

    /// The stage cache keys a stage by its version, not by the simulated model's code: a new model version
    /// without a new stage version would serve the old model's answers from the cache.
    #[test]
    fn the_stage_version_moves_with_the_simulated_models() {
        assert_eq!(
            (super::VERSION, sstg_world::detector::MODEL_VERSION),
            (8, 5),
            "sstg_world::detector::MODEL_VERSION changed: bump Detect::VERSION too, then write both here"
        );
    }
}
