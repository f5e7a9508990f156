//! **ground** → `candidates`, the residual layer H^R (REFERENCE.md §2.3–§4): each kept detection is
//! grounded in 3-D through its view's depth and pose, and given a reachable STOP pose.
//!
//! Per detection: the 7×7 depth patch median at the box centre (valid in (0.2, 6) m), back-projection through
//! the view's camera pose (paper Eq. 2), the standoff ρ = 0.8 m from the object toward the source node's base
//! in the ground plane at the base height (Eq. 3), the nearest navigable point, and a path from the source
//! node. Every detection gets a row: `ok`, or `no_view`, `no_depth`, `degenerate_direction`, `snap_failed`,
//! `unreachable`, so drops are counted in SQL, not lost.

use std::collections::BTreeMap;

use nalgebra::{Point3, Quaternion, Translation3, UnitQuaternion};
use sstg_core::camera::CameraModel;
use sstg_core::depth::{DepthView, patch_median};
use sstg_core::frames::{Pose, yaw_toward};
use sstg_core::geometry::{StandoffParams, back_project, standoff};
use sstg_tables::Table as _;
use sstg_tables::candidates::CandidateRow;
use sstg_tables::detections::{DetectionRow, Status as DetectionStatus};
use sstg_tables::frames::FrameRow;
use sstg_tables::nodes::NodeRow;
use sstg_tables::views::ViewRow;

use crate::error::{Error, Result};
use crate::navspace::NavSpace;
use sstg_stage_api::{Ctx, Input, Port, Report, Stage, bounded};

/// Stage name.
pub const NAME: &str = <Ground as Stage>::NAME;

/// The stage.
pub struct Ground;

impl Stage for Ground {
    type Params = Params;
    type Error = Error;
    const NAME: &'static str = "ground";
    /// 2: geodesics from the corner graph (exact where polyanya was not).
    /// 3: reads `views` schema 2 (survey epochs); output unchanged.
    const VERSION: u32 = 3;
    const ABOUT: &'static str =
        "Detections → candidates (H^R): depth, back-projection, standoff 0.8 m, snap, reachability";
    const OUTPUTS: &'static [Port] = &[Port::table::<CandidateRow>()];
    const NAV: bool = true;

    fn check(p: &Params) -> Result<()> {
        bounded("ground.standoff_m", p.standoff_m, (0.0, true), 10.0)?;
        bounded("ground.min_direction_m", p.min_direction_m, (0.0, false), 10.0)?;
        bounded("ground.max_depth_m", p.max_depth_m, (0.0, true), 100.0)?;
        Ok(bounded("ground.snap_max_m", p.snap_max_m, (0.0, false), 10.0)?)
    }

    fn inputs(_: &Params) -> Result<Vec<Input>> {
        Ok(vec![
            Input::table::<NodeRow>(),
            Input::table::<ViewRow>(),
            Input::table::<FrameRow>(),
            Input::table::<DetectionRow>(),
        ])
    }

    fn run(params: &Params, ctx: &Ctx<'_>) -> Result<Report> {
        let (nodes, views, detections) = (ctx.read()?, ctx.read()?, ctx.read()?);
        // Depth is read one scene at a time, inside each scene's work: the survey's frames are never all in memory.
        let frames = Frames::Table(ctx.path(FrameRow::NAME)?);
        let inputs = Inputs { nodes: &nodes, views: &views, frames, detections: &detections };
        let o = run(&inputs, ctx.nav::<NavSpace>()?, params)?;
        let mut r = Report::default();
        ctx.put(&mut r, &o.candidates)?;
        r.count("candidates", &o.statuses);
        r.details.push(format!("candidates: {}", r.counts_line("candidates")));
        r.summary = format!(
            "ground: {} candidates ({} ok)",
            o.candidates.len(),
            o.statuses.get(Status::Ok.as_str()).copied().unwrap_or(0)
        );
        Ok(r)
    }
}

/// Candidate statuses (the `candidates.status` vocabulary).
pub use sstg_tables::candidates::Status;

/// Parameters (the authors' `rgbd_fusion` defaults).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// ρ, metres.
    pub standoff_m: f64,
    /// Below this horizontal object–source distance there is no direction, metres.
    pub min_direction_m: f64,
    /// Depths at or beyond this are invalid, metres.
    pub max_depth_m: f64,
    /// Largest distance the standoff may be moved to reach navigable space (Detour's search box
    /// half-width is 2 m), metres.
    pub snap_max_m: f64,
    /// Ground only this detector's detections (the `backend` column); empty: the only one present.
    pub backend: String,
}

impl Default for Params {
    fn default() -> Self {
        Self { standoff_m: 0.8, min_direction_m: 0.2, max_depth_m: 6.0, snap_max_m: 2.0, backend: String::new() }
    }
}

/// Inputs.
#[derive(Debug, Clone, Copy)]
pub struct Inputs<'a> {
    /// `nodes`.
    pub nodes: &'a [NodeRow],
    /// `views`.
    pub views: &'a [ViewRow],
    /// `frames` (depth).
    pub frames: Frames<'a>,
    /// `detections`.
    pub detections: &'a [DetectionRow],
}

/// Where the depth images come from.
#[derive(Debug, Clone, Copy)]
pub enum Frames<'a> {
    /// Rows in memory.
    Rows(&'a [FrameRow]),
    /// The `frames` table under this directory, read a scene at a time.
    Table(&'a std::path::Path),
}

impl<'a> Frames<'a> {
    /// Scene `scene`'s frames of the views that `dets` name (borrowed rows may hold others too).
    fn of_scene(self, scene: &str, dets: &[&DetectionRow]) -> Result<std::borrow::Cow<'a, [FrameRow]>> {
        let wanted: std::collections::BTreeSet<(u32, u32)> = dets
            .iter()
            .filter_map(|d| d.view_index.and_then(|v| u32::try_from(v).ok()).map(|v| (d.node_id, v)))
            .collect();
        Ok(match self {
            Self::Rows(rows) => std::borrow::Cow::Borrowed(rows),
            // Grounding reads depth only (the colour pixels, most of the table's bytes, are not decoded), and only
            // for the views with detections: a building's survey holds tens of thousands of views.
            Self::Table(dir) => std::borrow::Cow::Owned(sstg_tables::io::read_table_keeping::<FrameRow>(
                dir,
                Some(scene),
                &["rgb"],
                &|f: &FrameRow| wanted.contains(&(f.node_id, f.view_index)),
            )?),
        })
    }
}

/// Table and counts.
#[derive(Debug, Clone, Default)]
pub struct Output {
    /// `candidates`.
    pub candidates: Vec<CandidateRow>,
    /// Candidates by status.
    pub statuses: BTreeMap<String, usize>,
}

/// The backend to ground: `params.backend`, or the only one in `detections`.
pub fn choose_backend(detections: &[DetectionRow], wanted: &str) -> Result<String> {
    let mut present: Vec<&str> = detections.iter().map(|d| d.backend.as_str()).collect();
    present.sort_unstable();
    present.dedup();
    if !wanted.is_empty() {
        if present.contains(&wanted) || present.is_empty() {
            return Ok(wanted.to_owned());
        }
        return Err(Error::BadInput(format!(
            "no detections from backend {wanted:?}; the detections table has {}",
            present.join(", ")
        )));
    }
    match present.as_slice() {
        [] => Ok(String::new()),
        [one] => Ok((*one).to_owned()),
        many => Err(Error::BadInput(format!(
            "detections come from {} backends ({}); choose one with backend=NAME",
            many.len(),
            many.join(", ")
        ))),
    }
}

/// The camera pose of a view: map ← optical frame.
pub fn view_pose(v: &ViewRow) -> Pose {
    let q = UnitQuaternion::from_quaternion(Quaternion::new(v.camera_qw, v.camera_qx, v.camera_qy, v.camera_qz));
    Pose::from_parts(Translation3::new(v.camera_x_m, v.camera_y_m, v.camera_z_m), q)
}

/// The camera pose (map ← optical) and model of a view.
pub fn view_camera(v: &ViewRow) -> Result<(Pose, CameraModel)> {
    let pose = view_pose(v);
    let camera = CameraModel::from_k(v.width, v.height, [v.fx, 0.0, v.cx, 0.0, v.fy, v.cy, 0.0, 0.0, 1.0])?;
    Ok((pose, camera))
}

/// Grounds every kept detection of the chosen backend.
pub fn run(inputs: &Inputs<'_>, space: &NavSpace, params: &Params) -> Result<Output> {
    use rayon::prelude::*;
    let backend = choose_backend(inputs.detections, &params.backend)?;
    let mut scenes: Vec<&str> = inputs.detections.iter().map(|d| d.scene_id.as_str()).collect();
    scenes.sort_unstable();
    scenes.dedup();
    let per: Vec<Result<Vec<CandidateRow>>> =
        scenes.par_iter().map(|s| scene(s, inputs, &backend, space, params)).collect();
    let mut out = Output::default();
    for rows in per {
        for r in rows? {
            *out.statuses.entry(r.status.as_str().to_owned()).or_default() += 1;
            out.candidates.push(r);
        }
    }
    Ok(out)
}

fn scene(
    scene: &str,
    inputs: &Inputs<'_>,
    backend: &str,
    space: &NavSpace,
    params: &Params,
) -> Result<Vec<CandidateRow>> {
    let nodes: BTreeMap<u32, &NodeRow> =
        inputs.nodes.iter().filter(|n| n.scene_id == scene).map(|n| (n.node_id, n)).collect();
    let views: BTreeMap<(u32, u32), &ViewRow> =
        inputs.views.iter().filter(|v| v.scene_id == scene).map(|v| ((v.node_id, v.view_index), v)).collect();
    let mut dets: Vec<&DetectionRow> = inputs
        .detections
        .iter()
        .filter(|d| d.scene_id == scene && d.backend == backend && d.status == DetectionStatus::Ok)
        .collect();
    dets.sort_by_key(|d| (d.node_id, d.det_index));
    let loaded = inputs.frames.of_scene(scene, &dets)?;
    let frames: BTreeMap<(u32, u32), &FrameRow> =
        loaded.iter().filter(|f| f.scene_id == scene).map(|f| ((f.node_id, f.view_index), f)).collect();
    let mesh = space.mesh(scene)?;
    let standoff_params = StandoffParams { standoff_m: params.standoff_m, min_direction_m: params.min_direction_m };
    let mut depth_cache: BTreeMap<(u32, u32), Vec<f32>> = BTreeMap::new();
    let mut source_locs = BTreeMap::new();
    let mut rows = Vec::with_capacity(dets.len());
    for (id, d) in dets.iter().enumerate() {
        let (Some(view_index), Some(category), Some(confidence), Some(x1), Some(y1), Some(x2), Some(y2)) =
            (d.view_index, d.category.clone(), d.confidence, d.x1, d.y1, d.x2, d.y2)
        else {
            return Err(Error::BadTable {
                table: "detections",
                problem: format!(
                    "scene {scene} node {} detection {}: status ok without its fields",
                    d.node_id, d.det_index
                ),
            });
        };
        let (u, v) = (f64::midpoint(x1, x2), f64::midpoint(y1, y2));
        let view_index = view_index as u32;
        let view = views.get(&(d.node_id, view_index));
        let source = match (nodes.get(&d.node_id), view) {
            (Some(n), _) => Point3::new(n.x_m, n.y_m, n.z_m),
            (None, Some(v)) => Point3::new(v.base_x_m, v.base_y_m, v.base_z_m),
            (None, None) => {
                return Err(Error::BadTable {
                    table: "nodes",
                    problem: format!(
                        "scene {scene}: detections name node {}, which has no row and no views",
                        d.node_id
                    ),
                });
            }
        };
        let mut row = CandidateRow {
            scene_id: scene.to_owned(),
            candidate_id: id as u32,
            node_id: d.node_id,
            backend: backend.to_owned(),
            det_index: d.det_index,
            view_index,
            category,
            confidence,
            center_u: u,
            center_v: v,
            status: Status::Ok,
            depth_m: None,
            object_x_m: None,
            object_y_m: None,
            object_z_m: None,
            source_x_m: source.x,
            source_y_m: source.y,
            source_z_m: source.z,
            stop_x_m: None,
            stop_y_m: None,
            stop_z_m: None,
            stop_yaw_rad: None,
            source_geodesic_m: None,
        };
        let (Some(view), Some(frame)) = (view, frames.get(&(d.node_id, view_index))) else {
            row.status = Status::NoView;
            rows.push(row);
            continue;
        };
        let key = (d.node_id, view_index);
        // Detections come node by node: a node's depth is decoded once, and dropped at the next node.
        if depth_cache.keys().next().is_some_and(|k| k.0 != d.node_id) {
            depth_cache.clear();
        }
        if let std::collections::btree_map::Entry::Vacant(slot) = depth_cache.entry(key) {
            let depth = crate::ingest::depth_metres(frame)
                .map_err(|problem| Error::BadTable { table: "frames", problem: format!("scene {scene}: {problem}") })?;
            slot.insert(depth);
        }
        let depth = DepthView::new(frame.depth_width as usize, frame.depth_height as usize, &depth_cache[&key])?;
        let Some(z) = patch_median(&depth, u, v, params.max_depth_m as f32)? else {
            row.status = Status::NoDepth;
            rows.push(row);
            continue;
        };
        row.depth_m = Some(f64::from(z));
        let (pose, camera) = view_camera(view)?;
        let object = back_project(&pose, &camera, u, v, f64::from(z))?;
        (row.object_x_m, row.object_y_m, row.object_z_m) = (Some(object.x), Some(object.y), Some(object.z));
        let desired = match standoff(&object, &source, &standoff_params) {
            Ok(p) => p,
            Err(sstg_core::Error::DegenerateDirection { .. }) => {
                row.status = Status::DegenerateDirection;
                rows.push(row);
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        let Some(stop) = mesh.snap(&desired, params.snap_max_m) else {
            row.status = Status::SnapFailed;
            rows.push(row);
            continue;
        };
        (row.stop_x_m, row.stop_y_m, row.stop_z_m) = (Some(stop.point.x), Some(stop.point.y), Some(stop.point.z));
        row.stop_yaw_rad = Some(yaw_toward(&stop.point, &object));
        let src = *source_locs.entry(d.node_id).or_insert_with(|| mesh.snap(&source, params.snap_max_m));
        match src.and_then(|s| mesh.geodesic_between(&s, &stop)) {
            Some(g) => row.source_geodesic_m = Some(g),
            None => row.status = Status::Unreachable,
        }
        rows.push(row);
    }
    Ok(rows)
}
