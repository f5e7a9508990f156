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

use std::collections::{BTreeMap, HashMap};

use nalgebra::Point3;
use sstg_core::fusion::noisy_or;
use sstg_nav::{Location, NavMesh};
use sstg_tables::candidates::CandidateRow;
use sstg_tables::cluster_members::ClusterMemberRow;
use sstg_tables::clusters::ClusterRow;

use crate::error::{Error, Result};
use crate::navspace::NavSpace;
use crate::stage::{Ctx, Input, Port, Report, Stage, bounded};

/// Stage name.
pub const NAME: &str = <Fuse as Stage>::NAME;

/// The stage.
pub struct Fuse;

impl Stage for Fuse {
    type Params = Params;
    type Error = Error;
    const NAME: &'static str = "fuse";
    /// 2: geodesics from the corner graph (exact where polyanya was not).
    const VERSION: u32 = 2;
    const ABOUT: &'static str =
        "Candidates → clusters, cluster_members (H^F): r_o 1.2 m, r_h 1.0 m, r_g 3.0 m, support 2 or 0.92";
    const OUTPUTS: &'static [Port] = &[Port::table::<ClusterRow>(), Port::table::<ClusterMemberRow>()];
    const NAV: bool = true;

    fn check(p: &Params) -> Result<()> {
        bounded("fuse.cluster_radius_m", p.cluster_radius_m, (0.0, true), 100.0)?;
        bounded("fuse.vertical_tolerance_m", p.vertical_tolerance_m, (0.0, false), 100.0)?;
        bounded("fuse.max_stop_geodesic_m", p.max_stop_geodesic_m, (0.0, false), 1000.0)?;
        bounded("fuse.min_support", f64::from(p.min_support), (1.0, false), 1e6)?;
        bounded("fuse.keep_single_confidence", p.keep_single_confidence, (0.0, false), 1.0)
    }

    fn inputs(_: &Params) -> Result<Vec<Input>> {
        Ok(vec![Input::table::<CandidateRow>()])
    }

    fn run(params: &Params, ctx: &Ctx<'_>) -> Result<Report> {
        let candidates: Vec<CandidateRow> = ctx.read()?;
        let o = run(&candidates, ctx.space()?, params)?;
        let mut r = Report::default();
        ctx.put(&mut r, &o.clusters)?;
        ctx.put(&mut r, &o.members)?;
        let retained = o.clusters.iter().filter(|c| c.retained).count();
        r.figure("retained", retained);
        r.figure("geodesic_calls", o.geodesic_calls);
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
}

impl Default for Params {
    fn default() -> Self {
        Self {
            cluster_radius_m: 1.2,
            vertical_tolerance_m: 1.0,
            max_stop_geodesic_m: 3.0,
            min_support: 2,
            keep_single_confidence: 0.92,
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

/// Fuses every scene's `ok` candidates.
pub fn run(candidates: &[CandidateRow], space: &NavSpace, params: &Params) -> Result<Output> {
    use rayon::prelude::*;
    let mut scenes: Vec<&str> = candidates.iter().map(|c| c.scene_id.as_str()).collect();
    scenes.sort_unstable();
    scenes.dedup();
    let per: Vec<Result<Output>> = scenes.par_iter().map(|s| scene(s, candidates, space, params)).collect();
    let mut out = Output::default();
    for o in per {
        let o = o?;
        out.clusters.extend(o.clusters);
        out.members.extend(o.members);
        out.close_pairs += o.close_pairs;
        out.geodesic_calls += o.geodesic_calls;
    }
    Ok(out)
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

fn scene(scene: &str, candidates: &[CandidateRow], space: &NavSpace, params: &Params) -> Result<Output> {
    let mut ok: Vec<&CandidateRow> =
        candidates.iter().filter(|c| c.scene_id == scene && c.status == sstg_tables::candidates::Status::Ok).collect();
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
            let best = group
                .iter()
                .copied()
                .fold(group[0], |b, i| if members[i].row.confidence > members[b].row.confidence { i } else { b });
            let q = noisy_or(group.iter().map(|&i| (members[i].row.node_id, members[i].row.confidence)))?;
            let mut sources: Vec<u32> = group.iter().map(|&i| members[i].row.node_id).collect();
            sources.sort_unstable();
            sources.dedup();
            let support = sources.len() as u32;
            let b = &members[best];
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
                retained: support >= params.min_support || b.row.confidence >= params.keep_single_confidence,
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
