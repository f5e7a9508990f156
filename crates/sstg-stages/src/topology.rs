//! **topology** → `nodes`, `edges`: the goal-independent survey graph of each scene (REFERENCE.md §1): a
//! navigable pool of 12,000 points (seed 20260719 + scene index), greedy farthest-point cover at r = 0.8 m,
//! edges to the 8 nearest neighbours within 2.4 m straight and 3.84 m geodesic. Beyond HM3D's scale the pool
//! and the node cap follow the navigable area (`sstg_nav::topology`); a cover that still ends above r, or a pool
//! too sparse to measure one on, is a warning in the report and on stderr.

use std::time::Instant;

use sstg_nav::topology::{Count, TopologyParams, build_topology};
use sstg_tables::edges::EdgeRow;
use sstg_tables::nodes::NodeRow;

use crate::error::Result;
use crate::navspace::NavSpace;
use sstg_stage_api::{Ctx, Input, Port, Report, Stage, bounded};

/// Stage name.
pub const NAME: &str = <Topology as Stage>::NAME;

/// The stage.
pub struct Topology;

impl Stage for Topology {
    type Params = Params;
    type Error = crate::Error;
    const NAME: &'static str = "topology";
    /// 2: geodesics from the corner graph (exact where polyanya was not). 3: pool size and node cap `auto`
    /// (derived from the area; the paper's values at its scale).
    const VERSION: u32 = 3;
    const ABOUT: &'static str =
        "Navmesh → nodes, edges (farthest-point cover, r = 0.8 m, 8 neighbours, 2.4 m / 3.84 m)";
    const OUTPUTS: &'static [Port] = &[Port::table::<NodeRow>(), Port::table::<EdgeRow>()];
    const NAV: bool = true;

    fn check(p: &Params) -> Result<()> {
        bounded("topology.cover_radius_m", p.cover_radius_m, (0.0, true), 100.0)?;
        bounded("topology.max_edge_m", p.max_edge_m, (0.0, true), 1000.0)?;
        bounded("topology.max_edge_geodesic_m", p.max_edge_geodesic_m, (0.0, true), 1000.0)?;
        if let Count::Fixed(n) = p.pool_size {
            bounded("topology.pool_size", n as f64, (1.0, false), 10_000_000.0)?;
        }
        if let Count::Fixed(n) = p.max_nodes {
            bounded("topology.max_nodes", n as f64, (1.0, false), 10_000_000.0)?;
        }
        Ok(bounded("topology.neighbors", p.neighbors as f64, (1.0, false), 1000.0)?)
    }

    fn inputs(_: &Params) -> Result<Vec<Input>> {
        Ok(Vec::new())
    }

    fn run(params: &Params, ctx: &Ctx<'_>) -> Result<Report> {
        let space = ctx.nav::<NavSpace>()?;
        let scenes = space.scenes(ctx.scene.as_deref())?;
        let o = run(&scenes, space, params)?;
        let mut r = Report::default();
        ctx.put(&mut r, &o.nodes)?;
        ctx.put(&mut r, &o.edges)?;
        for s in &o.report {
            r.details.push(format!(
                "{}: {:.0} m², pool {}, {} nodes of at most {} (cover radius {:.4} m), {} edges from {} geodesic \
                 queries, {:.2} s",
                s.scene_id,
                s.area_m2,
                s.pool,
                s.nodes,
                s.max_nodes,
                s.cover_radius_m,
                s.edges,
                s.geodesic_calls,
                s.seconds
            ));
            r.notes.extend(s.warnings.iter().map(|w| format!("{WARNING}{}: {w}", s.scene_id)));
        }
        r.summary = format!("topology: {} nodes, {} edges in {} scenes", o.nodes.len(), o.edges.len(), scenes.len());
        Ok(r)
    }
}

/// How a note that people must see starts (`sstg run` and `sstg stage` print it on stderr).
pub const WARNING: &str = sstg_stage_api::WARNING;

/// Parameters: sstg-nav's, where `seed` is the base the scene index is added to.
pub type Params = TopologyParams;

/// What one scene gave.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneReport {
    /// Scene.
    pub scene_id: String,
    /// Navigable area, m².
    pub area_m2: f64,
    /// Pool points drawn.
    pub pool: usize,
    /// Nodes.
    pub nodes: usize,
    /// The node cap the cover ran with.
    pub max_nodes: usize,
    /// Edges.
    pub edges: usize,
    /// Empirical cover radius, metres.
    pub cover_radius_m: f64,
    /// Geodesic queries made for edges.
    pub geodesic_calls: usize,
    /// Seconds.
    pub seconds: f64,
    /// What is wrong with the cover, for people ([`sstg_nav::topology::Topology::warnings`]).
    pub warnings: Vec<String>,
}

/// The stage's tables and report.
#[derive(Debug, Clone, Default)]
pub struct Output {
    /// `nodes`.
    pub nodes: Vec<NodeRow>,
    /// `edges`.
    pub edges: Vec<EdgeRow>,
    /// Per scene.
    pub report: Vec<SceneReport>,
}

/// Builds the topology of each `(scene, scene index)`.
pub fn run(scenes: &[(String, u32)], space: &NavSpace, params: &Params) -> Result<Output> {
    use rayon::prelude::*;
    let per: Vec<Result<Output>> = scenes.par_iter().map(|(scene, index)| one(scene, *index, space, params)).collect();
    let mut out = Output::default();
    for o in per {
        let o = o?;
        out.nodes.extend(o.nodes);
        out.edges.extend(o.edges);
        out.report.extend(o.report);
    }
    Ok(out)
}

/// The `nodes` and `edges` rows of one scene's topology (`seed` is the pool seed it was drawn with).
pub fn rows(
    scene: &str,
    seed: u64,
    mesh: &sstg_nav::NavMesh,
    topo: &sstg_nav::topology::Topology,
) -> (Vec<NodeRow>, Vec<EdgeRow>) {
    let nodes = topo
        .nodes
        .iter()
        .enumerate()
        .map(|(i, l)| NodeRow {
            scene_id: scene.to_owned(),
            node_id: i as u32,
            x_m: l.point.x,
            y_m: l.point.y,
            z_m: l.point.z,
            yaw_rad: 0.0,
            floor: mesh.layers()[l.layer].floor,
            source: "uniform_farthest_point".into(),
            sampling_seed: Some(seed as i64),
        })
        .collect();
    let edges = topo
        .edges
        .iter()
        .map(|e| EdgeRow {
            scene_id: scene.to_owned(),
            source_node: e.source as u32,
            target_node: e.target as u32,
            euclidean_m: e.euclidean_m,
            geodesic_m: e.geodesic_m,
        })
        .collect();
    (nodes, edges)
}

/// Edges over nodes the topology did not place (a robot's own, from ingest), by the topology's edge rule
/// (`params`' neighbours, straight-line and geodesic limits) on `mesh`. A node off the mesh (farther than 0.5 m)
/// gets no edge.
pub fn edges_over(scene: &str, nodes: &[NodeRow], mesh: &sstg_nav::NavMesh, params: &Params) -> Vec<EdgeRow> {
    let placed: Vec<(u32, sstg_nav::Location)> = nodes
        .iter()
        .filter(|n| n.scene_id == scene)
        .filter_map(|n| mesh.snap(&nalgebra::Point3::new(n.x_m, n.y_m, n.z_m), 0.5).map(|l| (n.node_id, l)))
        .collect();
    let locations: Vec<sstg_nav::Location> = placed.iter().map(|(_, l)| *l).collect();
    let (edges, _) = sstg_nav::topology::build_edges(mesh, &locations, params);
    edges
        .iter()
        .map(|e| EdgeRow {
            scene_id: scene.to_owned(),
            source_node: placed[e.source].0,
            target_node: placed[e.target].0,
            euclidean_m: e.euclidean_m,
            geodesic_m: e.geodesic_m,
        })
        .collect()
}

fn one(scene: &str, index: u32, space: &NavSpace, params: &Params) -> Result<Output> {
    let started = Instant::now();
    let mesh = space.mesh(scene)?;
    let seed = params.seed + u64::from(index);
    let topo = build_topology(&mesh, &TopologyParams { seed, ..*params });
    let (nodes, edges) = rows(scene, seed, &mesh, &topo);
    let report = SceneReport {
        scene_id: scene.to_owned(),
        area_m2: topo.area_m2,
        pool: topo.pool.len(),
        nodes: topo.nodes.len(),
        max_nodes: topo.max_nodes,
        edges: topo.edges.len(),
        cover_radius_m: topo.cover_radius_m,
        geodesic_calls: topo.geodesic_calls,
        seconds: started.elapsed().as_secs_f64(),
        warnings: topo.warnings(),
    };
    Ok(Output { nodes, edges, report: vec![report] })
}
