//! **plan** → `visits`, `variants`: for every episode (a start pose and a category, no goals) and every
//! policy variant, the ranked candidates the robot visits, with receding legs (REFERENCE.md §6).
//!
//! Representations: `camera_node` (the topology nodes scored by their detections, §10), `raw` (H^R, the
//! grounded candidates), `fused` (H^F, the retained cluster representatives) and `fusion_aware` (visit 1 from
//! H^F by (−Q, d), later visits from H^R by (−confidence, −support, d) at least `separation_m` from every
//! earlier visit; H^R fills every visit when H^F has nothing reachable). Single-target rows are K = 1.
//! Candidates unreachable from the start are never ranked. Legs recede: leg k starts at candidate k−1; an
//! unreachable leg is skipped (`reachable = false`) but keeps its rank.
//!
//! Distances are navmesh geodesics (the authors' code). `distance = "graph"` is the paper text's reading: the
//! shortest path on the topology graph between the nodes nearest each end, plus the straight hops to them.

use std::collections::{BTreeMap, BinaryHeap, HashMap};

use nalgebra::Point3;
use sstg_core::ranking::{RankInputs, RankingKey, compare_keys};
use sstg_nav::{Field, Location, NavMesh};
use sstg_tables::candidates::CandidateRow;
use sstg_tables::clusters::ClusterRow;
use sstg_tables::detections::DetectionRow;
use sstg_tables::edges::EdgeRow;
use sstg_tables::episodes::EpisodeRow;
use sstg_tables::nodes::NodeRow;
use sstg_tables::variants::{Distance, Policy as PolicyKind, Representation, Study, VariantRow};
use sstg_tables::visits::VisitRow;

use crate::error::{Error, Result};
use crate::navspace::NavSpace;
use sstg_stage_api::{Ctx, Input, Port, Report, Stage, bounded, paths};

/// Stage name.
pub const NAME: &str = <Plan as Stage>::NAME;

/// The file of the `geodesics` output (see [`Geodesics`]).
pub const GEODESICS_FILE: &str = "geodesics.bin";

/// The stage.
pub struct Plan;

impl Stage for Plan {
    type Params = Params;
    type Error = Error;
    const NAME: &'static str = "plan";
    /// 2: `visits.layer` and the `variants` vocabularies as enums; the variants' factors and lane.
    /// 3: geodesics from the corner graph (exact where polyanya was not).
    /// 4: reads `views` schema 2 (survey epochs); output unchanged.
    const VERSION: u32 = 4;
    const ABOUT: &'static str =
        "Episodes + maps → visits, variants: every policy of the paper (camera-node, raw, fused, Top-K, fusion-aware)";
    const OUTPUTS: &'static [Port] =
        &[Port::table::<VisitRow>(), Port::table::<VariantRow>(), Port::Path(paths::GEODESICS)];
    const NAV: bool = true;

    fn check(p: &Params) -> Result<()> {
        for policy in &p.policies {
            bounded(&format!("plan variant {} k_max", policy.name), f64::from(policy.k_max), (1.0, false), 100.0)?;
            bounded(&format!("plan variant {} separation_m", policy.name), policy.separation_m, (0.0, false), 100.0)?;
        }
        Ok(())
    }

    fn inputs(params: &Params) -> Result<Vec<Input>> {
        let mut v = vec![
            Input::table::<EpisodeRow>(),
            Input::table::<NodeRow>(),
            Input::table::<EdgeRow>(),
            Input::table::<DetectionRow>(),
            Input::table::<CandidateRow>(),
            Input::table::<sstg_tables::views::ViewRow>(),
            Input::path(paths::GEODESICS).optional(),
        ];
        // Only fused variants read the fused layer, so a change to fusion leaves a raw-only plan alone.
        if params.policies.iter().any(|p| p.representation.fusion()) {
            v.push(Input::table::<ClusterRow>());
        }
        Ok(v)
    }

    fn run(params: &Params, ctx: &Ctx<'_>) -> Result<Report> {
        let episodes: Vec<EpisodeRow> = ctx.read()?;
        let map = Map {
            nodes: ctx.read()?,
            edges: ctx.read()?,
            detections: ctx.read()?,
            candidates: ctx.read()?,
            clusters: ctx.read_optional()?,
        };
        // The field of view is the first view's (`fov_of`): only the first scene's views are read.
        let views_dir = ctx.path(<sstg_tables::views::ViewRow as sstg_tables::Table>::NAME)?;
        let views: Vec<sstg_tables::views::ViewRow> =
            match sstg_tables::io::partitions::<sstg_tables::views::ViewRow>(views_dir)?.first() {
                Some(first) => sstg_tables::io::read_table(views_dir, Some(first))?,
                None => ctx.read()?,
            };
        let inputs = map.inputs(&episodes, fov_of(&views));
        let known = if ctx.has(paths::GEODESICS) {
            let path = ctx.path(paths::GEODESICS)?.join(GEODESICS_FILE);
            let bytes = std::fs::read(&path).map_err(crate::error::io("reading", &path))?;
            Some(Geodesics::from_bytes(&bytes)?)
        } else {
            None
        };
        let o = run_with(&inputs, ctx.nav::<NavSpace>()?, params, known.as_ref())?;
        // The geodesics file (megabytes, for a later plan) is encoded and written beside the tables.
        let dir = ctx.output(paths::GEODESICS);
        let (tables, kept) = rayon::join(
            || -> Result<Report> {
                let mut r = Report::default();
                ctx.put(&mut r, &o.visits)?;
                ctx.put(&mut r, &o.variants)?;
                Ok(r)
            },
            || -> Result<()> {
                std::fs::create_dir_all(&dir).map_err(crate::error::io("creating", &dir))?;
                crate::write_atomic(&dir.join(GEODESICS_FILE), &o.geodesics.to_bytes())
            },
        );
        let mut r = tables?;
        kept?;
        r.figure("geodesic_calls", o.geodesic_calls);
        r.figure("geodesics_known", o.geodesics.len());
        r.summary = format!(
            "plan: {} variants, {} visits over {} episodes, {} geodesic queries",
            o.variants.len(),
            o.visits.len(),
            episodes.len(),
            o.geodesic_calls
        );
        sstg_core::drop_later((o, map, known, episodes, views));
        Ok(r)
    }
}

/// One policy variant.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Policy {
    /// Variant name (the `variant` column).
    pub name: String,
    /// `camera_node`, `raw`, `fused` or `fusion_aware`.
    pub representation: Representation,
    /// Visits planned (K).
    pub k_max: u32,
    /// Smallest 3-D distance between the STOP poses of two visits, metres (0: no deduplication).
    pub separation_m: f64,
    /// `geodesic` (the authors' code) or `graph` (the paper text's topology-graph distance).
    #[serde(default = "geodesic")]
    pub distance: Distance,
    /// Whether arrival verification runs on this variant's visits.
    #[serde(default)]
    pub verify: bool,
}

fn geodesic() -> Distance {
    Distance::Geodesic
}

fn policy(name: &str, representation: Representation, k_max: u32, separation_m: f64, verify: bool) -> Policy {
    Policy { name: name.into(), representation, k_max, separation_m, distance: geodesic(), verify }
}

/// The variants the paper's tables compare.
pub fn paper_policies() -> Vec<Policy> {
    use Representation::{CameraNode, Fused, FusionAware, Raw};
    let mut v = vec![
        policy("camera_node", CameraNode, 1, 0.0, false),
        policy("raw", Raw, 1, 0.0, false),
        policy("fused", Fused, 1, 0.0, false),
    ];
    for sep in [0.0, 2.0, 3.0] {
        v.push(policy(&format!("raw_top3_sep{sep}"), Raw, 3, sep, sep == 3.0));
        v.push(policy(&format!("fused_top3_sep{sep}"), Fused, 3, sep, false));
    }
    v.push(policy("fusion_aware_top3_sep2", FusionAware, 3, 2.0, true));
    v.push(Policy { distance: Distance::Graph, ..policy("fused_graph", Fused, 1, 0.0, false) });
    v
}

/// Parameters.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// The variants to plan.
    pub policies: Vec<Policy>,
    /// What the fusion stage retained, for the `variants` table (its parameters are fuse's).
    pub retention: String,
    /// The lane, for the `variants` table: `main`, or the name of a Table 5 control.
    pub lane: String,
}

impl Default for Params {
    fn default() -> Self {
        Self { policies: paper_policies(), retention: "min_support=2 or best>=0.92".into(), lane: "main".into() }
    }
}

/// Inputs.
#[derive(Debug, Clone, Copy)]
pub struct Inputs<'a> {
    /// `episodes` (start poses and categories; no goals).
    pub episodes: &'a [EpisodeRow],
    /// `nodes` (camera-node destinations and the graph).
    pub nodes: &'a [NodeRow],
    /// `edges` (graph distances).
    pub edges: &'a [EdgeRow],
    /// `detections` (camera-node scores).
    pub detections: &'a [DetectionRow],
    /// `candidates` (H^R).
    pub candidates: &'a [CandidateRow],
    /// `clusters` (H^F).
    pub clusters: &'a [ClusterRow],
    /// Camera horizontal FoV, degrees, for `variants`.
    pub fov_deg: Option<f64>,
}

/// The map a plan reads, owned: what a stage reads from its inputs and a request (`sstg nav`) from one scene of a
/// run. [`Map::inputs`] is the one way to make [`Inputs`] from it.
#[derive(Debug, Clone, Default)]
pub struct Map {
    /// `nodes`.
    pub nodes: Vec<NodeRow>,
    /// `edges` (empty for a run from a robot's bag without them: only the graph-distance reading uses them).
    pub edges: Vec<EdgeRow>,
    /// `detections`.
    pub detections: Vec<DetectionRow>,
    /// `candidates` (H^R).
    pub candidates: Vec<CandidateRow>,
    /// `clusters` (H^F).
    pub clusters: Vec<ClusterRow>,
}

impl Map {
    /// Scene `scene`'s map in the run directory `run` (every table in one directory, as a run shows them).
    ///
    /// # Errors
    /// [`Error::BadInput`] for a scene the run does not have (naming the ones it has), or a table that cannot be
    /// read (`edges` may be missing).
    pub fn read(run: &std::path::Path, scene: &str) -> Result<Self> {
        use sstg_tables::io::read_table;
        let nodes: Vec<NodeRow> = read_table(run, Some(scene))?;
        if nodes.is_empty() {
            let all: Vec<NodeRow> = read_table(run, None)?;
            let mut scenes: Vec<&str> = all.iter().map(|n| n.scene_id.as_str()).collect();
            scenes.sort_unstable();
            scenes.dedup();
            return Err(Error::BadInput(format!(
                "no scene {scene:?} in {}; its scenes are {}",
                run.display(),
                scenes.join(", ")
            )));
        }
        let edges = match read_table(run, Some(scene)) {
            Ok(e) => e,
            Err(sstg_tables::Error::Missing { .. }) => Vec::new(),
            Err(e) => return Err(e.into()),
        };
        Ok(Self {
            nodes,
            edges,
            detections: read_table(run, Some(scene))?,
            candidates: read_table(run, Some(scene))?,
            clusters: read_table(run, Some(scene))?,
        })
    }

    /// What [`run`] reads: these tables, the episodes to plan and the camera's field of view.
    pub fn inputs<'a>(&'a self, episodes: &'a [EpisodeRow], fov_deg: Option<f64>) -> Inputs<'a> {
        Inputs {
            episodes,
            nodes: &self.nodes,
            edges: &self.edges,
            detections: &self.detections,
            candidates: &self.candidates,
            clusters: &self.clusters,
            fov_deg,
        }
    }
}

/// Tables and counts.
#[derive(Debug, Clone, Default)]
pub struct Output {
    /// `visits`.
    pub visits: Vec<VisitRow>,
    /// `variants`.
    pub variants: Vec<VariantRow>,
    /// Geodesic queries made.
    pub geodesic_calls: usize,
    /// Every geodesic this run asked for (or was given), for a later plan over the same maps.
    pub geodesics: Geodesics,
}

/// A point's exact coordinates, as a map key.
type Bits = [u64; 3];

fn bits(p: &Point3<f64>) -> Bits {
    [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]
}

/// Geodesic lengths between points, per scene: `from` snapped within 0.5 m, `to` located (as every distance
/// plan measures). Geodesics are pure functions of the navmesh, so a plan given the lengths another plan
/// measured on the same navigable space gives the same rows, with fewer queries: the pipeline hands the raw
/// lane's lengths to the fused lane, which ranks the same residual candidates.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Geodesics {
    by_scene: BTreeMap<String, BTreeMap<(Bits, Bits), Option<f64>>>,
}

const GEODESICS_MAGIC: &[u8; 8] = b"SSTGGEO1";

impl Geodesics {
    /// Lengths known.
    pub fn len(&self) -> usize {
        self.by_scene.values().map(BTreeMap::len).sum()
    }

    /// Whether none are known.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// A deterministic binary encoding (sorted by scene, then points).
    pub fn to_bytes(&self) -> Vec<u8> {
        let size: usize = self.by_scene.iter().map(|(scene, map)| 16 + scene.len() + map.len() * 56).sum();
        let mut out = Vec::with_capacity(GEODESICS_MAGIC.len() + 8 + size);
        out.extend_from_slice(GEODESICS_MAGIC);
        out.extend_from_slice(&(self.by_scene.len() as u64).to_le_bytes());
        for (scene, map) in &self.by_scene {
            out.extend_from_slice(&(scene.len() as u64).to_le_bytes());
            out.extend_from_slice(scene.as_bytes());
            out.extend_from_slice(&(map.len() as u64).to_le_bytes());
            for ((a, b), d) in map {
                for v in a.iter().chain(b) {
                    out.extend_from_slice(&v.to_le_bytes());
                }
                out.extend_from_slice(&d.unwrap_or(f64::NAN).to_le_bytes());
            }
        }
        out
    }

    /// Decodes [`Geodesics::to_bytes`].
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let bad = || Error::BadInput("geodesics file: truncated or not written by sstg".into());
        let mut at = 0usize;
        let mut take = |n: usize| -> Result<&[u8]> {
            let s = bytes.get(at..at + n).ok_or_else(bad)?;
            at += n;
            Ok(s)
        };
        if take(8)? != GEODESICS_MAGIC {
            return Err(bad());
        }
        let mut out = Self::default();
        let read_u64 = |s: &[u8]| u64::from_le_bytes(s.try_into().unwrap_or([0; 8]));
        let scenes = read_u64(take(8)?);
        for _ in 0..scenes {
            let n = usize::try_from(read_u64(take(8)?)).map_err(|_| bad())?;
            let scene = std::str::from_utf8(take(n)?).map_err(|_| bad())?.to_owned();
            let count = read_u64(take(8)?);
            let map = out.by_scene.entry(scene).or_default();
            for _ in 0..count {
                let mut v = [0u64; 6];
                for x in &mut v {
                    *x = read_u64(take(8)?);
                }
                let d = f64::from_bits(read_u64(take(8)?));
                map.insert(([v[0], v[1], v[2]], [v[3], v[4], v[5]]), (!d.is_nan()).then_some(d));
            }
        }
        Ok(out)
    }
}

/// The camera FoV the `variants` table records for a survey: the first view's, to 0.1°.
pub fn fov_of(views: &[sstg_tables::views::ViewRow]) -> Option<f64> {
    views.first().map(|v| (v.hfov_deg * 10.0).round() / 10.0)
}

/// Which layer a candidate comes from (the `visits.layer` vocabulary).
pub use sstg_tables::visits::Layer;

/// A rankable destination.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// Layer.
    pub layer: Layer,
    /// Candidate id (H^R, or the representative of an H^F cluster).
    pub candidate_id: Option<u32>,
    /// Cluster id (H^F).
    pub cluster_id: Option<u32>,
    /// Node id (camera-node, or the source node).
    pub node_id: Option<u32>,
    /// Q, confidence or camera-node score.
    pub score: f64,
    /// Raw confidence.
    pub confidence: f64,
    /// Distinct source nodes.
    pub support: u32,
    /// STOP position.
    pub stop: Point3<f64>,
    /// STOP heading.
    pub stop_yaw_rad: f64,
}

/// A candidate with its distance from the start.
pub type Ranked = (Candidate, f64);

/// Sorts by `key` (stable, so ties keep map order).
pub fn rank(mut cands: Vec<Ranked>, key: RankingKey) -> Vec<Ranked> {
    let k = |(c, d): &Ranked| {
        key.key(&RankInputs { score: c.score, confidence: c.confidence, support: c.support, distance_m: *d })
    };
    cands.sort_by(|a, b| compare_keys(&k(a), &k(b)));
    cands
}

fn too_close(c: &Candidate, selected: &[Candidate], sep: f64) -> bool {
    selected.iter().any(|s| (s.stop - c.stop).norm() < sep)
}

/// The authors' `diverse_candidates`: greedy in rank order, skipping a candidate closer than `sep` (3-D,
/// STOP to STOP) to one already chosen; `sep = 0` keeps everything.
pub fn diverse_candidates(ranked: &[Ranked], max_k: usize, sep: f64) -> Vec<Candidate> {
    let mut out: Vec<Candidate> = Vec::new();
    for (c, _) in ranked {
        if out.len() >= max_k {
            break;
        }
        if sep > 0.0 && too_close(c, &out, sep) {
            continue;
        }
        out.push(c.clone());
    }
    out
}

/// The authors' `append_distinct`: adds up to `count` candidates (and at most `max_k` in all) at least
/// `max(1e-4, sep)` from every one already chosen, so exact duplicates are always dropped.
pub fn append_distinct(selected: &mut Vec<Candidate>, ranked: &[Ranked], count: usize, max_k: usize, sep: f64) {
    let mut added = 0;
    for (c, _) in ranked {
        if added >= count || selected.len() >= max_k {
            break;
        }
        if too_close(c, selected, sep.max(1e-4)) {
            continue;
        }
        selected.push(c.clone());
        added += 1;
    }
}

/// The authors' `hierarchical_candidates` without the optional secondary tier: up to `primary_k` diverse
/// primaries, then distinct fallbacks to `max_k` (all of them when no primary is reachable).
pub fn hierarchical_candidates(
    primary: &[Ranked],
    fallback: &[Ranked],
    max_k: usize,
    sep: f64,
    primary_k: usize,
) -> Vec<Candidate> {
    let mut out = diverse_candidates(primary, primary_k.min(max_k), sep);
    let count = max_k.saturating_sub(out.len());
    append_distinct(&mut out, fallback, count, max_k, sep);
    out
}

/// Distances on the topology graph (Dijkstra over `edges`, geodesic weights), with straight hops to the
/// nearest node on the same floor at each end.
struct Graph {
    points: Vec<Point3<f64>>,
    adj: Vec<Vec<(usize, f64)>>,
}

impl Graph {
    fn new(nodes: &[&NodeRow], edges: &[&EdgeRow]) -> Self {
        let index: HashMap<u32, usize> = nodes.iter().enumerate().map(|(i, n)| (n.node_id, i)).collect();
        let points = nodes.iter().map(|n| Point3::new(n.x_m, n.y_m, n.z_m)).collect();
        let mut adj = vec![Vec::new(); nodes.len()];
        for e in edges {
            if let (Some(&a), Some(&b)) = (index.get(&e.source_node), index.get(&e.target_node)) {
                adj[a].push((b, e.geodesic_m));
                adj[b].push((a, e.geodesic_m));
            }
        }
        Self { points, adj }
    }

    fn nearest(&self, p: &Point3<f64>) -> Option<(usize, f64)> {
        self.points.iter().enumerate().map(|(i, q)| (i, (q - p).norm())).min_by(|a, b| a.1.total_cmp(&b.1))
    }

    fn from(&self, p: &Point3<f64>) -> Option<(Vec<f64>, f64)> {
        let (s, hop) = self.nearest(p)?;
        let mut dist = vec![f64::INFINITY; self.points.len()];
        let mut heap = BinaryHeap::new();
        dist[s] = 0.0;
        heap.push(std::cmp::Reverse((ordered(0.0), s)));
        while let Some(std::cmp::Reverse((d, u))) = heap.pop() {
            let d = f64::from_bits(d);
            if d > dist[u] {
                continue;
            }
            for &(v, w) in &self.adj[u] {
                if d + w < dist[v] {
                    dist[v] = d + w;
                    heap.push(std::cmp::Reverse((ordered(d + w), v)));
                }
            }
        }
        Some((dist, hop))
    }

    fn distance(&self, from: &(Vec<f64>, f64), to: &Point3<f64>) -> Option<f64> {
        let (t, hop) = self.nearest(to)?;
        let d = from.0[t];
        d.is_finite().then_some(from.1 + d + hop)
    }
}

/// A non-negative f64 as bits, which order as the floats do.
fn ordered(x: f64) -> u64 {
    x.to_bits()
}

struct Scene<'a> {
    mesh: std::sync::Arc<NavMesh>,
    raw: BTreeMap<&'a str, Vec<Candidate>>,
    fused: BTreeMap<&'a str, Vec<Candidate>>,
    camera: BTreeMap<String, Vec<Candidate>>,
    graph: Graph,
}

fn scene_data<'a>(scene: &'a str, inputs: &Inputs<'a>, space: &NavSpace) -> Result<Scene<'a>> {
    let mesh = space.mesh(scene)?;
    let mut raw: BTreeMap<&str, Vec<Candidate>> = BTreeMap::new();
    let mut by_id: HashMap<u32, &CandidateRow> = HashMap::new();
    for c in inputs.candidates.iter().filter(|c| c.scene_id == scene) {
        by_id.insert(c.candidate_id, c);
        if c.status != sstg_tables::candidates::Status::Ok {
            continue;
        }
        let (Some(x), Some(y), Some(z)) = (c.stop_x_m, c.stop_y_m, c.stop_z_m) else { continue };
        raw.entry(c.category.as_str()).or_default().push(Candidate {
            layer: Layer::Residual,
            candidate_id: Some(c.candidate_id),
            cluster_id: None,
            node_id: Some(c.node_id),
            score: c.confidence,
            confidence: c.confidence,
            support: 1,
            stop: Point3::new(x, y, z),
            stop_yaw_rad: c.stop_yaw_rad.unwrap_or(0.0),
        });
    }
    let mut fused: BTreeMap<&str, Vec<Candidate>> = BTreeMap::new();
    for k in inputs.clusters.iter().filter(|k| k.scene_id == scene && k.retained) {
        fused.entry(k.category.as_str()).or_default().push(Candidate {
            layer: Layer::Fused,
            candidate_id: Some(k.representative_candidate_id),
            cluster_id: Some(k.cluster_id),
            node_id: by_id.get(&k.representative_candidate_id).map(|c| c.node_id),
            score: k.q,
            confidence: k.best_confidence,
            support: k.support,
            stop: Point3::new(k.stop_x_m, k.stop_y_m, k.stop_z_m),
            stop_yaw_rad: k.stop_yaw_rad,
        });
    }
    let nodes: Vec<&NodeRow> = inputs.nodes.iter().filter(|n| n.scene_id == scene).collect();
    let owned: Vec<NodeRow> = nodes.iter().map(|n| (*n).clone()).collect();
    let mut camera: BTreeMap<String, Vec<Candidate>> = BTreeMap::new();
    // Only this scene's detections: the baseline keys them by (scene, node), so the others would be sorted and
    // dropped once per scene.
    let detections = inputs.detections.iter().filter(|d| d.scene_id == scene);
    for cn in crate::camera_node::baseline(&owned, detections, "") {
        for (cat, score) in &cn.scores {
            camera.entry(cat.clone()).or_default().push(Candidate {
                layer: Layer::Node,
                candidate_id: None,
                cluster_id: None,
                node_id: Some(cn.node_id),
                score: *score,
                confidence: *score,
                support: 1,
                stop: Point3::new(cn.position[0], cn.position[1], cn.position[2]),
                stop_yaw_rad: 0.0,
            });
        }
    }
    let edges: Vec<&EdgeRow> = inputs.edges.iter().filter(|e| e.scene_id == scene).collect();
    Ok(Scene { mesh, raw, fused, camera, graph: Graph::new(&nodes, &edges) })
}

fn locate(mesh: &NavMesh, p: &Point3<f64>) -> Option<Location> {
    mesh.locate(p).or_else(|| mesh.snap(p, 0.05))
}

/// Where points are on a scene's mesh, each found once: a candidate's stop is a target of every episode.
struct Places<'m> {
    mesh: &'m NavMesh,
    snapped: std::cell::RefCell<HashMap<Bits, Option<Location>>>,
    located: std::cell::RefCell<HashMap<Bits, Option<Location>>>,
}

impl Places<'_> {
    /// `p` as a leg's start: snapped within 0.5 m.
    fn start(&self, p: &Point3<f64>) -> Option<Location> {
        Self::once(&self.snapped, p, || self.mesh.snap(p, 0.5))
    }

    /// `p` as a leg's end: located ([`locate`]).
    fn target(&self, p: &Point3<f64>) -> Option<Location> {
        Self::once(&self.located, p, || locate(self.mesh, p))
    }

    fn once(
        memo: &std::cell::RefCell<HashMap<Bits, Option<Location>>>,
        p: &Point3<f64>,
        find: impl FnOnce() -> Option<Location>,
    ) -> Option<Location> {
        if let Some(l) = memo.borrow().get(&bits(p)) {
            return *l;
        }
        let l = find();
        memo.borrow_mut().insert(bits(p), l);
        l
    }
}

/// Plans every policy for every episode.
pub fn run(inputs: &Inputs<'_>, space: &NavSpace, params: &Params) -> Result<Output> {
    run_with(inputs, space, params, None)
}

/// [`run`], with geodesic lengths already measured on the same navigable space (see [`Geodesics`]).
pub fn run_with(inputs: &Inputs<'_>, space: &NavSpace, params: &Params, known: Option<&Geodesics>) -> Result<Output> {
    use rayon::prelude::*;
    for p in &params.policies {
        if !matches!(
            p.representation,
            Representation::CameraNode | Representation::Raw | Representation::Fused | Representation::FusionAware
        ) {
            return Err(Error::BadInput(format!(
                "plan variant {}: representation {}; expected camera_node, raw, fused or fusion_aware",
                p.name, p.representation
            )));
        }
        if p.k_max == 0 {
            return Err(Error::BadInput(format!("plan variant {}: k_max must be at least 1", p.name)));
        }
    }
    let mut scenes: Vec<&str> = inputs.episodes.iter().map(|e| e.scene_id.as_str()).collect();
    scenes.sort_unstable();
    scenes.dedup();
    let per: Vec<Result<(Vec<VisitRow>, usize, Learned)>> = scenes
        .par_iter()
        .map(|s| plan_scene(s, inputs, space, params, known.and_then(|k| k.by_scene.get(*s))))
        .collect();
    let mut out = Output::default();
    for r in per {
        let (v, calls, learned) = r?;
        if let Some(first) = v.first() {
            let all = match known.and_then(|k| k.by_scene.get(&first.scene_id)) {
                Some(before) => {
                    let mut all = before.clone();
                    all.extend(learned);
                    all
                }
                None => learned,
            };
            out.geodesics.by_scene.insert(first.scene_id.clone(), all);
        }
        out.visits.extend(v);
        out.geodesic_calls += calls;
    }
    let backend = inputs.candidates.first().map(|c| c.backend.clone());
    for p in &params.policies {
        out.variants.push(VariantRow {
            variant: p.name.clone(),
            study: if p.k_max > 1 { Study::Topk } else { Study::Single },
            protocol: sstg_tables::outcomes::Protocol::Paper,
            lane: params.lane.clone(),
            detector_backend: backend.clone(),
            detector_profile: backend.as_deref().and_then(|b| b.strip_prefix("sim-")).map(str::to_owned),
            fov_deg: inputs.fov_deg,
            representation: p.representation,
            policy: if p.k_max > 1 { PolicyKind::Topk } else { PolicyKind::Single },
            depth: p.representation.depth(),
            fusion: p.representation.fusion(),
            recovery: p.representation.recovery(p.k_max),
            distance: Some(p.distance),
            k_max: p.k_max,
            separation_m: Some(p.separation_m),
            retention: Some(params.retention.clone()),
            decision_rule: None,
            density_fraction: None,
            keep_probability: None,
            semantic_dropout: None,
            false_positive: None,
            corruption_seed: None,
            description: format!(
                "{} {}, K = {}, separation {} m, {} distances{}",
                p.representation,
                if p.k_max > 1 { "Top-K" } else { "single target" },
                p.k_max,
                p.separation_m,
                p.distance,
                if p.verify { ", verified on arrival" } else { "" }
            ),
        });
    }
    Ok(out)
}

type Learned = BTreeMap<(Bits, Bits), Option<f64>>;

fn plan_scene(
    scene: &str,
    inputs: &Inputs<'_>,
    space: &NavSpace,
    params: &Params,
    known: Option<&Learned>,
) -> Result<(Vec<VisitRow>, usize, Learned)> {
    let data = scene_data(scene, inputs, space)?;
    let mesh = &data.mesh;
    let mut calls = 0;
    let learned = std::cell::RefCell::new(Learned::new());
    let places = Places { mesh, snapped: std::cell::RefCell::default(), located: std::cell::RefCell::default() };
    // The geodesic from `from` (snapped within 0.5 m) to `to` (located), remembered. `field` is `from`'s
    // distance field when it is the episode's start: one pass over the corner graph serves every candidate
    // (the same sums in the same order as the point-to-point query, so the same bits).
    let geodesic = |from: &Point3<f64>,
                    field: Option<&std::cell::OnceCell<Option<Field>>>,
                    to: &Point3<f64>,
                    calls: &mut usize| {
        let key = (bits(from), bits(to));
        if let Some(d) = known.and_then(|k| k.get(&key)).copied().or_else(|| learned.borrow().get(&key).copied()) {
            return d;
        }
        *calls += 1;
        let d = match (field, places.start(from), places.target(to)) {
            (Some(f), Some(a), Some(b)) => {
                f.get_or_init(|| Some(mesh.distance_field(&[a]))).as_ref().and_then(|f| f.to(mesh, &b))
            }
            (None, Some(a), Some(b)) => mesh.geodesic_between(&a, &b),
            _ => None,
        };
        learned.borrow_mut().insert(key, d);
        d
    };
    let mut rows = Vec::new();
    let uses_graph = params.policies.iter().any(|p| p.distance == Distance::Graph);
    let mut episodes: Vec<&EpisodeRow> = inputs.episodes.iter().filter(|e| e.scene_id == scene).collect();
    episodes.sort_by(|a, b| a.episode_key.cmp(&b.episode_key));
    for ep in episodes {
        let start = Point3::new(ep.start_x_m, ep.start_y_m, ep.start_z_m);
        // Topology-graph distances only for the variants that use them.
        let graph_from_start = if uses_graph { data.graph.from(&start) } else { None };
        let start_field = std::cell::OnceCell::new();
        // Distances from the start, computed once per candidate position and mode.
        let mut dist_cache: HashMap<(u64, u64, u64, bool), Option<f64>> = HashMap::new();
        let mut dist = |p: &Point3<f64>, graph: bool, calls: &mut usize| -> Option<f64> {
            *dist_cache.entry((p.x.to_bits(), p.y.to_bits(), p.z.to_bits(), graph)).or_insert_with(|| {
                if graph {
                    graph_from_start.as_ref().and_then(|g| data.graph.distance(g, p))
                } else {
                    geodesic(&start, Some(&start_field), p, calls)
                }
            })
        };
        let cat = ep.category.as_str();
        for p in &params.policies {
            let graph = p.distance == Distance::Graph;
            let mut ranked_of = |list: Option<&Vec<Candidate>>, key: RankingKey, calls: &mut usize| -> Vec<Ranked> {
                let cands: Vec<Ranked> = list
                    .into_iter()
                    .flatten()
                    .filter_map(|c| dist(&c.stop, graph, calls).map(|d| (c.clone(), d)))
                    .collect();
                rank(cands, key)
            };
            let k = p.k_max as usize;
            let chosen = match p.representation {
                Representation::CameraNode => diverse_candidates(
                    &ranked_of(data.camera.get(cat), RankingKey::CategoryScore, &mut calls),
                    k,
                    p.separation_m,
                ),
                Representation::Raw => diverse_candidates(
                    &ranked_of(data.raw.get(cat), RankingKey::CategoryScore, &mut calls),
                    k,
                    p.separation_m,
                ),
                Representation::Fused => diverse_candidates(
                    &ranked_of(data.fused.get(cat), RankingKey::CategoryScore, &mut calls),
                    k,
                    p.separation_m,
                ),
                _ => {
                    let primary = ranked_of(data.fused.get(cat), RankingKey::CategoryScore, &mut calls);
                    let fallback = ranked_of(data.raw.get(cat), RankingKey::ConfidenceSupport, &mut calls);
                    hierarchical_candidates(&primary, &fallback, k, p.separation_m, 1)
                }
            };
            // Receding legs.
            let mut current = start;
            let mut current_graph = graph_from_start.clone();
            let mut cumulative = 0.0;
            for (r, c) in chosen.iter().enumerate() {
                let leg = if graph {
                    current_graph.as_ref().and_then(|g| data.graph.distance(g, &c.stop))
                } else {
                    geodesic(&current, (current == start).then_some(&start_field), &c.stop, &mut calls)
                };
                if let Some(l) = leg {
                    cumulative += l;
                    current = c.stop;
                    if graph {
                        current_graph = data.graph.from(&c.stop);
                    }
                }
                rows.push(VisitRow {
                    scene_id: scene.to_owned(),
                    variant: p.name.clone(),
                    episode_key: ep.episode_key.clone(),
                    rank: r as u32 + 1,
                    layer: c.layer,
                    category: ep.category.clone(),
                    candidate_id: c.candidate_id,
                    cluster_id: c.cluster_id,
                    node_id: c.node_id,
                    score: c.score,
                    support: c.support,
                    stop_x_m: c.stop.x,
                    stop_y_m: c.stop.y,
                    stop_z_m: c.stop.z,
                    stop_yaw_rad: c.stop_yaw_rad,
                    reachable: leg.is_some(),
                    leg_m: leg,
                    cumulative_m: leg.map(|_| cumulative),
                });
            }
        }
    }
    Ok((rows, calls, learned.into_inner()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(id: u32, x: f64) -> Candidate {
        Candidate {
            layer: Layer::Residual,
            candidate_id: Some(id),
            cluster_id: None,
            node_id: None,
            score: 0.0,
            confidence: 0.0,
            support: 1,
            stop: Point3::new(x, 0.0, 0.0),
            stop_yaw_rad: 0.0,
        }
    }

    fn ids(list: &[Candidate]) -> Vec<u32> {
        list.iter().filter_map(|c| c.candidate_id).collect()
    }

    /// The authors' `test_diverse_candidates_skip_redundant_local_hypotheses`: ranked ids 0 (x 0), 1 (x 1),
    /// 2 (x 5), K 2, separation 2 m → [0, 2].
    #[test]
    fn diverse_candidates_skip_redundant_local_hypotheses() {
        let ranked = vec![(c(0, 0.0), 1.0), (c(1, 1.0), 2.0), (c(2, 5.0), 3.0)];
        assert_eq!(ids(&diverse_candidates(&ranked, 2, 2.0)), [0, 2]);
        assert_eq!(ids(&diverse_candidates(&ranked, 2, 0.0)), [0, 1], "separation 0 keeps everything");
    }

    /// The authors' `test_hierarchical_candidates_keep_primary_then_distinct_fallbacks`: primary 10 at x 0;
    /// fallbacks 20 (x 0, a duplicate), 21 (x 3.2), 22 (x 6.5); K 3, separation 3 m, one primary → [10, 21, 22].
    #[test]
    fn hierarchical_candidates_keep_primary_then_distinct_fallbacks() {
        let primary = vec![(c(10, 0.0), 1.0)];
        let fallback = vec![(c(20, 0.0), 1.0), (c(21, 3.2), 2.0), (c(22, 6.5), 3.0)];
        assert_eq!(ids(&hierarchical_candidates(&primary, &fallback, 3, 3.0, 1)), [10, 21, 22]);
        // No reachable primary: the fallback fills every visit.
        assert_eq!(ids(&hierarchical_candidates(&[], &fallback, 3, 3.0, 1)), [20, 21, 22]);
        // append_distinct always drops exact duplicates, even at separation 0.
        assert_eq!(ids(&hierarchical_candidates(&primary, &fallback, 3, 0.0, 1)), [10, 21, 22]);
    }

    #[test]
    fn ranking_is_stable_on_ties() {
        let mut a = c(0, 0.0);
        a.score = 0.9;
        let mut b = c(1, 1.0);
        b.score = 0.9;
        let ranked = rank(vec![(a.clone(), 2.0), (b.clone(), 2.0)], RankingKey::CategoryScore);
        assert_eq!(ranked[0].0.candidate_id, Some(0));
        let ranked = rank(vec![(a, 3.0), (b, 2.0)], RankingKey::CategoryScore);
        assert_eq!(ranked[0].0.candidate_id, Some(1), "equal scores fall to distance");
    }
}
