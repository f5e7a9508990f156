//! The service's routes: what each takes and answers (`assets/openapi.json` says the same to clients). A handler
//! turns a parsed request into a response and never panics on what a client sends: every problem is a 4xx that
//! names the field, the scene or the request.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use nalgebra::Point3;
use serde::Deserialize;
use serde_json::{Value, json};
use sstg_nav::NavMesh;
use sstg_stages::navspace::{NavSource, NavSpace};
use sstg_stages::plan;
use sstg_stages::request::{self, Synonyms};
use sstg_tables::detections::Status as DetectionStatus;
use sstg_tables::io::read_table;
use sstg_tables::nodes::NodeRow;
use sstg_tables::variants::Representation;
use sstg_tables::visits::VisitRow;

use crate::error::{Error, Result};
use crate::http::{Request, Response};
use crate::journal::Journal;
use crate::metrics::Metrics;
use crate::state::{self, Event, Goal, Leg, Pose, Record, State, Status};

mod arrival;
use arrival::Verifier;
pub use arrival::VerifierChoice;
use sstg_stages::verify as verification;
use sstg_stages::verify::openai::ViewsVerifier;
use sstg_stages::verify::{ReplayVerifier, SimVerifier};
use sstg_tables::verdicts::DecisionRule;

const PAGE: &str = include_str!("../../assets/index.html");
const OPENAPI: &str = include_str!("../../assets/openapi.json");
/// The most visits one request may ask for.
pub const MAX_K: u32 = 10;
/// The longest request text, characters.
const MAX_TEXT: usize = 200;

/// How the service is set up.
#[derive(Debug, Clone)]
pub struct Options {
    /// The run directory whose map it serves.
    pub run: PathBuf,
    /// The journal (default [`default_journal`]).
    pub journal: PathBuf,
    /// The phrase table.
    pub synonyms: Synonyms,
    /// The bearer token every API call must carry (`None`: none needed, loopback only).
    pub token: Option<String>,
    /// The one origin allowed to call from a browser (`None`: no CORS headers).
    pub cors: Option<String>,
    /// Navigable space (default: what the run recorded).
    pub nav: Option<String>,
    /// Who looks at arrival views.
    pub verifier: VerifierChoice,
    /// How a verifier's answer is turned into accept or reject.
    pub rule: DecisionRule,
    /// Who draws the maps.
    pub painter: Arc<dyn Painter>,
}

/// Draws the service's pictures: the binary gives the figures crate's semantic map and request picture, so this
/// crate stays clear of the SQL engine the figures crate sits on.
pub trait Painter: Send + Sync {
    /// A scene's semantic map, as PNG (`png`) or SVG bytes.
    fn scene(&self, run: &Path, scene: &str, space: &NavSpace, png: bool) -> std::result::Result<Vec<u8>, String>;
    /// A request's picture (ranked goals, legs, legend, scale bar), as PNG or SVG bytes.
    fn request(
        &self,
        answer: &request::Answer,
        representation: &str,
        png: bool,
    ) -> std::result::Result<Vec<u8>, String>;
}

impl std::fmt::Debug for dyn Painter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Painter")
    }
}

/// One scene's map, loaded once.
struct Scene {
    map: plan::Map,
    mesh: Arc<NavMesh>,
    categories: Vec<String>,
}

/// The state and its journal. Every change takes the journal's lock first and holds it while it appends, syncs and
/// applies, so the journal's order is the state's; readers take only the state's lock, and never wait on a sync.
struct Book {
    state: std::sync::RwLock<State>,
    journal: Mutex<Journal>,
}

impl Book {
    fn read(&self) -> std::result::Result<std::sync::RwLockReadGuard<'_, State>, Response> {
        self.state.read().map_err(|_| Response::error(500, "the state's lock was poisoned by a failed request"))
    }

    fn writer(&self) -> std::result::Result<std::sync::MutexGuard<'_, Journal>, Response> {
        self.journal.lock().map_err(|_| Response::error(500, "the journal's lock was poisoned by a failed request"))
    }

    /// Journals `event`, then applies it: a client hears of a change only once it is on disk. The caller holds the
    /// journal's lock (`writer`).
    fn commit(&self, journal: &mut Journal, event: Event) -> std::result::Result<(), Response> {
        let bytes = serde_json::to_vec(&event).map_err(|e| Response::error(500, &format!("encoding an event: {e}")))?;
        journal.append(&bytes).map_err(|e| Response::error(503, &format!("{e}; nothing was recorded")))?;
        let mut state = self
            .state
            .write()
            .map_err(|_| Response::error(500, "the state's lock was poisoned by a failed request"))?;
        state.apply(event).map_err(|e| Response::error(500, &format!("{e} (a bug in sstg)")))
    }
}

/// The service: a run's map, held in memory, and the interaction state.
pub struct Service {
    run: PathBuf,
    space: NavSpace,
    scenes: BTreeMap<String, Scene>,
    synonyms: Synonyms,
    book: Book,
    /// Its counters.
    pub metrics: Metrics,
    token: Option<String>,
    cors: Option<String>,
    pictures: Mutex<BTreeMap<String, Arc<Vec<u8>>>>,
    started: Instant,
    verifier: Verifier,
    rule: DecisionRule,
    painter: Arc<dyn Painter>,
}

/// What loading found, for the log.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// Scenes served.
    pub scenes: usize,
    /// Requests replayed from the journal.
    pub requests: usize,
    /// Of which still navigating.
    pub open: usize,
    /// Bytes of a final record cut short by a crash, cut off (and kept beside the journal).
    pub torn_bytes: u64,
    /// Where they began.
    pub torn_at: usize,
}

fn now_ms() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis() as u64)
}

/// Whether `s` may be a scene id (what a path segment may hold before the run is asked).
fn is_scene_id(s: &str) -> bool {
    !s.is_empty() && s.len() <= 128 && s.bytes().all(|b| b.is_ascii_alphanumeric() || b"._-".contains(&b))
}

impl Service {
    /// Loads the run's map (every scene's tables and navmesh) and replays the journal.
    pub fn open(options: &Options) -> Result<(Self, Loaded)> {
        let run = &options.run;
        if !run.join("nodes").is_dir() {
            return Err(Error::Setup(format!(
                "{} is not a run directory with a map (no nodes table); give the --out of `sstg run` or `sstg demo`",
                run.display()
            )));
        }
        let source = NavSource::given_or_recorded(options.nav.as_deref(), run)?.ok_or_else(|| {
            Error::Setup(format!(
                "{} records no navigable space (navspace.json); give --nav world:DIR|map:FILE|capture:PATH",
                run.display()
            ))
        })?;
        let verifier = match &options.verifier {
            VerifierChoice::None => Verifier::None,
            VerifierChoice::Sim { profile, seed } => {
                let NavSource::World(world) = &source else {
                    return Err(Error::Setup(format!(
                        "--verifier sim renders the embedded world, and {} is not a run of it; use --verifier \
                         openai or none",
                        run.display()
                    )));
                };
                Verifier::Sim(SimVerifier::new(profile, *seed, verification::Params::default().scale, world)?)
            }
            VerifierChoice::Replay { answers } => Verifier::Replay(ReplayVerifier::open(answers)?),
            VerifierChoice::Live { chat, prompt } => Verifier::Live(ViewsVerifier::new(chat, prompt)?),
        };
        let space = NavSpace::new(source);
        let nodes: Vec<NodeRow> = read_table(run, None)?;
        let mut ids: Vec<String> = nodes.iter().map(|n| n.scene_id.clone()).collect();
        ids.sort_unstable();
        ids.dedup();
        let mut scenes = BTreeMap::new();
        for id in ids {
            let map = plan::Map::read(run, &id)?;
            let mesh = space.mesh(&id)?;
            // Built now, not on the first request that needs a geodesic.
            let _ = mesh.corner_graph();
            let mut categories: Vec<String> = map
                .detections
                .iter()
                .filter(|d| d.status == DetectionStatus::Ok)
                .filter_map(|d| d.category.clone())
                .collect();
            categories.sort();
            categories.dedup();
            scenes.insert(id, Scene { map, mesh, categories });
        }
        let (journal, replay) = Journal::open(&options.journal)?;
        let mut state = State::default();
        for (i, r) in replay.records.iter().enumerate() {
            let event: Event = serde_json::from_slice(r).map_err(|e| {
                Error::Journal(format!("{}: record {} is not an event: {e}", options.journal.display(), i + 1))
            })?;
            state.apply(event)?;
        }
        let loaded = Loaded {
            scenes: scenes.len(),
            requests: state.len(),
            open: state.list(None).iter().filter(|r| r.status == Status::Navigating).count(),
            torn_bytes: replay.torn_bytes,
            torn_at: replay.whole_bytes,
        };
        let service = Self {
            run: run.clone(),
            space,
            scenes,
            synonyms: options.synonyms.clone(),
            book: Book { state: std::sync::RwLock::new(state), journal: Mutex::new(journal) },
            metrics: Metrics::default(),
            token: options.token.clone(),
            cors: options.cors.clone(),
            pictures: Mutex::new(BTreeMap::new()),
            started: Instant::now(),
            verifier,
            rule: options.rule,
            painter: options.painter.clone(),
        };
        Ok((service, loaded))
    }

    /// Answers one request: its route pattern (for the metrics) and the response.
    pub fn handle(&self, req: &Request) -> (&'static str, Response) {
        let (route, mut response) = self.route(req);
        if let Some(origin) = &self.cors {
            response = response.with("Access-Control-Allow-Origin", origin.clone()).with("Vary", "Origin".into());
        }
        (route, response)
    }

    fn authorised(&self, req: &Request) -> bool {
        let Some(token) = &self.token else { return true };
        let given = req.header("authorization").and_then(|h| h.strip_prefix("Bearer ")).unwrap_or("");
        // Compared in time that does not depend on where they differ.
        given.len() == token.len() && given.bytes().zip(token.bytes()).fold(0u8, |acc, (a, b)| acc | (a ^ b)) == 0
    }

    fn route(&self, req: &Request) -> (&'static str, Response) {
        let segs: Vec<&str> = req.path.trim_end_matches('/').split('/').skip(1).collect();
        let segs: Vec<&str> = if req.path == "/" { Vec::new() } else { segs };
        let method = req.method.as_str();
        let public = matches!(segs.as_slice(), [] | ["healthz" | "openapi.json" | "index.html"]);
        if method == "OPTIONS" {
            return ("OPTIONS", self.preflight());
        }
        if !public && !self.authorised(req) {
            let r = Response::error(401, "this server needs a bearer token: send Authorization: Bearer <token>")
                .with("WWW-Authenticate", "Bearer".into());
            return ("unauthorised", r);
        }
        let allow = |route: &'static str, allowed: &'static str| {
            (route, Response::error(405, &format!("{} takes {allowed}", req.path)).with("Allow", allowed.into()))
        };
        match (method, segs.as_slice()) {
            ("GET", [] | ["index.html"]) => ("GET /", Response::bytes(200, "text/html; charset=utf-8", PAGE.into())),
            ("GET", ["openapi.json"]) => {
                ("GET /openapi.json", Response::bytes(200, "application/json", OPENAPI.into()))
            }
            ("GET", ["healthz"]) => ("GET /healthz", self.health()),
            ("GET", ["metrics"]) => ("GET /metrics", self.prometheus()),
            ("GET", ["v1", "scenes"]) => ("GET /v1/scenes", self.list_scenes()),
            ("GET", ["v1", "scenes", id, "map"]) => ("GET /v1/scenes/{id}/map", self.scene_map(id, req)),
            ("POST", ["v1", "requests"]) => ("POST /v1/requests", self.create(req)),
            ("GET", ["v1", "requests"]) => ("GET /v1/requests", self.list_requests(req)),
            ("GET", ["v1", "requests", id]) => ("GET /v1/requests/{id}", self.get(id)),
            ("POST", ["v1", "requests", id, "arrival"]) => ("POST /v1/requests/{id}/arrival", self.arrival(id, req)),
            ("GET", ["v1", "requests", id, "map"]) => ("GET /v1/requests/{id}/map", self.request_map(id, req)),
            (
                _,
                []
                | ["index.html" | "openapi.json" | "healthz" | "metrics"]
                | ["v1", "scenes"]
                | ["v1", "scenes" | "requests", _, "map"]
                | ["v1", "requests", _],
            ) => allow("method not allowed", "GET"),
            (_, ["v1", "requests"]) => allow("method not allowed", "GET, POST"),
            (_, ["v1", "requests", _, "arrival"]) => allow("method not allowed", "POST"),
            _ => ("not found", Response::error(404, &format!("no such path: {}; see /openapi.json", req.path))),
        }
    }

    fn preflight(&self) -> Response {
        match &self.cors {
            Some(_) => Response::bytes(204, "text/plain", Vec::new())
                .with("Access-Control-Allow-Methods", "GET, POST, OPTIONS".into())
                .with("Access-Control-Allow-Headers", "Authorization, Content-Type".into())
                .with("Access-Control-Max-Age", "600".into()),
            None => Response::error(405, "cross-origin requests are off (start the server with --cors ORIGIN)"),
        }
    }

    fn health(&self) -> Response {
        let requests = self.book.read().map_or(0, |s| s.len());
        Response::json(
            200,
            // The run's name, not its path: this answer needs no token.
            &json!({"status": "ok", "run": self.run.file_name().map(|n| n.to_string_lossy().into_owned()), "scenes": self.scenes.len(),
                    "requests": requests, "uptime_s": self.started.elapsed().as_secs()}),
        )
    }

    fn prometheus(&self) -> Response {
        let (requests, open) = self
            .book
            .read()
            .map_or((0, 0), |s| (s.len(), s.list(None).iter().filter(|r| r.status == Status::Navigating).count()));
        let records = self.book.journal.lock().map_or(0, |j| j.appended());
        let text = self.metrics.render(&[
            ("sstg_requests", "Requests held (from the journal and since).", requests as f64),
            ("sstg_requests_open", "Requests whose robot is on its way to a goal.", open as f64),
            ("sstg_journal_appends", "Records appended to the journal since the start.", records as f64),
            ("sstg_scenes", "Scenes served.", self.scenes.len() as f64),
            ("sstg_uptime_seconds", "Seconds since the service started.", self.started.elapsed().as_secs_f64()),
        ]);
        Response::bytes(200, "text/plain; version=0.0.4; charset=utf-8", text.into_bytes())
    }

    fn scene(&self, id: &str) -> std::result::Result<&Scene, Response> {
        if !is_scene_id(id) {
            return Err(Response::error(400, &format!("scene id {id:?}: expected letters, digits, '.', '_', '-'")));
        }
        self.scenes.get(id).ok_or_else(|| {
            let known: Vec<&str> = self.scenes.keys().map(String::as_str).take(12).collect();
            let more = if self.scenes.len() > 12 { ", …" } else { "" };
            Response::error(404, &format!("no scene {id:?} in this run; it has {}{more}", known.join(", ")))
        })
    }

    fn list_scenes(&self) -> Response {
        let list: Vec<Value> = self
            .scenes
            .iter()
            .map(|(id, s)| {
                let (lo, hi) = s.mesh.bounds();
                let first = s.map.nodes.iter().min_by_key(|n| n.node_id);
                json!({
                    "scene_id": id, "categories": s.categories, "nodes": s.map.nodes.len(),
                    "candidates": s.map.candidates.len(), "clusters": s.map.clusters.len(),
                    "bounds": {"min": [lo.x, lo.y, lo.z], "max": [hi.x, hi.y, hi.z]},
                    "suggested_start": first.map(|n| json!({"x": n.x_m, "y": n.y_m, "z": n.z_m})),
                })
            })
            .collect();
        Response::json(200, &json!({"scenes": list}))
    }

    fn picture(&self, key: String, draw: impl FnOnce() -> Result<Vec<u8>>) -> Result<Arc<Vec<u8>>> {
        if let Some(p) = self.pictures.lock().ok().and_then(|m| m.get(&key).cloned()) {
            return Ok(p);
        }
        let bytes = Arc::new(draw()?);
        if let Ok(mut m) = self.pictures.lock() {
            if m.len() >= 256 {
                m.clear();
            }
            m.insert(key, bytes.clone());
        }
        Ok(bytes)
    }

    fn scene_map(&self, id: &str, req: &Request) -> Response {
        let scene = match self.scene(id) {
            Ok(s) => s,
            Err(r) => return r,
        };
        let format = req.param("format").unwrap_or("svg");
        if format == "geojson" {
            return match Self::geojson(id, scene) {
                Ok(v) => Response::bytes(200, "application/geo+json", serde_json::to_vec(&v).unwrap_or_default()),
                Err(e) => Response::error(500, &e.to_string()),
            };
        }
        let Some(content_type) = image_type(format) else {
            return Response::error(400, &format!("format {format:?}: expected svg, png or geojson"));
        };
        let drawn = self.picture(format!("scene {id} {format}"), || {
            self.painter.scene(&self.run, id, &self.space, format == "png").map_err(Error::Setup)
        });
        match drawn {
            Ok(bytes) => Response::bytes(200, content_type, bytes.as_ref().clone()),
            Err(e) => Response::error(500, &format!("drawing the map of {id}: {e}")),
        }
    }

    /// The route graph (Nav2 Route Server's GeoJSON) with the kept hypotheses as points.
    fn geojson(id: &str, scene: &Scene) -> Result<Value> {
        let text = sstg_stages::route_graph::geojson(id, &scene.map.nodes, &scene.map.edges)?;
        let mut doc: Value = serde_json::from_str(&text)
            .map_err(|e| Error::Setup(format!("the route graph of {id} is not JSON: {e}")))?;
        if let Some(features) = doc.get_mut("features").and_then(Value::as_array_mut) {
            for c in scene.map.clusters.iter().filter(|c| c.retained) {
                features.push(json!({
                    "type": "Feature",
                    "properties": {"kind": "hypothesis", "layer": "H^F", "cluster_id": c.cluster_id,
                                   "category": c.category, "q": c.q, "support": c.support,
                                   "stop": [c.stop_x_m, c.stop_y_m]},
                    "geometry": {"type": "Point", "coordinates": [c.object_x_m, c.object_y_m]},
                }));
            }
        }
        Ok(doc)
    }

    fn create(&self, req: &Request) -> Response {
        let body: NewRequest = match parse_body(req) {
            Ok(b) => b,
            Err(r) => return r,
        };
        let scene = match self.scene(&body.scene_id) {
            Ok(s) => s,
            Err(r) => return r,
        };
        let text = match (&body.text, &body.category) {
            (Some(t), None) | (None, Some(t)) => t.clone(),
            _ => return Response::error(422, "give one of \"text\" (e.g. \"find the sofa\") or \"category\""),
        };
        if text.trim().is_empty() || text.chars().count() > MAX_TEXT {
            return Response::error(422, &format!("\"text\": expected 1 to {MAX_TEXT} characters"));
        }
        if let Err(m) = body.start.check("start") {
            return Response::error(422, &m);
        }
        let policy = body.policy.as_deref().unwrap_or("fusion_aware");
        let Ok(
            representation @ (Representation::FusionAware
            | Representation::Fused
            | Representation::Raw
            | Representation::CameraNode),
        ) = policy.parse::<Representation>()
        else {
            return Response::error(
                422,
                &format!("\"policy\": {policy:?}; expected fusion_aware, fused, raw or camera_node"),
            );
        };
        let k = body.k.unwrap_or(3);
        if !(1..=MAX_K).contains(&k) {
            return Response::error(422, &format!("\"k\": {k}; expected 1 to {MAX_K}"));
        }
        let separation_m = body.separation_m.unwrap_or(2.0);
        if !(separation_m.is_finite() && (0.0..=50.0).contains(&separation_m)) {
            return Response::error(422, &format!("\"separation_m\": {separation_m}; expected 0 to 50 metres"));
        }
        let planned = match self.plan(scene, &body.scene_id, body.start, &text, representation, k, separation_m) {
            Ok(p) => p,
            Err(r) => return r,
        };
        let goals: Vec<Goal> = planned.visits.iter().map(goal_of).collect();
        let Some(first) = goals.first().cloned() else {
            return Response::error(422, "the plan has no goal");
        };
        let mut journal = match self.book.writer() {
            Ok(j) => j,
            Err(r) => return r,
        };
        let id = match self.book.read() {
            Ok(s) => state::request_id(s.len() + 1),
            Err(r) => return r,
        };
        let record = Record {
            id: id.clone(),
            scene_id: body.scene_id.clone(),
            text,
            category: planned.category.clone(),
            policy: representation.as_str().to_owned(),
            k,
            separation_m,
            start: Pose { x: planned.start.x, y: planned.start.y, z: planned.start.z, yaw_deg: body.start.yaw_deg },
            goals,
            legs: vec![Leg { goal: first, arrival: None }],
            status: Status::Navigating,
            created_ms: now_ms(),
        };
        if let Err(r) = self.book.commit(&mut journal, Event::Request { record }) {
            return r;
        }
        drop(journal);
        let record = self.book.read().ok().and_then(|s| s.get(&id).cloned());
        match record {
            Some(r) => Response::json(201, &request_json(&r)).with("Location", format!("/v1/requests/{id}")),
            None => Response::error(500, "the request was journalled but not kept (a bug in sstg)"),
        }
    }

    #[allow(clippy::too_many_arguments, reason = "the fields of one request, each checked by the caller")]
    fn plan(
        &self,
        scene: &Scene,
        scene_id: &str,
        start: Pose,
        text: &str,
        representation: Representation,
        k: u32,
        separation_m: f64,
    ) -> std::result::Result<request::Answer, Response> {
        let request = request::Request {
            scene: scene_id,
            start: (Point3::new(start.x, start.y, start.z), start.yaw_deg.to_radians()),
            text,
            representation,
            k,
            separation_m,
            synonyms: &self.synonyms,
        };
        request::answer(&scene.map, &self.space, &request).map_err(|e| match e {
            sstg_stages::Error::BadInput(m) => Response::error(422, &m),
            other => Response::error(500, &other.to_string()),
        })
    }

    fn record(&self, id: &str) -> std::result::Result<Record, Response> {
        if !state::is_request_id(id) {
            return Err(Response::error(400, &format!("request id {id:?}: expected r and six or more digits")));
        }
        let state = self.book.read()?;
        state.get(id).cloned().ok_or_else(|| Response::error(404, &format!("no request {id}")))
    }

    fn get(&self, id: &str) -> Response {
        match self.record(id) {
            Ok(r) => Response::json(200, &request_json(&r)),
            Err(r) => r,
        }
    }

    fn list_requests(&self, req: &Request) -> Response {
        let scene = req.param("scene_id");
        if let Some(s) = scene
            && let Err(r) = self.scene(s)
        {
            return r;
        }
        let status = match req.param("status") {
            None => None,
            Some(s) => match serde_json::from_value::<Status>(Value::String(s.to_owned())) {
                Ok(st) => Some(st),
                Err(_) => {
                    return Response::error(400, &format!("status {s:?}: expected navigating, accepted or exhausted"));
                }
            },
        };
        let limit = match req.param("limit").map(str::parse::<usize>) {
            None => None,
            Some(Ok(n)) if (1..=1000).contains(&n) => Some(n),
            Some(_) => return Response::error(400, "limit: expected 1 to 1000"),
        };
        let before = match req.param("before") {
            Some(id) if !state::is_request_id(id) => {
                return Response::error(400, &format!("before {id:?}: expected a request id"));
            }
            b => b,
        };
        let state = match self.book.read() {
            Ok(s) => s,
            Err(r) => return r,
        };
        let older = |r: &Record| before.is_none_or(|b| state::is_before(&r.id, b));
        let all: Vec<&Record> =
            state.list(scene).into_iter().filter(|r| status.is_none_or(|s| r.status == s) && older(r)).collect();
        let Some(limit) = limit else {
            return Response::json(200, &json!({"requests": all.into_iter().map(request_json).collect::<Vec<_>>()}));
        };
        // A page: the newest first, and whether older ones remain (ask again with before = the last id).
        let page: Vec<Value> = all.iter().rev().take(limit).map(|r| request_json(r)).collect();
        Response::json(200, &json!({"requests": page, "more": all.len() > limit}))
    }

    fn request_map(&self, id: &str, req: &Request) -> Response {
        let record = match self.record(id) {
            Ok(r) => r,
            Err(r) => return r,
        };
        let format = req.param("format").unwrap_or("svg");
        let Some(content_type) = image_type(format) else {
            return Response::error(400, &format!("format {format:?}: expected svg or png"));
        };
        let Some(scene) = self.scenes.get(&record.scene_id) else {
            return Response::error(404, &format!("request {id}'s scene is not in this run"));
        };
        // The request as first asked: the same words from the same start give the same goals.
        let key = format!("request {id} {format}");
        let drawn = self.picture(key, || {
            let representation: Representation = record.policy.parse().map_err(Error::Setup)?;
            let start = record.start;
            let planned = self
                .plan(scene, &record.scene_id, start, &record.text, representation, record.k, record.separation_m)
                .map_err(|r| Error::Setup(String::from_utf8_lossy(&r.body).into_owned()))?;
            self.painter.request(&planned, representation.as_str(), format == "png").map_err(Error::Setup)
        });
        match drawn {
            Ok(bytes) => Response::bytes(200, content_type, bytes.as_ref().clone()),
            Err(e) => Response::error(500, &format!("drawing request {id}: {e}")),
        }
    }
}

fn image_type(format: &str) -> Option<&'static str> {
    match format {
        "svg" => Some("image/svg+xml"),
        "png" => Some("image/png"),
        _ => None,
    }
}

fn status_word(s: Status) -> &'static str {
    match s {
        Status::Navigating => "navigating",
        Status::Accepted => "accepted",
        Status::Exhausted => "exhausted",
    }
}

/// A planned visit as a goal: `sstg nav --json` prints the same.
pub fn goal_of(v: &VisitRow) -> Goal {
    Goal {
        rank: v.rank,
        layer: v.layer.as_str().to_owned(),
        x: v.stop_x_m,
        y: v.stop_y_m,
        z: v.stop_z_m,
        yaw_deg: v.stop_yaw_rad.to_degrees(),
        score: v.score,
        support: v.support,
        leg_m: v.leg_m,
        candidate_id: v.candidate_id,
        cluster_id: v.cluster_id,
        node_id: v.node_id,
    }
}

/// A request as clients see it.
pub fn request_json(r: &Record) -> Value {
    let mut v = serde_json::to_value(r).unwrap_or(Value::Null);
    if let Some(leg) = r.legs.last().filter(|_| r.status == Status::Navigating) {
        v["current_goal"] = serde_json::to_value(&leg.goal).unwrap_or(Value::Null);
    }
    v
}

/// The body of `POST /v1/requests`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct NewRequest {
    scene_id: String,
    start: Pose,
    text: Option<String>,
    category: Option<String>,
    policy: Option<String>,
    k: Option<u32>,
    separation_m: Option<f64>,
}

impl Pose {
    fn check(&self, field: &str) -> std::result::Result<(), String> {
        let all = [self.x, self.y, self.z, self.yaw_deg];
        if all.iter().any(|v| !v.is_finite() || v.abs() > 1e6) {
            return Err(format!("\"{field}\": x, y, z and yaw_deg must be finite numbers (metres, degrees)"));
        }
        Ok(())
    }
}

fn parse_body<T: serde::de::DeserializeOwned>(req: &Request) -> std::result::Result<T, Response> {
    if let Some(t) = req.header("content-type")
        && !t.starts_with("application/json")
    {
        // Only JSON: a web page elsewhere cannot post JSON here without the browser asking first (CORS), which
        // keeps other sites' forms from making requests on a robot's loopback service.
        return Err(Response::error(
            415,
            &format!("Content-Type {t:?}: expected application/json (curl: -H 'Content-Type: application/json')"),
        ));
    }
    serde_json::from_slice(&req.body).map_err(|e| {
        let status = if e.is_syntax() || e.is_eof() { 400 } else { 422 };
        Response::error(status, &format!("body: {e}"))
    })
}

/// The default journal of a run: beside it, never inside it (a new `sstg run --out` replaces the run directory)
/// nor in the cache: `RUN.serve/journal`.
pub fn default_journal(run: &Path) -> PathBuf {
    let mut name = run.file_name().map_or_else(|| "run".into(), std::ffi::OsStr::to_os_string);
    name.push(".serve");
    run.with_file_name(name).join("journal")
}
