//! **verify** → `verdicts`: arrival verification of planned visits (REFERENCE.md §8). At each visit's STOP
//! pose a verifier looks at four fresh views (view 0 facing the object estimate) and answers whether the target
//! is visible, where, how confident, and whether the stop geometry is valid; the depth at the centre half of
//! its box decides whether the robot stands 0.25–2.5 m from it.
//!
//! Decision rules: `strict_dual_geometry` (the default: visible, confidence ≥ 0.75, depth in range, and the
//! verifier's geometry `valid`), `rgbd_only` (geometry from depth alone) and `visible_depth` (visible and depth
//! in range, no confidence test, as `arrival_evaluate --decision-policy visible_depth`). Backends implement
//! [`Verifier`]: `sim` (the world's verifier, rendering the arrival views), `replay` (recorded answers keyed
//! by candidate signature) and `openai` (the same rendered arrival views sent to a live chat-completions
//! endpoint; [`openai`]). A response is requested once per signature (scene, category, STOP and object
//! estimate rounded to 10 µm, source node, view and box), however many variants and rules visit it.

use std::collections::BTreeMap;
use std::sync::Arc;

use nalgebra::Point3;
use sstg_core::camera::NormBox;
use sstg_core::depth::{DepthView, central_box_median};
use sstg_tables::candidates::CandidateRow;
use sstg_tables::responses::Status;
use sstg_tables::verdicts::{DecisionRule, Geometry, VerdictRow};
use sstg_tables::visits::VisitRow;

use crate::backend::Backend;
use crate::detect::json::{Value, loads};
use crate::error::{Error, Result};
use sstg_stage_api::{Ctx, Input, Port, Report, Stage, bounded, paths};

pub mod answers;
mod replay;
mod sim;

pub use replay::ReplayVerifier;
pub use sim::SimVerifier;

pub mod openai;

/// Stage name.
pub const NAME: &str = <Verify as Stage>::NAME;
/// Stage version.
pub const VERSION: u32 = <Verify as Stage>::VERSION;

/// The stage.
pub struct Verify;

impl Stage for Verify {
    type Params = Params;
    type Error = Error;
    const NAME: &'static str = "verify";
    /// 2: the simulated verifier shares the detector's traits.
    /// 3: the simulated verifier's arrival views are rasterised.
    /// 4: the live `openai` backend (its endpoint and prompt parameters); sim and replay verdicts unchanged.
    /// 5: the simulated verifier shares the label most of the detector's views give; its arrival views' depth
    /// goes through the depth camera.
    /// 6: a wall feature the model takes for the target (a picture it calls a TV) confirms as one.
    const VERSION: u32 = 6;
    const ABOUT: &'static str =
        "Visits → verdicts: arrival verification (sim or replay) under strict_dual_geometry, rgbd_only, visible_depth";
    const OUTPUTS: &'static [Port] = &[Port::table::<VerdictRow>()];
    const NAV: bool = false;

    fn check(p: &Params) -> Result<()> {
        if p.backend == Backend::Openai {
            p.openai.check("verify.openai")?;
            openai::prompt(&p.prompt)?;
        }
        Ok(bounded("verify.scale", p.scale, (0.0, true), 1.0)?)
    }

    fn inputs(params: &Params) -> Result<Vec<Input>> {
        let mut v = vec![Input::table::<VisitRow>(), Input::table::<CandidateRow>()];
        v.extend(params.backend.inputs(&[paths::WORLD]));
        if params.backend == Backend::Openai {
            // The live verifier looks at the world's arrival views.
            v.push(Input::path(paths::WORLD));
        }
        Ok(v)
    }

    fn run(params: &Params, ctx: &Ctx<'_>) -> Result<Report> {
        let (visits, candidates): (Vec<VisitRow>, Vec<CandidateRow>) = (ctx.read()?, ctx.read()?);
        let looks_at = match params.backend {
            Backend::Sim | Backend::Openai => paths::WORLD,
            Backend::Replay => paths::REPLAY,
        };
        let mut live = None;
        let inner: Box<dyn Verifier> = match params.backend {
            Backend::Sim => Box::new(
                SimVerifier::new(&params.profile, params.seed, params.scale, ctx.path(looks_at)?)?
                    .tuned(params.tuning)?,
            ),
            Backend::Replay => Box::new(ReplayVerifier::open(ctx.path(looks_at)?)?),
            Backend::Openai => {
                let v = Arc::new(openai::OpenAiVerifier::new(
                    &params.openai,
                    &params.prompt,
                    params.scale,
                    ctx.path(looks_at)?,
                    Some(&ctx.answers.clone().unwrap_or_else(|| ctx.out.to_path_buf()).join("chat-answers")),
                )?);
                live = Some(v.clone());
                Box::new(SharedVerifier(v))
            }
        };
        // Answers are kept per candidate across runs when the runner keeps a cache and knows what the backend
        // looks at: the key is the backend, its parameters and the digest of the world or the recorded answers.
        let cache = match (&ctx.answers, ctx.digests.get(looks_at)) {
            (Some(root), Some(digest)) => {
                let mut key = serde_json::json!({
                    "backend": params.backend, "profile": params.profile, "seed": params.seed,
                    "scale": params.scale, "input": digest, "version": VERSION, "tuning": params.tuning,
                });
                if params.backend == Backend::Openai {
                    key["endpoint"] = serde_json::json!(params.openai.answer_key());
                    key["prompt"] = serde_json::json!(params.prompt);
                }
                Some(answers::CachedVerifier::new(inner.as_ref(), root, &key.to_string()))
            }
            _ => None,
        };
        let verifier: &dyn Verifier = cache.as_ref().map_or(inner.as_ref(), |c| c as &dyn Verifier);
        let o = match &live {
            Some(v) => rayon::ThreadPoolBuilder::new()
                .num_threads(v.concurrency())
                .build()
                .map_err(|e| Error::Internal(format!("starting the request threads: {e}")))?
                .install(|| run(&visits, &candidates, verifier, params))?,
            None => run(&visits, &candidates, verifier, params)?,
        };
        let mut r = Report::default();
        if let Some(v) = &live {
            let (failed, sent) = v.failures();
            r.figure("http_requests", sent as usize);
            r.figure("requests_failed", failed.len());
            r.incomplete = !failed.is_empty();
            r.notes.extend(failed.iter().take(20).map(|f| format!("request failed: {f}")));
        }
        ctx.put(&mut r, &o.verdicts)?;
        let accepted = o.verdicts.iter().filter(|v| v.accept).count();
        r.figure("accepted", accepted);
        if let Some(c) = &cache {
            r.figure("candidates_verified", c.misses());
            r.figure("candidates_from_answer_cache", c.hits());
        }
        r.summary = format!(
            "verify ({}): {} verdicts ({accepted} accepted) from {} candidates verified once each ({} visits reused \
             an answer)",
            inner.name(),
            o.verdicts.len(),
            o.requests,
            o.reused,
        );
        Ok(r)
    }
}
/// The verifier's prompt version (the authors' `strict_v1`).
pub const PROMPT_VERSION: &str = "gpt54-arrival-verifier-reference-rgbd-v1";
/// Confidence needed to accept.
pub const MIN_CONFIDENCE: f64 = 0.75;
/// Depth range that counts as arrived, metres.
pub const DEPTH_RANGE_M: (f64, f64) = (0.25, 2.5);

/// Parameters.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// `sim`, `replay` or `openai` (a live endpoint looking at the world's arrival views).
    pub backend: Backend,
    /// Simulated verifier profile: `gpt54`, `mimo` or `qwen3b` (the detector's model: it shares its traits).
    pub profile: String,
    /// Seed of the simulated verifier.
    pub seed: u64,
    /// Resolution scale of the 640×640 arrival camera (sim).
    pub scale: f64,
    /// Plan variants to verify.
    pub variants: Vec<String>,
    /// Decision rules; each gives verdicts under the variant `<variant>+verify:<rule>`.
    pub rules: Vec<DecisionRule>,
    /// The live endpoint (`backend = "openai"`).
    pub openai: crate::chat::ChatParams,
    /// The arrival prompt's version (`pipelines/prompts/<version>.txt`), for `backend = "openai"`.
    pub prompt: String,
    /// Multipliers on the simulated model's free knobs (`sim`; the same as `detect.tuning`, whose traits the
    /// verifier shares; all 1 by default).
    #[serde(skip_serializing_if = "sstg_world::detector::Tuning::is_default")]
    pub tuning: sstg_world::detector::Tuning,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            backend: Backend::Sim,
            profile: "gpt54".into(),
            seed: 0,
            scale: 0.25,
            variants: vec!["raw_top3_sep3".into(), "fusion_aware_top3_sep2".into()],
            rules: vec![DecisionRule::StrictDualGeometry, DecisionRule::RgbdOnly, DecisionRule::VisibleDepth],
            openai: crate::chat::ChatParams { max_tokens: 900, ..crate::chat::ChatParams::default() },
            prompt: "sstg-arrival-v1".into(),
            tuning: sstg_world::detector::Tuning::default(),
        }
    }
}

/// The verified variant name for `base` under `rule`.
pub fn verified_variant(base: &str, rule: &str) -> String {
    format!("{base}+verify:{rule}")
}

/// The plan variant and rule of a verified variant name.
pub fn split_verified(name: &str) -> Option<(&str, &str)> {
    name.split_once("+verify:")
}

/// What the verifier said, parsed (`parse_output`).
#[derive(Debug, Clone, PartialEq)]
pub struct Answer {
    /// `bool(target_visible)`, false when the returned category is another one.
    pub visible: bool,
    /// `valid`, `invalid` or `uncertain`.
    pub geometry: Geometry,
    /// Clamped to [0, 1]; NaN counts as 0.
    pub confidence: f64,
    /// The view and box, when valid.
    pub view_box: Option<(u32, [f64; 4])>,
}

fn truthy(v: Option<&Value>) -> bool {
    match v {
        None | Some(Value::Null | Value::Bool(false)) => false,
        Some(Value::Bool(true)) => true,
        Some(Value::Int(i)) => *i != 0,
        Some(Value::Float(f)) => *f != 0.0,
        Some(Value::Str(s)) => !s.is_empty(),
        Some(Value::List(l)) => !l.is_empty(),
        Some(Value::Dict(d)) => !d.is_empty(),
    }
}

fn number(v: &Value) -> Option<f64> {
    match v {
        Value::Bool(b) => Some(f64::from(u8::from(*b))),
        Value::Int(i) => Some(*i as f64),
        Value::Float(f) => Some(*f),
        Value::Str(s) => s.trim().parse().ok(),
        _ => None,
    }
}

/// The authors' arrival `parse_output(raw, expected)`; `Err` when there is no JSON object or it is not an
/// object, or the confidence is not a number.
pub fn parse_answer(raw: &str, expected: &str) -> Result<Answer, String> {
    let cleaned = raw.trim().replace("```json", "").replace("```", "");
    let (Some(a), Some(b)) = (cleaned.find('{'), cleaned.rfind('}')) else {
        return Err("no JSON object in the verifier's answer".into());
    };
    if b < a {
        return Err("no JSON object in the verifier's answer".into());
    }
    let data = loads(&cleaned[a..=b]).map_err(|e| format!("not JSON: {e}"))?;
    if !matches!(data, Value::Dict(_)) {
        return Err(format!("the JSON is a {}, not an object", data.type_name()));
    }
    let mut visible = truthy(data.get("target_visible"));
    let geometry = match data.get("stop_geometry") {
        Some(Value::Str(s)) if !s.is_empty() => s.to_lowercase(),
        Some(v) if truthy(Some(v)) => match v {
            Value::Bool(true) => "true".into(),
            _ => "other".into(),
        },
        _ => "uncertain".into(),
    };
    let geometry = geometry.parse::<Geometry>().unwrap_or(Geometry::Uncertain);
    let confidence = match data.get("confidence") {
        c if !truthy(c) => 0.0,
        Some(v) => number(v).ok_or_else(|| format!("confidence {v:?} is not a number"))?,
        None => 0.0,
    };
    let confidence = if confidence.is_nan() { 0.0 } else { confidence.clamp(0.0, 1.0) };
    match data.get("target_category") {
        None | Some(Value::Null) => {}
        Some(Value::Str(s)) if s == expected => {}
        Some(_) => visible = false,
    }
    let view = data.get("view_index").and_then(|v| match v {
        Value::Int(i) => Some(*i),
        Value::Float(f) if f.is_finite() => Some(f.trunc() as i128),
        Value::Bool(b) => Some(i128::from(*b)),
        Value::Str(s) => s.trim().parse().ok(),
        _ => None,
    });
    let bbox = match data.get("bbox_norm") {
        Some(Value::List(xs)) if xs.len() == 4 => {
            let v: Option<Vec<f64>> = xs.iter().map(number).collect();
            v.map(|v| [v[0], v[1], v[2], v[3]])
        }
        _ => None,
    };
    let view_box = match (view, bbox) {
        (Some(view), Some(mut b)) if (0..=3).contains(&view) => {
            let max = b[1..].iter().fold(b[0], |m, &v| if v > m { v } else { m });
            if max > 1.0 && b.iter().all(|v| (0.0..=1000.0).contains(v)) {
                b = b.map(|v| v / 1000.0);
            }
            NormBox::new(b[0], b[1], b[2], b[3]).ok().map(|_| (view as u32, b))
        }
        _ => None,
    };
    Ok(Answer { visible, geometry, confidence, view_box })
}

/// The checks of one answer (the authors' `checks` dict).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(clippy::struct_excessive_bools, reason = "four independent checks, named as the authors name them")]
pub struct Checks {
    /// Target visible (and the right category).
    pub visible: bool,
    /// Confidence ≥ 0.75.
    pub confidence: bool,
    /// Depth in [0.25, 2.5] m.
    pub depth: bool,
    /// The verifier said the geometry is valid.
    pub geometry: bool,
}

/// Whether `rule` accepts.
pub fn decide(rule: DecisionRule, c: &Checks) -> bool {
    match rule {
        DecisionRule::StrictDualGeometry => c.visible && c.confidence && c.depth && c.geometry,
        DecisionRule::RgbdOnly => c.visible && c.confidence && c.depth,
        DecisionRule::VisibleDepth => c.visible && c.depth,
        DecisionRule::Visible => c.visible,
    }
}

/// What a verifier returns for one candidate.
#[derive(Debug, Clone)]
pub struct Response {
    /// `ok`, `request_error` or `missing`.
    pub status: Status,
    /// Raw answer.
    pub raw: Option<String>,
    /// Depth per arrival view, metres, with its size (sim), or one recorded depth (replay).
    pub depth: Depth,
}

/// Arrival depth.
#[derive(Debug, Clone)]
pub enum Depth {
    /// Four views' depth images (width, height, row-major metres).
    Views(u32, u32, Vec<Vec<f32>>),
    /// A depth already measured.
    Measured(Option<f64>),
}

/// One candidate to verify.
#[derive(Debug, Clone, PartialEq)]
pub struct Request {
    /// Scene.
    pub scene_id: String,
    /// Expected category.
    pub category: String,
    /// STOP position.
    pub stop: Point3<f64>,
    /// Object estimate.
    pub object: Point3<f64>,
    /// The signature responses are cached by.
    pub signature: String,
}

/// A verifier backend.
pub trait Verifier: Sync {
    /// The `backend` column.
    fn name(&self) -> String;
    /// Looks at the candidate.
    fn verify(&self, request: &Request) -> Result<Response>;
}

/// A verifier shared with the stage (which reads its counts afterwards).
struct SharedVerifier(Arc<openai::OpenAiVerifier>);

impl Verifier for SharedVerifier {
    fn name(&self) -> String {
        self.0.name()
    }

    fn verify(&self, request: &Request) -> Result<Response> {
        self.0.verify(request)
    }
}

fn round5(x: f64) -> f64 {
    (x * 1e5).round() / 1e5
}

/// The signature of a candidate (`tools/reuse_arrival_cache.py`'s fields).
pub fn signature(
    scene: &str,
    category: &str,
    stop: &Point3<f64>,
    object: &Point3<f64>,
    source: Option<&CandidateRow>,
) -> String {
    let src = source.map_or_else(String::new, |c| {
        format!("|node {} view {} box {:.5},{:.5}", c.node_id, c.view_index, round5(c.center_u), round5(c.center_v))
    });
    format!(
        "{scene}|{category}|stop {:.5},{:.5},{:.5}|object {:.5},{:.5},{:.5}{src}",
        round5(stop.x),
        round5(stop.y),
        round5(stop.z),
        round5(object.x),
        round5(object.y),
        round5(object.z)
    )
}

/// Table and counts.
#[derive(Debug, Clone, Default)]
pub struct Output {
    /// `verdicts`.
    pub verdicts: Vec<VerdictRow>,
    /// Distinct candidates verified.
    pub requests: usize,
    /// Visits whose candidate had been verified already.
    pub reused: usize,
}

/// The arrival depth the rules check: the central-box median of the answer's view, or the depth already
/// measured.
fn arrival_depth(depth: &Depth, answer: &Answer) -> Option<f64> {
    match depth {
        Depth::Measured(d) => *d,
        Depth::Views(w, h, views) => {
            let (view, b) = answer.view_box?;
            let img = views.get(view as usize)?;
            let dv = DepthView::new(*w as usize, *h as usize, img).ok()?;
            central_box_median(&dv, &NormBox::new(b[0], b[1], b[2], b[3]).ok()?).map(f64::from)
        }
    }
}

/// `response` with its depth images reduced to the one depth [`run`] would measure for `category`: what a
/// per-candidate answer cache stores (a few bytes instead of four depth images). [`run`] gives the same
/// verdicts for either.
pub fn measured(response: &Response, category: &str) -> Response {
    let depth = match &response.depth {
        Depth::Measured(d) => *d,
        views @ Depth::Views(..) => response
            .raw
            .as_deref()
            .and_then(|raw| parse_answer(raw, category).ok())
            .and_then(|a| arrival_depth(views, &a)),
    };
    Response { status: response.status, raw: response.raw.clone(), depth: Depth::Measured(depth) }
}

/// One response read against the arrival checks.
#[derive(Debug, Clone)]
pub struct Judged {
    /// `ok`, or why there is no answer (`parse_error`, `request_error`, `missing`).
    pub status: Status,
    /// The parsed answer.
    pub answer: Option<Answer>,
    /// The depth in the answer's box, metres.
    pub depth: Option<f64>,
    /// The four checks.
    pub checks: Checks,
}

impl Judged {
    /// Whether `rule` accepts.
    pub fn accepts(&self, rule: DecisionRule) -> bool {
        self.status == Status::Ok && decide(rule, &self.checks)
    }
}

/// Reads `response` for `category`: the answer parsed, the depth in its box, the checks.
pub fn judge(response: &Response, category: &str) -> Judged {
    let parsed = response.raw.as_deref().map(|raw| parse_answer(raw, category));
    let (status, answer) = match (response.status, parsed) {
        (Status::Ok, Some(Ok(a))) => (Status::Ok, Some(a)),
        (Status::Ok, Some(Err(_))) => (Status::ParseError, None),
        (s, _) => (s, None),
    };
    let depth = answer.as_ref().and_then(|a| arrival_depth(&response.depth, a));
    let checks = Checks {
        visible: answer.as_ref().is_some_and(|a| a.visible),
        confidence: answer.as_ref().is_some_and(|a| a.confidence >= MIN_CONFIDENCE),
        depth: depth.is_some_and(|d| (DEPTH_RANGE_M.0..=DEPTH_RANGE_M.1).contains(&d)),
        geometry: answer.as_ref().is_some_and(|a| a.geometry == Geometry::Valid),
    };
    Judged { status, answer, depth, checks }
}

/// Verifies the reachable visits of `params.variants` under each rule.
pub fn run(
    visits: &[VisitRow],
    candidates: &[CandidateRow],
    verifier: &dyn Verifier,
    params: &Params,
) -> Result<Output> {
    use rayon::prelude::*;
    let by_id: BTreeMap<(&str, u32), &CandidateRow> =
        candidates.iter().map(|c| ((c.scene_id.as_str(), c.candidate_id), c)).collect();
    let mut todo: Vec<(&VisitRow, Request)> = Vec::new();
    for v in visits.iter().filter(|v| v.reachable && params.variants.contains(&v.variant)) {
        let source = v.candidate_id.and_then(|id| by_id.get(&(v.scene_id.as_str(), id)).copied());
        let stop = Point3::new(v.stop_x_m, v.stop_y_m, v.stop_z_m);
        let object = source
            .and_then(|c| Some(Point3::new(c.object_x_m?, c.object_y_m?, c.object_z_m?)))
            .unwrap_or_else(|| stop + nalgebra::Vector3::new(v.stop_yaw_rad.cos(), v.stop_yaw_rad.sin(), 0.0));
        let signature = signature(&v.scene_id, &v.category, &stop, &object, source);
        todo.push((v, Request { scene_id: v.scene_id.clone(), category: v.category.clone(), stop, object, signature }));
    }
    let mut unique: BTreeMap<&str, &Request> = BTreeMap::new();
    for (_, r) in &todo {
        unique.entry(r.signature.as_str()).or_insert(r);
    }
    let list: Vec<&Request> = unique.values().copied().collect();
    let answers: Vec<Result<Response>> = list.par_iter().map(|r| verifier.verify(r)).collect();
    let mut responses: BTreeMap<&str, Response> = BTreeMap::new();
    for (r, a) in list.iter().zip(answers) {
        responses.insert(r.signature.as_str(), a?);
    }
    let backend = verifier.name();
    let mut out = Output { requests: list.len(), reused: todo.len() - list.len(), ..Default::default() };
    for (v, r) in &todo {
        let Judged { status, answer, depth, checks } = judge(&responses[r.signature.as_str()], &r.category);
        for rule in &params.rules {
            out.verdicts.push(VerdictRow {
                scene_id: v.scene_id.clone(),
                variant: verified_variant(&v.variant, rule.as_str()),
                episode_key: v.episode_key.clone(),
                rank: v.rank,
                backend: backend.clone(),
                status,
                signature: r.signature.clone(),
                target_visible: checks.visible,
                stop_geometry: answer.as_ref().map_or(Geometry::Uncertain, |a| a.geometry),
                confidence: answer.as_ref().map_or(0.0, |a| a.confidence),
                view_index: answer.as_ref().and_then(|a| a.view_box.map(|(v, _)| v)),
                depth_m: depth,
                check_confidence: checks.confidence,
                check_depth: checks.depth,
                check_geometry: checks.geometry,
                decision_rule: *rule,
                accept: status == Status::Ok && decide(*rule, &checks),
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The authors' `tests/test_arrival_verifier.py`: the accept shape with 0–1000 coordinates, and a wrong
    /// returned category.
    #[test]
    fn arrival_parser_accept_shape_and_1000_coordinates() {
        let raw = r#"{"target_category":"sofa","target_visible":true,"stop_geometry":"valid","view_index":0,"bbox_norm":[100,200,900,800],"confidence":0.94,"reason_code":"confirmed"}"#;
        let a = parse_answer(raw, "sofa").unwrap();
        assert!(a.visible);
        assert_eq!(a.view_box, Some((0, [0.1, 0.2, 0.9, 0.8])));
        assert_eq!((a.geometry.as_str(), a.confidence), ("valid", 0.94));
        let raw = raw.replace("\"sofa\"", "\"chair\"");
        assert!(!parse_answer(&raw, "bed").unwrap().visible);
    }

    #[test]
    fn python_truthiness_and_clamping() {
        let a = parse_answer(r#"{"target_visible":"false","stop_geometry":"VALID","confidence":1.7}"#, "bed").unwrap();
        assert!(a.visible, "bool(\"false\") is True");
        assert_eq!((a.geometry.as_str(), a.confidence), ("valid", 1.0));
        let a = parse_answer(r#"{"target_visible":0,"stop_geometry":"maybe","confidence":null}"#, "bed").unwrap();
        assert!(!a.visible);
        assert_eq!((a.geometry.as_str(), a.confidence), ("uncertain", 0.0));
        let a = parse_answer(r#"{"target_visible":true,"view_index":5,"bbox_norm":[0.1,0.1,0.2,0.2]}"#, "bed").unwrap();
        assert_eq!(a.view_box, None, "view 5 drops the box");
        assert!(parse_answer("no", "bed").is_err());
    }

    /// The authors' `test_arrival_evaluator_can_reparse_cached_signals`: a cached decision with accept false,
    /// visible true and depth 0.9: the cached rule says no, visible and visible_depth say yes; at 3.0 m
    /// visible_depth says no.
    #[test]
    fn decision_rules_reread_the_same_signals() {
        let c = Checks { visible: true, confidence: false, depth: (0.25..=2.5).contains(&0.9), geometry: false };
        let rule = |s: &str| s.parse::<DecisionRule>().unwrap();
        assert!(!decide(rule("strict_dual_geometry"), &c));
        assert!(decide(rule("visible"), &c));
        assert!(decide(rule("visible_depth"), &c));
        let far = Checks { depth: (0.25..=2.5).contains(&3.0), ..c };
        assert!(!decide(rule("visible_depth"), &far));
        let all = Checks { visible: true, confidence: true, depth: true, geometry: false };
        assert!(decide(rule("rgbd_only"), &all) && !decide(rule("strict_dual_geometry"), &all));
        assert!("lenient".parse::<DecisionRule>().is_err());
    }
}
