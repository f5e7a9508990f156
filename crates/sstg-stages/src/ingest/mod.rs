//! **ingest** → `scenes`, `nodes`, `views`, `frames`: a survey capture (`schemas/capture.md`) as tables.
//!
//! The capture is a rosbag2 directory or a bare `.mcap`, from the embedded world or a real robot. Ingest
//! checks the file as `mcap doctor` does (CRCs, schemas, channels), fills a transform buffer from `/tf` and
//! `/tf_static`, pairs each colour image with the depth image and `CameraInfo` of the same stamp, resolves the
//! camera pose `map → optical frame` at that stamp (interpolated), and assigns views to nodes. With
//! `nodes = "topic"` (the default) a view belongs to the node opened by the latest `/survey/node` at or before
//! it, and its index is the position of its colour image within the node (a dropped view leaves a gap); with
//! `nodes = "trajectory"` nodes come from the `map → base` track and a view's index is its yaw offset's
//! (0/90/180/270°), by the rule of [`crate::trajectory`]. Every view that cannot be used (no depth, no transform, an unknown
//! encoding, a size mismatch) is counted with its reason and named (topic, stamp, what was expected) in the
//! report; everything usable is still ingested, also from a truncated file.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use sstg_tables::Table as _;
use sstg_tables::frames::FrameRow;
use sstg_tables::nodes::NodeRow;
use sstg_tables::scenes::SceneRow;
use sstg_tables::views::ViewRow;

use crate::error::{Error, Result};
use crate::navspace::NavSpace;
use crate::trajectory::{NodeSource, TrajectoryParams};
use sstg_stage_api::{Ctx, Input, Port, Report as StageReport, Stage, bounded, paths};

mod accumulate;
mod decode;
mod frames;
mod surveys;

use self::frames::{Keep, Partition};
use self::surveys::surveys;
pub use decode::{MAX_IMAGE_PIXELS, compressed_size, depth_metres};

/// Stage name.
pub const NAME: &str = <Ingest as Stage>::NAME;

/// How many problems of one capture the stage report names (all are counted).
const PROBLEMS_NAMED: usize = 20;

/// The stage.
pub struct Ingest;

impl Stage for Ingest {
    type Params = Params;
    type Error = crate::Error;
    const NAME: &'static str = "ingest";
    /// 2: non-finite and non-unit poses are problems; nodes are checked against `views_per_node`.
    /// 3: `nodes = "trajectory"` (nodes from the `map → base` track); `/survey/node` output unchanged.
    /// 4: several surveys of a scene (`views.epoch`, later surveys' nodes numbered after the earlier ones').
    const VERSION: u32 = 4;
    const ABOUT: &'static str = "Survey captures (one or more surveys per scene) → scenes, nodes, views, frames";
    const OUTPUTS: &'static [Port] =
        &[Port::table::<SceneRow>(), Port::table::<NodeRow>(), Port::table::<ViewRow>(), Port::table::<FrameRow>()];
    const NAV: bool = true;

    fn check(p: &Params) -> Result<()> {
        bounded("ingest.pair_tolerance_ns", p.pair_tolerance_ns as f64, (0.0, false), 60e9)?;
        bounded("ingest.tf_tolerance_ns", p.tf_tolerance_ns as f64, (0.0, false), 3600e9)?;
        let t = &p.trajectory;
        bounded("ingest.trajectory.spacing_m", t.spacing_m, (0.0, true), 1e3)?;
        bounded("ingest.trajectory.stop_radius_m", t.stop_radius_m, (0.0, false), 1e3)?;
        bounded("ingest.trajectory.turn_deg", t.turn_deg, (0.0, false), 36_000.0)?;
        Ok(bounded("ingest.trajectory.yaw_tolerance_deg", t.yaw_tolerance_deg, (0.0, false), 45.0)?)
    }

    fn inputs(_: &Params) -> Result<Vec<Input>> {
        // The world, when given, only numbers the scenes as the world does.
        Ok(vec![Input::path(paths::CAPTURES), Input::path(paths::WORLD).optional()])
    }

    fn run(params: &Params, ctx: &Ctx<'_>) -> Result<StageReport> {
        let mut recordings = crate::capture_scenes(ctx.path(paths::CAPTURES)?)?;
        if let (Some(name), [only]) = (&ctx.scene, recordings.as_mut_slice()) {
            only.0.clone_from(name);
        }
        let world =
            if ctx.has(paths::WORLD) { Some(sstg_world::world::World::open(ctx.path(paths::WORLD)?)?) } else { None };
        let mut captures = Vec::new();
        for (i, (scene, paths)) in recordings.iter().enumerate() {
            let scene_index = match &world {
                Some(w) => w.scene_index(scene)? as u32,
                None => i as u32,
            };
            for path in paths {
                captures.push(Capture { scene_id: scene, scene_index, path });
            }
        }
        ctx.progress.message(&format!("reading {} recordings", captures.len()));
        let writer = std::sync::Mutex::new(sstg_tables::io::TableWriter::<FrameRow>::begin(ctx.out)?);
        let frame_rows = std::sync::atomic::AtomicUsize::new(0);
        let o = run_streaming(&captures, ctx.nav::<NavSpace>()?, params, &|scene| {
            let part = writer.lock().map_err(|_| poisoned())?.stream_partition(scene)?;
            Ok(Box::new(Partition { part, rows: &frame_rows }) as Box<dyn FrameSink>)
        })?;
        let writer = writer.into_inner().map_err(|_| poisoned())?;
        let frame_rows = frame_rows.into_inner();
        let mut r = StageReport::default();
        ctx.put(&mut r, &o.scenes)?;
        ctx.put(&mut r, &o.nodes)?;
        ctx.put(&mut r, &o.views)?;
        writer.finish()?;
        r.rows.insert(FrameRow::NAME.to_owned(), frame_rows);
        let mut dropped = BTreeMap::new();
        for rep in &o.reports {
            for (k, v) in &rep.dropped {
                *dropped.entry(k.clone()).or_insert(0) += v;
            }
            r.problem_examples
                .extend(rep.problems.iter().take(PROBLEMS_NAMED).map(|p| format!("{}: {p}", rep.scene_id)));
            let dropped = rep.dropped.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ");
            r.details.push(format!(
                "{}: {} messages, {} nodes, {} colour images -> {} views{}",
                rep.scene_id,
                rep.messages,
                rep.nodes,
                rep.images,
                rep.views,
                if dropped.is_empty() { String::new() } else { format!("; dropped: {dropped}") }
            ));
            for problem in rep.problems.iter().take(PROBLEMS_NAMED) {
                r.details.push(format!("  error: {problem}"));
            }
            if rep.problems.len() > PROBLEMS_NAMED {
                r.details.push(format!("  ... and {} more problems", rep.problems.len() - PROBLEMS_NAMED));
            }
        }
        r.count("dropped.views", &dropped);
        r.problems = o.problem_count();
        r.summary = format!("ingest: {} scenes, {} nodes, {} views", o.scenes.len(), o.nodes.len(), o.views.len());
        Ok(r)
    }
}

/// The capture convention's default topic names.
pub mod topics {
    /// Opens a node.
    pub const NODE: &str = "/survey/node";
    /// Dynamic transforms.
    pub const TF: &str = "/tf";
    /// Static transforms.
    pub const TF_STATIC: &str = "/tf_static";
    /// Colour `sensor_msgs/Image`.
    pub const RGB: &str = "/camera/color/image_raw";
    /// Colour `sensor_msgs/CompressedImage`.
    pub const RGB_COMPRESSED: &str = "/camera/color/image_raw/compressed";
    /// Depth aligned to colour.
    pub const DEPTH: &str = "/camera/aligned_depth_to_color/image_raw";
    /// Intrinsics.
    pub const CAMERA_INFO: &str = "/camera/color/camera_info";
    /// The navigable map.
    pub const MAP: &str = "/map";
}

/// Topic names (remappings for robots that name them otherwise).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Topics {
    /// `geometry_msgs/PoseStamped` that opens each node.
    pub node: String,
    /// `tf2_msgs/TFMessage`.
    pub tf: String,
    /// `tf2_msgs/TFMessage`, latched.
    pub tf_static: String,
    /// `sensor_msgs/Image` rgb8 or bgr8.
    pub rgb: String,
    /// `sensor_msgs/CompressedImage` JPEG or PNG (used when present).
    pub rgb_compressed: String,
    /// `sensor_msgs/Image` 16UC1 millimetres or 32FC1 metres.
    pub depth: String,
    /// `sensor_msgs/CameraInfo`.
    pub camera_info: String,
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            node: topics::NODE.into(),
            tf: topics::TF.into(),
            tf_static: topics::TF_STATIC.into(),
            rgb: topics::RGB.into(),
            rgb_compressed: topics::RGB_COMPRESSED.into(),
            depth: topics::DEPTH.into(),
            camera_info: topics::CAMERA_INFO.into(),
        }
    }
}

/// Parameters.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Topic remappings.
    pub topics: Topics,
    /// The world frame.
    pub map_frame: String,
    /// The robot base frame.
    pub base_frame: String,
    /// The camera's optical frame; empty: the colour image's `header.frame_id`.
    pub optical_frame: String,
    /// Largest stamp difference between a colour image and its depth image and `CameraInfo`, nanoseconds.
    pub pair_tolerance_ns: i64,
    /// How far beyond the recorded span of a dynamic transform a lookup may use its end value, nanoseconds.
    pub tf_tolerance_ns: i64,
    /// Keep the image bytes in `frames` (needed by ground and the replay of a real detector).
    pub keep_frames: bool,
    /// Views a node has by the survey convention (the four 90° offsets); a node with more, or two at one offset,
    /// is a problem. 0: no check.
    pub views_per_node: u32,
    /// Where nodes come from: `topic` (the `/survey/node` messages) or `trajectory` (the `map → base` track at
    /// each colour image, cut into stops and `trajectory.spacing_m` stretches; [`crate::trajectory`]).
    pub nodes: NodeSource,
    /// The trajectory rule's parameters (with `nodes = "trajectory"`).
    pub trajectory: TrajectoryParams,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            topics: Topics::default(),
            map_frame: "map".into(),
            base_frame: "base_link".into(),
            optical_frame: String::new(),
            pair_tolerance_ns: 1_000_000,
            tf_tolerance_ns: 50_000_000,
            keep_frames: true,
            views_per_node: 4,
            nodes: NodeSource::Topic,
            trajectory: TrajectoryParams::default(),
        }
    }
}

/// One capture to ingest; several with one `scene_id` are that scene's surveys, ordered by stamp.
#[derive(Debug, Clone)]
pub struct Capture<'a> {
    /// Scene id given to its rows.
    pub scene_id: &'a str,
    /// Scene index (its position in sorted order).
    pub scene_index: u32,
    /// The rosbag2 directory or `.mcap` file.
    pub path: &'a Path,
}

/// What ingest read and dropped in one capture.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Report {
    /// Scene.
    pub scene_id: String,
    /// Messages read.
    pub messages: usize,
    /// Nodes opened.
    pub nodes: usize,
    /// Colour images seen.
    pub images: usize,
    /// Views ingested.
    pub views: usize,
    /// Views dropped, by reason.
    pub dropped: BTreeMap<String, usize>,
    /// Every problem, with topic, stamp and what was expected (file damage first).
    pub problems: Vec<String>,
}

/// Tables and reports.
#[derive(Debug, Clone, Default)]
pub struct Output {
    /// `scenes`.
    pub scenes: Vec<SceneRow>,
    /// `nodes` (as surveyed).
    pub nodes: Vec<NodeRow>,
    /// `views`.
    pub views: Vec<ViewRow>,
    /// `frames`.
    pub frames: Vec<FrameRow>,
    /// Per capture.
    pub reports: Vec<Report>,
}

impl Output {
    /// Problems over all captures.
    pub fn problem_count(&self) -> usize {
        self.reports.iter().map(|r| r.problems.len()).sum()
    }
}

/// A lock whose holder panicked (the panic itself is reported by the thread pool).
fn poisoned() -> Error {
    Error::Internal("a thread panicked while ingesting".into())
}

/// Where one scene's frames go as they are read, in key order (node, view), a batch at a time.
pub trait FrameSink: Send {
    /// Takes the next frames.
    fn push(&mut self, frames: Vec<FrameRow>) -> Result<()>;
    /// Every frame of the scene has been pushed.
    fn finish(self: Box<Self>) -> Result<()>;
}

/// Opens the sink of a scene's frames.
pub type OpenSink<'a> = dyn Fn(&str) -> Result<Box<dyn FrameSink + 'a>> + Sync + 'a;

/// Ingests each capture (in parallel over captures), keeping every frame in [`Output::frames`].
pub fn run(captures: &[Capture<'_>], space: &NavSpace, params: &Params) -> Result<Output> {
    let kept = std::sync::Mutex::new(Vec::new());
    let mut out = run_streaming(captures, space, params, &|_| Ok(Box::new(Keep(&kept)) as Box<dyn FrameSink>))?;
    out.frames = kept.into_inner().map_err(|_| poisoned())?;
    out.frames.sort_by(|a, b| (&a.scene_id, a.node_id, a.view_index).cmp(&(&b.scene_id, b.node_id, b.view_index)));
    Ok(out)
}

/// Ingests each capture (in parallel over captures), handing each scene's frames to the sink `open` gives for
/// it, a batch at a time, so memory holds a bounded window of images, not the survey ([`fill_frames`]).
/// [`Output::frames`] stays empty.
pub fn run_streaming(
    captures: &[Capture<'_>],
    space: &NavSpace,
    params: &Params,
    open: &OpenSink<'_>,
) -> Result<Output> {
    use rayon::prelude::*;
    // Several recordings of one scene are its surveys, read together (in parallel over scenes).
    let mut scenes: Vec<Vec<&Capture<'_>>> = Vec::new();
    for c in captures {
        match scenes.iter_mut().find(|g| g[0].scene_id == c.scene_id) {
            Some(g) => g.push(c),
            None => scenes.push(vec![c]),
        }
    }
    let per: Vec<Result<Output>> = scenes.par_iter().map(|g| surveys(g, space, params, open)).collect();
    let mut out = Output::default();
    for o in per {
        let o = o?;
        out.scenes.extend(o.scenes);
        out.nodes.extend(o.nodes);
        out.views.extend(o.views);
        out.reports.extend(o.reports);
    }
    Ok(out)
}

pub(crate) fn strip(frame: &str) -> &str {
    frame.strip_prefix('/').unwrap_or(frame)
}

pub(crate) fn isometry(t: &sstg_ros::msg::Transform) -> Isometry3<f64> {
    let q = UnitQuaternion::from_quaternion(Quaternion::new(t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z));
    Isometry3::from_parts(Translation3::new(t.translation.x, t.translation.y, t.translation.z), q)
}
