//! **fuse** → `clusters`, `cluster_members`, the fused layer H^F (REFERENCE.md §5).
//!
//! Per scene and category (sorted), over that category's grounded candidates in candidate order:
//! single-linkage components of the pairs whose object estimates are within r_o = 1.2 m horizontally and
//! r_h = 1.0 m vertically and whose STOP poses are within r_g = 3.0 m geodesic (one direction, later to
//! earlier, inclusive). Support is the number of distinct source nodes; Q the noisy-OR of the per-source
//! maximum confidences, each capped at 0.99; a cluster is retained when support ≥ `min_support` (2) or its
//! best confidence ≥ `keep_single_confidence` (0.92, inclusive). The representative is the
//! highest-confidence member (the first on ties). Every cluster is written, retained or not.
//!
//! The Euclidean gates run on a uniform grid of r_o cells, so geodesic queries are made only for close
//! pairs, and never for a pair already in one component (which cannot change the components).
//!
//! **Over time** (several surveys of a scene, `views.epoch`; docs/design/maintenance.md "Fusion over time" has the maths):
//! the clusters are formed as above over every survey's candidates. A cluster's latest epoch E is the latest
//! epoch of its members, and its representative the best member of epoch E (so a moved object's hypothesis
//! stands where it was last seen). Each view of an epoch after E that has the representative's object estimate
//! in frame within `time.max_range_m`, valid depth there no nearer than the estimate less `time.depth_margin_m`
//! (a clear line of sight), and no `ok` candidate of the category within r_o of the estimate, is a miss;
//! logit Q gains ln(1 − `time.detect_prob`) per miss, and a cluster with misses whose Q falls below
//! `time.gone_below` is not retained (its rows and `cluster_evidence` keep its history). With one survey there
//! is no later view, so the output is today's fusion byte for byte.

use std::collections::{BTreeMap, HashMap};

use nalgebra::Point3;
use sstg_core::fusion::noisy_or;
use sstg_nav::{Location, NavMesh};
use sstg_tables::candidates::CandidateRow;
use sstg_tables::cluster_evidence::{ClusterEvidenceRow, State};
use sstg_tables::cluster_members::ClusterMemberRow;
use sstg_tables::clusters::ClusterRow;
use sstg_tables::frames::FrameRow;
use sstg_tables::views::ViewRow;

use crate::error::{Error, Result};
use crate::navspace::NavSpace;
use sstg_stage_api::{Ctx, Input, Port, Report, Stage, bounded};

/// Stage name.
pub const NAME: &str = <Fuse as Stage>::NAME;

/// The stage.
pub struct Fuse;

impl Stage for Fuse {
    type Params = Params;
    type Error = Error;
    const NAME: &'static str = "fuse";
    /// 2: geodesics from the corner graph (exact where polyanya was not).
    /// 3: fusion over time (several surveys: misses, the latest epoch's representative, `cluster_evidence`).
    const VERSION: u32 = 3;
    const ABOUT: &'static str = "Candidates → clusters, cluster_members, cluster_evidence (H^F): r_o 1.2 m, r_h 1.0 m, \
                                 r_g 3.0 m, support 2 or 0.92; over several surveys, later views' misses";
    const OUTPUTS: &'static [Port] =
        &[Port::table::<ClusterRow>(), Port::table::<ClusterMemberRow>(), Port::table::<ClusterEvidenceRow>()];
    const NAV: bool = true;

    fn check(p: &Params) -> Result<()> {
        bounded("fuse.cluster_radius_m", p.cluster_radius_m, (0.0, true), 100.0)?;
        bounded("fuse.vertical_tolerance_m", p.vertical_tolerance_m, (0.0, false), 100.0)?;
        bounded("fuse.max_stop_geodesic_m", p.max_stop_geodesic_m, (0.0, false), 1000.0)?;
        bounded("fuse.min_support", f64::from(p.min_support), (1.0, false), 1e6)?;
        bounded("fuse.keep_single_confidence", p.keep_single_confidence, (0.0, false), 1.0)?;
        let t = &p.time;
        bounded("fuse.time.detect_prob", t.detect_prob, (0.0, true), 0.999_999)?;
        bounded("fuse.time.max_range_m", t.max_range_m, (0.0, true), 1000.0)?;
        bounded("fuse.time.depth_margin_m", t.depth_margin_m, (0.0, false), 100.0)?;
        Ok(bounded("fuse.time.gone_below", t.gone_below, (0.0, false), 1.0)?)
    }

    fn inputs(_: &Params) -> Result<Vec<Input>> {
        // The views (their epochs) and frames (their depth) are read only for a scene surveyed more than once.
        Ok(vec![
            Input::table::<CandidateRow>(),
            Input::table::<ViewRow>().optional(),
            Input::table::<FrameRow>().optional(),
        ])
    }

    fn run(params: &Params, ctx: &Ctx<'_>) -> Result<Report> {
        let started = std::time::Instant::now();
        let candidates: Vec<CandidateRow> = ctx.read()?;
        let views: Vec<ViewRow> = ctx.read_optional()?;
        let frames = ctx
            .has(<FrameRow as sstg_tables::Table>::NAME)
            .then(|| ctx.path(<FrameRow as sstg_tables::Table>::NAME))
            .transpose()?;
        let mut r = Report::default();
        let t = r.phase("read", started);
        // The navmeshes are loaded as the scenes need them: their time is part of compute.
        let o = run_over_time(&candidates, &Surveys { views: &views, frames }, ctx.nav::<NavSpace>()?, params)?;
        let t = r.phase("compute", t);
        ctx.put(&mut r, &o.clusters)?;
        ctx.put(&mut r, &o.members)?;
        ctx.put(&mut r, &o.evidence)?;
        r.phase("write", t);
        let retained = o.clusters.iter().filter(|c| c.retained).count();
        r.figure("retained", retained);
        r.figure("geodesic_calls", o.geodesic_calls);
        if o.gone > 0 || o.misses > 0 {
            r.figure("misses", o.misses);
            r.figure("gone", o.gone);
            r.details.push(format!("over time: {} misses; {} hypotheses gone", o.misses, o.gone));
        }
        r.summary = format!(
            "fuse: {} clusters ({retained} retained) from {} members; {} close pairs, {} geodesic queries",
            o.clusters.len(),
            o.members.len(),
            o.close_pairs,
            o.geodesic_calls,
        );
        Ok(r)
    }
}

/// Parameters (the authors' `rgbd_fusion` defaults; minival controls use `min_support = 1`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// r_o: horizontal distance between object estimates, metres.
    pub cluster_radius_m: f64,
    /// r_h: vertical distance between object estimates, metres.
    pub vertical_tolerance_m: f64,
    /// r_g: geodesic distance between STOP poses, metres.
    pub max_stop_geodesic_m: f64,
    /// Clusters with at least this many source nodes are retained.
    pub min_support: u32,
    /// Clusters whose best confidence reaches this are retained whatever their support.
    pub keep_single_confidence: f64,
    /// Fusion over time (scenes surveyed more than once).
    pub time: TimeParams,
}

/// Fusion over time: what a later survey's view that should have seen a hypothesis, and did not, counts for.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimeParams {
    /// p_d: the chance a view with the object in frame, in range and in clear sight detects it; each miss adds
    /// ln(1 − p_d) to logit Q.
    pub detect_prob: f64,
    /// Views look this far along their optical axis, metres.
    pub max_range_m: f64,
    /// Depth at the estimate's pixel no nearer than its distance less this is a clear line of sight, metres.
    pub depth_margin_m: f64,
    /// A hypothesis with misses after its latest sighting leaves H^F when its Q falls below this.
    pub gone_below: f64,
}

impl Default for TimeParams {
    fn default() -> Self {
        Self { detect_prob: 0.5, max_range_m: 4.0, depth_margin_m: 0.3, gone_below: 0.5 }
    }
}

impl Default for Params {
    fn default() -> Self {
        Self {
            cluster_radius_m: 1.2,
            vertical_tolerance_m: 1.0,
            max_stop_geodesic_m: 3.0,
            min_support: 2,
            keep_single_confidence: 0.92,
            time: TimeParams::default(),
        }
    }
}

/// Tables and counts.
#[derive(Debug, Clone, Default)]
pub struct Output {
    /// `clusters`.
    pub clusters: Vec<ClusterRow>,
    /// `cluster_members`.
    pub members: Vec<ClusterMemberRow>,
    /// `cluster_evidence`.
    pub evidence: Vec<ClusterEvidenceRow>,
    /// Misses counted (views of a later survey that should have seen a hypothesis).
    pub misses: usize,
    /// Hypotheses that left H^F on their misses.
    pub gone: usize,
    /// Candidate pairs within the Euclidean gates.
    pub close_pairs: usize,
    /// Geodesic queries made.
    pub geodesic_calls: usize,
}

struct UnionFind(Vec<usize>);

impl UnionFind {
    fn find(&mut self, mut x: usize) -> usize {
        while self.0[x] != x {
            self.0[x] = self.0[self.0[x]]; // path halving
            x = self.0[x];
        }
        x
    }

    /// The authors' union: the root of `j` joins the root of `i`.
    fn union(&mut self, i: usize, j: usize) {
        let (ri, rj) = (self.find(i), self.find(j));
        self.0[rj] = ri;
    }
}

/// The surveys behind the candidates: every view (with its epoch) and where their frames are.
#[derive(Debug, Clone, Copy, Default)]
pub struct Surveys<'a> {
    /// `views` (empty: one survey).
    pub views: &'a [ViewRow],
    /// The directory holding `frames`, read for the depth of later surveys' views.
    pub frames: Option<&'a std::path::Path>,
}

/// Fuses every scene's `ok` candidates, as of one survey.
pub fn run(candidates: &[CandidateRow], space: &NavSpace, params: &Params) -> Result<Output> {
    run_over_time(candidates, &Surveys::default(), space, params)
}

/// Fuses every scene's `ok` candidates over the scene's surveys (fusion over time where a scene has views of
/// more than one epoch).
pub fn run_over_time(
    candidates: &[CandidateRow],
    surveys: &Surveys<'_>,
    space: &NavSpace,
    params: &Params,
) -> Result<Output> {
    use rayon::prelude::*;
    // Each scene's candidates and views, found in one pass (rows of a scene come together, as read).
    let mut by_scene: BTreeMap<&str, (Vec<&CandidateRow>, Vec<&ViewRow>)> = BTreeMap::new();
    for run in candidates.chunk_by(|a, b| a.scene_id == b.scene_id) {
        by_scene.entry(run[0].scene_id.as_str()).or_default().0.extend(run);
    }
    for run in surveys.views.chunk_by(|a, b| a.scene_id == b.scene_id) {
        if let Some((_, views)) = by_scene.get_mut(run[0].scene_id.as_str()) {
            views.extend(run);
        }
    }
    let per: Vec<Result<Output>> = by_scene
        .par_iter()
        .map(|(s, (candidates, views))| {
            let time = Time::of_scene(s, views, surveys.frames)?;
            scene(s, candidates, space, params, time.as_ref())
        })
        .collect();
    let mut out = Output::default();
    for o in per {
        let o = o?;
        out.clusters.extend(o.clusters);
        out.members.extend(o.members);
        out.evidence.extend(o.evidence);
        out.misses += o.misses;
        out.gone += o.gone;
        out.close_pairs += o.close_pairs;
        out.geodesic_calls += o.geodesic_calls;
    }
    Ok(out)
}

/// A view of a later survey, with what a miss test needs.
struct LaterView {
    node_id: u32,
    view_index: u32,
    epoch: u32,
    optical_from_map: nalgebra::Isometry3<f64>,
    k: [f64; 4],
    size: (u32, u32),
    /// Depth in metres, row-major (empty when the frame is missing: the view then tells nothing).
    depth: Vec<f32>,
}

/// A scene's surveys, when it has more than one.
struct Time {
    /// (node) → epoch.
    epoch_of: HashMap<u32, u32>,
    /// Views of epochs after the first, with their depth.
    later: Vec<LaterView>,
}

impl Time {
    /// `None` for a scene of one survey.
    fn of_scene(scene: &str, views: &[&ViewRow], frames: Option<&std::path::Path>) -> Result<Option<Self>> {
        let first = views.iter().map(|v| v.epoch).min().unwrap_or(1);
        if views.iter().all(|v| v.epoch == first) {
            return Ok(None);
        }
        let epoch_of = views.iter().map(|v| (v.node_id, v.epoch)).collect();
        let later_views: std::collections::HashSet<(u32, u32)> =
            views.iter().filter(|v| v.epoch > first).map(|v| (v.node_id, v.view_index)).collect();
        let mut depth_of: HashMap<(u32, u32), Vec<f32>> = HashMap::new();
        if let Some(dir) = frames {
            for f in sstg_tables::io::read_table_skipping::<FrameRow>(dir, Some(scene), &["rgb"])? {
                if later_views.contains(&(f.node_id, f.view_index)) {
                    let d = crate::ingest::depth_metres(&f).map_err(|problem| Error::BadTable {
                        table: "frames",
                        problem: format!("scene {scene}: {problem}"),
                    })?;
                    depth_of.insert((f.node_id, f.view_index), d);
                }
            }
        }
        let later = views
            .iter()
            .filter(|v| v.epoch > first)
            .map(|v| {
                let map_from_optical = crate::ground::view_pose(v);
                LaterView {
                    node_id: v.node_id,
                    view_index: v.view_index,
                    epoch: v.epoch,
                    optical_from_map: map_from_optical.inverse(),
                    k: [v.fx, v.fy, v.cx, v.cy],
                    size: (v.width, v.height),
                    depth: depth_of.remove(&(v.node_id, v.view_index)).unwrap_or_default(),
                }
            })
            .collect();
        Ok(Some(Self { epoch_of, later }))
    }

    fn epoch(&self, node: u32) -> u32 {
        self.epoch_of.get(&node).copied().unwrap_or(1)
    }
}

/// Whether `view` should have seen an object at `x`: in frame within range, with valid depth around its pixel
/// no nearer than its distance less the margin (a clear line of sight).
fn should_see(view: &LaterView, x: &Point3<f64>, t: &TimeParams) -> bool {
    let p = view.optical_from_map * x;
    if p.z <= 0.1 || p.z > t.max_range_m || view.depth.is_empty() {
        return false;
    }
    let [fx, fy, cx, cy] = view.k;
    let (u, v) = ((fx * p.x / p.z + cx).round(), (fy * p.y / p.z + cy).round());
    let (w, h) = (i64::from(view.size.0), i64::from(view.size.1));
    if u < 0.0 || v < 0.0 || u as i64 >= w || v as i64 >= h {
        return false;
    }
    // The median valid depth of the 5×5 pixels around it; fewer than half valid tells nothing.
    let mut around: Vec<f32> = Vec::with_capacity(25);
    for dv in -2..=2 {
        for du in -2..=2 {
            let (uu, vv) = (u as i64 + du, v as i64 + dv);
            if uu < 0 || vv < 0 || uu >= w || vv >= h {
                continue;
            }
            let d = view.depth[(vv * w + uu) as usize];
            if d.is_finite() && d > 0.0 {
                around.push(d);
            }
        }
    }
    if around.len() < 13 {
        return false;
    }
    around.sort_by(f32::total_cmp);
    f64::from(around[around.len() / 2]) >= p.z - t.depth_margin_m
}

fn logit(q: f64) -> f64 {
    let q = q.clamp(1e-12, 1.0 - 1e-12);
    (q / (1.0 - q)).ln()
}

struct Member<'a> {
    row: &'a CandidateRow,
    object: Point3<f64>,
    stop: Point3<f64>,
    stop_yaw: f64,
    loc: Option<Location>,
}

fn locate(mesh: &NavMesh, p: &Point3<f64>) -> Option<Location> {
    mesh.locate(p).or_else(|| mesh.snap(p, 0.05))
}

fn scene(
    scene: &str,
    candidates: &[&CandidateRow],
    space: &NavSpace,
    params: &Params,
    time: Option<&Time>,
) -> Result<Output> {
    let mut ok: Vec<&CandidateRow> =
        candidates.iter().copied().filter(|c| c.status == sstg_tables::candidates::Status::Ok).collect();
    ok.sort_by_key(|c| c.candidate_id);
    let mut by_category: BTreeMap<&str, Vec<Member<'_>>> = BTreeMap::new();
    let mesh = space.mesh(scene)?;
    for c in ok {
        let (Some(ox), Some(oy), Some(oz), Some(sx), Some(sy), Some(sz), Some(yaw)) =
            (c.object_x_m, c.object_y_m, c.object_z_m, c.stop_x_m, c.stop_y_m, c.stop_z_m, c.stop_yaw_rad)
        else {
            return Err(Error::BadTable {
                table: "candidates",
                problem: format!("scene {scene} candidate {}: status ok without object or STOP pose", c.candidate_id),
            });
        };
        let stop = Point3::new(sx, sy, sz);
        by_category.entry(c.category.as_str()).or_default().push(Member {
            row: c,
            object: Point3::new(ox, oy, oz),
            stop,
            stop_yaw: yaw,
            loc: locate(&mesh, &stop),
        });
    }
    let mut out = Output::default();
    for (category, members) in &by_category {
        let groups = components(members, &mesh, params, &mut out);
        for (cluster_id, group) in groups.iter().enumerate() {
            let epoch = |i: usize| time.map_or(1, |t| t.epoch(members[i].row.node_id));
            // The representative: the best member of the latest survey that saw it (of the only one, today's).
            let latest = group.iter().map(|&i| epoch(i)).max().unwrap_or(1);
            let seen: Vec<usize> = group.iter().copied().filter(|&i| epoch(i) == latest).collect();
            let best = seen
                .iter()
                .copied()
                .fold(seen[0], |b, i| if members[i].row.confidence > members[b].row.confidence { i } else { b });
            let mut q = noisy_or(group.iter().map(|&i| (members[i].row.node_id, members[i].row.confidence)))?;
            let mut sources: Vec<u32> = group.iter().map(|&i| members[i].row.node_id).collect();
            sources.sort_unstable();
            sources.dedup();
            let support = sources.len() as u32;
            let b = &members[best];
            let mut epochs: BTreeMap<u32, (Vec<u32>, u32)> = BTreeMap::new();
            for &i in group {
                epochs.entry(epoch(i)).or_default().0.push(members[i].row.node_id);
            }
            if let Some(t) = time {
                let misses = later_misses(t, &b.object, latest, members, params);
                for (e, n) in misses {
                    epochs.entry(e).or_default().1 = n;
                }
            }
            let q_seen = q;
            let mut gone = false;
            let mut evidence = Vec::new();
            for (e, (nodes, misses)) in &epochs {
                if *misses > 0 {
                    q = 1.0 / (1.0 + (-(logit(q) + f64::from(*misses) * (1.0 - params.time.detect_prob).ln())).exp());
                    gone = q < params.time.gone_below;
                    out.misses += *misses as usize;
                }
                let mut n = nodes.clone();
                n.sort_unstable();
                n.dedup();
                evidence.push(ClusterEvidenceRow {
                    scene_id: scene.to_owned(),
                    category: (*category).to_owned(),
                    cluster_id: cluster_id as u32,
                    epoch: *e,
                    state: if n.is_empty() { State::Missed } else { State::Seen },
                    support: n.len() as u32,
                    misses: *misses,
                    q_after: if *misses > 0 { q } else { q_seen },
                });
            }
            out.gone += usize::from(gone);
            out.evidence.extend(evidence);
            out.clusters.push(ClusterRow {
                scene_id: scene.to_owned(),
                category: (*category).to_owned(),
                cluster_id: cluster_id as u32,
                support,
                member_count: group.len() as u32,
                q,
                best_confidence: b.row.confidence,
                representative_candidate_id: b.row.candidate_id,
                stop_x_m: b.stop.x,
                stop_y_m: b.stop.y,
                stop_z_m: b.stop.z,
                stop_yaw_rad: b.stop_yaw,
                object_x_m: b.object.x,
                object_y_m: b.object.y,
                object_z_m: b.object.z,
                retained: !gone && (support >= params.min_support || b.row.confidence >= params.keep_single_confidence),
            });
            for &i in group {
                out.members.push(ClusterMemberRow {
                    scene_id: scene.to_owned(),
                    category: (*category).to_owned(),
                    cluster_id: cluster_id as u32,
                    candidate_id: members[i].row.candidate_id,
                    is_representative: i == best,
                });
            }
        }
    }
    Ok(out)
}

/// Misses per epoch after `latest`: the later views that should have seen an object at `x` and have no
/// candidate of the category within r_o of it.
fn later_misses(
    t: &Time,
    x: &Point3<f64>,
    latest: u32,
    same_category: &[Member<'_>],
    params: &Params,
) -> BTreeMap<u32, u32> {
    let mut out = BTreeMap::new();
    for v in t.later.iter().filter(|v| v.epoch > latest) {
        if !should_see(v, x, &params.time) {
            continue;
        }
        let detected = same_category.iter().any(|m| {
            m.row.node_id == v.node_id
                && m.row.view_index == v.view_index
                && (m.object.x - x.x).hypot(m.object.y - x.y) <= params.cluster_radius_m
        });
        if !detected {
            *out.entry(v.epoch).or_insert(0) += 1;
        }
    }
    out
}

/// Connected components, each listed in member order, ordered by their first member.
fn components(members: &[Member<'_>], mesh: &NavMesh, params: &Params, out: &mut Output) -> Vec<Vec<usize>> {
    let n = members.len();
    let cell = params.cluster_radius_m.max(1e-6);
    let key = |p: &Point3<f64>| ((p.x / cell).floor() as i64, (p.y / cell).floor() as i64);
    let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    let mut uf = UnionFind((0..n).collect());
    for i in 0..n {
        let (cx, cy) = key(&members[i].object);
        let mut near: Vec<usize> = Vec::new();
        for dx in -1..=1 {
            for dy in -1..=1 {
                if let Some(list) = grid.get(&(cx + dx, cy + dy)) {
                    near.extend(list);
                }
            }
        }
        near.sort_unstable();
        for j in near {
            let (a, b) = (&members[i].object, &members[j].object);
            if (a.z - b.z).abs() > params.vertical_tolerance_m || (a.x - b.x).hypot(a.y - b.y) > params.cluster_radius_m
            {
                continue;
            }
            out.close_pairs += 1;
            if uf.find(i) == uf.find(j) {
                continue;
            }
            let (Some(li), Some(lj)) = (members[i].loc, members[j].loc) else { continue };
            out.geodesic_calls += 1;
            if mesh.geodesic_within(&li, &lj, params.max_stop_geodesic_m).is_some() {
                uf.union(i, j);
            }
        }
        grid.entry((cx, cy)).or_default().push(i);
    }
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut index_of_root: HashMap<usize, usize> = HashMap::new();
    for i in 0..n {
        let r = uf.find(i);
        let g = *index_of_root.entry(r).or_insert_with(|| {
            groups.push(Vec::new());
            groups.len() - 1
        });
        groups[g].push(i);
    }
    groups
}
