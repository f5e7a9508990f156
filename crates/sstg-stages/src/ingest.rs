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

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion};
use sstg_core::camera::CameraModel;
use sstg_core::frames::yaw_of;
use sstg_core::tf::TfBuffer;
use sstg_ros::msg::{CameraInfo, CompressedImage, Image, Message, PoseStamped, TfMessage};
use sstg_ros::read::{RawMessage, read_recording_each};
use sstg_tables::Table as _;
use sstg_tables::frames::FrameRow;
use sstg_tables::nodes::NodeRow;
use sstg_tables::scenes::SceneRow;
use sstg_tables::views::ViewRow;

use crate::error::{Error, Result};
use crate::navspace::NavSpace;
use crate::trajectory::{NodeSource, Sample, TrajectoryParams};
use sstg_stage_api::{Ctx, Input, Port, Report as StageReport, Stage, bounded, paths};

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

/// A sink that writes a scene's partition of `frames` as the frames come (the stage).
struct Partition<'a> {
    part: sstg_tables::io::PartitionStream<FrameRow>,
    rows: &'a std::sync::atomic::AtomicUsize,
}

impl FrameSink for Partition<'_> {
    fn push(&mut self, frames: Vec<FrameRow>) -> Result<()> {
        self.part.push(&frames)?;
        self.rows.fetch_add(frames.len(), std::sync::atomic::Ordering::Relaxed);
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<()> {
        Ok(self.part.finish()?)
    }
}

/// A sink that keeps the frames (for [`run`]).
struct Keep<'a>(&'a std::sync::Mutex<Vec<FrameRow>>);

impl FrameSink for Keep<'_> {
    fn push(&mut self, frames: Vec<FrameRow>) -> Result<()> {
        self.0.lock().map_err(|_| poisoned())?.extend(frames);
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<()> {
        Ok(())
    }
}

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

struct Colour {
    stamp: i64,
    frame_id: String,
    width: u32,
    height: u32,
    encoding: String,
    data: Vec<u8>,
    topic: String,
    /// Its position among the messages of its topic with the same header stamp (0 for the first).
    occurrence: usize,
}

struct Depth {
    width: u32,
    height: u32,
    encoding: String,
    data: Vec<u8>,
    /// Its position among the usable depth images with the same stamp (the last one is kept).
    occurrence: usize,
}

/// Where a frame's images are in the recording: the colour message and the depth message, each by header
/// stamp and occurrence (the second read finds them by these).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
struct FrameRef {
    colour: (i64, usize),
    depth: (i64, usize),
}

/// Keyed by stamp; the nearest within `tol`.
fn nearest<T>(map: &BTreeMap<i64, T>, stamp: i64, tol: i64) -> Option<&T> {
    nearest_entry(map, stamp, tol).map(|(_, v)| v)
}

/// Keyed by stamp; the nearest within `tol`, with its stamp.
fn nearest_entry<T>(map: &BTreeMap<i64, T>, stamp: i64, tol: i64) -> Option<(i64, &T)> {
    let before = map.range(..=stamp).next_back();
    let after = map.range(stamp..).next();
    [before, after]
        .into_iter()
        .flatten()
        .filter(|(s, _)| (**s - stamp).abs() <= tol)
        .min_by_key(|(s, _)| (**s - stamp).abs())
        .map(|(s, v)| (*s, v))
}

fn stamp_text(ns: i64) -> String {
    format!("{}.{:09} s", ns.div_euclid(1_000_000_000), ns.rem_euclid(1_000_000_000))
}

/// One recording's first read: everything but the pixels.
struct FirstRead {
    out: Output,
    refs: Vec<FrameRef>,
    compressed: bool,
    map: Option<Vec<u8>>,
    path: std::path::PathBuf,
}

impl FirstRead {
    /// The first and last view stamps (`None` without views).
    fn span(&self) -> Option<(i64, i64)> {
        let stamps = self.out.views.iter().map(|v| v.stamp_ns);
        Some((stamps.clone().min()?, stamps.max()?))
    }
}

/// The first read of one recording: it keeps everything but the pixels and decides every node, view and
/// pairing ([`fill_frames`] takes the pixels in a second read).
fn first_read(capture: &Capture<'_>, space: &NavSpace, params: &Params) -> Result<FirstRead> {
    let mut acc = Accumulator::new(capture.scene_id, params);
    // Messages are taken as they are read, so the recording is never held whole; the reader's problems (found
    // as it reads) come first in the report, as they did when the whole recording was read first.
    let mut messages = 0;
    let rec = read_recording_each(capture.path, &mut |m| {
        messages += 1;
        acc.feed(&m);
    })?;
    acc.report.messages = messages;
    acc.report.problems.splice(0..0, rec.problems.iter().map(ToString::to_string));
    let map = acc.map.take();
    let (out, refs, compressed) = acc.finish(capture, space)?;
    Ok(FirstRead { out, refs, compressed, map, path: capture.path.to_path_buf() })
}

/// The surveys of one scene (one recording each), read twice: the first read of every recording decides the
/// order (by stamp: a later survey's views all come after the earlier one's; overlapping surveys are refused)
/// and checks that each later survey maps the same house as the first (their `/map`s agree); then each
/// survey's views get its epoch, its nodes are numbered after the earlier surveys', and the second reads take
/// the pixels, survey after survey, into the scene's one sink.
fn surveys(captures: &[&Capture<'_>], space: &NavSpace, params: &Params, open: &OpenSink<'_>) -> Result<Output> {
    let mut reads = captures.iter().map(|c| first_read(c, space, params)).collect::<Result<Vec<_>>>()?;
    let scene = captures[0].scene_id;
    if reads.len() > 1 {
        reads.sort_by_key(|r| r.span().map_or(i64::MAX, |s| s.0));
        for w in reads.windows(2) {
            if let (Some(a), Some(b)) = (w[0].span(), w[1].span())
                && b.0 <= a.1
            {
                return Err(Error::BadInput(format!(
                    "scene {scene}: the surveys {} (views {} to {}) and {} (views {} to {}) overlap in time; each \
                     survey of a scene must come after the one before it (its first view later than the other's \
                     last), which is how the surveys are ordered into epochs",
                    w[0].path.display(),
                    stamp_text(a.0),
                    stamp_text(a.1),
                    w[1].path.display(),
                    stamp_text(b.0),
                    stamp_text(b.1),
                )));
            }
        }
        for r in &reads[1..] {
            same_house(scene, &reads[0], r)?;
        }
    }
    let mut sink = if params.keep_frames { Some(open(scene)?) } else { None };
    let (mut out, mut offset, several) = (Output::default(), 0u32, reads.len() > 1);
    for (e, r) in reads.into_iter().enumerate() {
        let FirstRead { out: mut o, refs, compressed, path, .. } = r;
        let epoch = e as u32 + 1;
        let count = o.nodes.iter().map(|n| n.node_id + 1).max().unwrap_or(0);
        for n in &mut o.nodes {
            n.node_id += offset;
        }
        for v in &mut o.views {
            v.node_id += offset;
            v.epoch = epoch;
        }
        let mut stubs = std::mem::take(&mut o.frames);
        for f in &mut stubs {
            f.node_id += offset;
        }
        if let Some(sink) = sink.as_mut() {
            fill_frames(&path, params, compressed, stubs, &refs, sink.as_mut())?;
        }
        if several {
            for rep in &mut o.reports {
                rep.scene_id = format!("{scene} survey {epoch} ({}, nodes {offset}..)", path.display());
            }
        }
        if out.scenes.is_empty() {
            out.scenes = o.scenes;
        }
        out.nodes.extend(o.nodes);
        out.views.extend(o.views);
        out.reports.extend(o.reports);
        offset += count;
    }
    if let Some(sink) = sink {
        sink.finish()?;
    }
    Ok(out)
}

/// The least share of free cells two surveys' `/map`s must have in common (intersection over union) to be of
/// one house: furniture moved between surveys changes a few per cent; another floor plan most.
pub const SAME_HOUSE_IOU: f64 = 0.5;

/// Refuses `later` as a re-survey of `first` when their `/map`s show different floor plans.
fn same_house(scene: &str, first: &FirstRead, later: &FirstRead) -> Result<()> {
    use sstg_ros::msg::{Message as _, OccupancyGrid};
    let (Some(a), Some(b)) = (&first.map, &later.map) else { return Ok(()) };
    let decode = |bytes: &[u8], path: &Path| {
        OccupancyGrid::decode(bytes).map_err(|e| Error::BadFile {
            path: path.to_path_buf(),
            problem: format!("{}: cannot decode: {e}", topics::MAP),
        })
    };
    let (a, b) = (decode(a, &first.path)?, decode(b, &later.path)?);
    let iou = free_iou(&a, &b);
    if iou < SAME_HOUSE_IOU {
        return Err(Error::BadInput(format!(
            "scene {scene}: {} is not a survey of the house {} surveyed: their {} maps share {:.0} % of their free \
             space (at least {:.0} % expected of one floor plan); give each house's surveys under its own scene",
            later.path.display(),
            first.path.display(),
            topics::MAP,
            100.0 * iou,
            100.0 * SAME_HOUSE_IOU,
        )));
    }
    Ok(())
}

/// Intersection over union of two occupancy grids' free cells (value 0), each cell of `b` looked up in `a` by its
/// centre in the map frame.
fn free_iou(a: &sstg_ros::msg::OccupancyGrid, b: &sstg_ros::msg::OccupancyGrid) -> f64 {
    let frame = |g: &sstg_ros::msg::OccupancyGrid| {
        let q = &g.info.origin.orientation;
        let yaw = (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z));
        (g.info.origin.position.x, g.info.origin.position.y, yaw, f64::from(g.info.resolution))
    };
    let (ax, ay, ayaw, ares) = frame(a);
    let (bx, by, byaw, bres) = frame(b);
    let (aw, ah) = (a.info.width as usize, a.info.height as usize);
    let free = |g: &sstg_ros::msg::OccupancyGrid, i: usize| g.data.get(i).is_some_and(|v| *v == 0);
    let count_a = (0..aw * ah).filter(|&i| free(a, i)).count();
    let (mut both, mut count_b) = (0usize, 0usize);
    for row in 0..b.info.height as usize {
        for col in 0..b.info.width as usize {
            if !free(b, row * b.info.width as usize + col) {
                continue;
            }
            count_b += 1;
            let (u, v) = ((col as f64 + 0.5) * bres, (row as f64 + 0.5) * bres);
            let (x, y) = (bx + u * byaw.cos() - v * byaw.sin(), by + u * byaw.sin() + v * byaw.cos());
            let (dx, dy) = (x - ax, y - ay);
            let (u, v) = (dx * ayaw.cos() + dy * ayaw.sin(), -dx * ayaw.sin() + dy * ayaw.cos());
            let (c, r) = ((u / ares).floor(), (v / ares).floor());
            if c >= 0.0 && r >= 0.0 && (c as usize) < aw && (r as usize) < ah && free(a, r as usize * aw + c as usize) {
                both += 1;
            }
        }
    }
    let union = count_a + count_b - both;
    if union == 0 { 1.0 } else { both as f64 / union as f64 }
}

/// Bytes of frames handed to a sink at once (each batch is a row group of `frames`).
const FRAME_BATCH_BYTES: usize = 32 << 20;

/// The second read: fills `stubs` (frames without pixels, in any order) with their colour and depth images,
/// found by stamp and occurrence (`refs`, one per stub), and hands them to `sink` in key order. Memory holds only
/// the images whose partner or predecessor in key order has not streamed past yet, and one batch.
fn fill_frames(
    path: &Path,
    params: &Params,
    compressed: bool,
    mut stubs: Vec<FrameRow>,
    refs: &[FrameRef],
    sink: &mut dyn FrameSink,
) -> Result<()> {
    use std::collections::HashMap;
    let t = &params.topics;
    let colour_topic = if compressed { t.rgb_compressed.as_str() } else { t.rgb.as_str() };
    let colour_type = if compressed { CompressedImage::TYPE } else { Image::TYPE };
    // Emission order: by key.
    let mut order: Vec<usize> = (0..stubs.len()).collect();
    order.sort_by_key(|&i| (stubs[i].node_id, stubs[i].view_index));
    let mut position = vec![0; stubs.len()];
    for (p, &i) in order.iter().enumerate() {
        position[i] = p;
    }
    let mut need_colour: HashMap<(i64, usize), usize> = HashMap::new();
    let mut need_depth: HashMap<(i64, usize), Vec<usize>> = HashMap::new();
    for (i, r) in refs.iter().enumerate() {
        need_colour.insert(r.colour, i);
        need_depth.entry(r.depth).or_default().push(i);
    }
    let depth_stamps: std::collections::HashSet<i64> = need_depth.keys().map(|k| k.0).collect();
    let (mut colour_seen, mut depth_seen) = (HashMap::<i64, usize>::new(), HashMap::<i64, usize>::new());
    let mut missing: Vec<u8> = vec![2; stubs.len()]; // images still to come per stub
    let mut ready: BTreeMap<usize, FrameRow> = BTreeMap::new();
    let (mut next, mut batch, mut batch_bytes) = (0usize, Vec::new(), 0usize);
    let mut failed: Option<Error> = None;
    let mut slots: Vec<Option<FrameRow>> = stubs.drain(..).map(Some).collect();
    let mut done = |i: usize, slots: &mut Vec<Option<FrameRow>>, failed: &mut Option<Error>| {
        missing[i] -= 1;
        if missing[i] > 0 {
            return;
        }
        if let Some(f) = slots[i].take() {
            ready.insert(position[i], f);
        }
        while let Some(f) = ready.remove(&next) {
            batch_bytes += f.rgb.len() + f.depth.len();
            batch.push(f);
            next += 1;
            if batch_bytes >= FRAME_BATCH_BYTES {
                batch_bytes = 0;
                if let Err(e) = sink.push(std::mem::take(&mut batch)) {
                    failed.get_or_insert(e);
                }
            }
        }
    };
    read_recording_each(path, &mut |m| {
        if failed.is_some() {
            return;
        }
        if m.topic == colour_topic && m.type_name == colour_type {
            let stamp = header_stamp(&m, compressed);
            let n = colour_seen.entry(stamp).or_default();
            let key = (stamp, *n);
            *n += 1;
            let Some(i) = need_colour.remove(&key) else { return };
            let colour = if compressed {
                CompressedImage::decode(&m.data)
                    .map_err(|e| e.to_string())
                    .and_then(|c| compressed_colour(&c, &m.topic))
            } else {
                Image::decode(&m.data).map_err(|e| e.to_string()).and_then(|img| raw_colour(img, &m.topic))
            };
            match (colour, slots[i].as_mut()) {
                (Ok(c), Some(f)) => f.rgb = c.data,
                (Err(why), _) => {
                    failed.get_or_insert(Error::Internal(format!("{}: the second read of {why}", path.display())));
                    return;
                }
                (Ok(_), None) => {}
            }
            done(i, &mut slots, &mut failed);
        } else if m.topic == t.depth && m.type_name == Image::TYPE {
            let Ok(img) = Image::decode(&m.data) else { return };
            let stamp = img.header.stamp.to_ns();
            if !depth_stamps.contains(&stamp) {
                return;
            }
            let Ok(d) = depth_image(&img) else { return };
            let n = depth_seen.entry(stamp).or_default();
            let key = (stamp, *n);
            *n += 1;
            let Some(users) = need_depth.remove(&key) else { return };
            for i in users {
                if let Some(f) = slots[i].as_mut() {
                    f.depth.clone_from(&d.data);
                }
                done(i, &mut slots, &mut failed);
            }
        }
    })?;
    if let Some(e) = failed {
        return Err(e);
    }
    if next < order.len() {
        let f = &order[next];
        return Err(Error::Internal(format!(
            "{}: the second read did not find the images of frame {} (of {} frames); the file changed while it was read?",
            path.display(),
            f,
            order.len()
        )));
    }
    sink.push(batch)
}

/// A colour topic's images, in arrival order; a bad image still takes its place in the node's view order.
#[derive(Default)]
struct ColourTrack {
    images: usize,
    colours: Vec<Result<Colour, (i64, String)>>,
    problems: Vec<String>,
    /// Messages seen per header stamp (a colour's occurrence).
    seen: BTreeMap<i64, usize>,
}

/// What ingest keeps of a recording while it reads it, message by message, one accumulator per topic: the
/// transform buffer, the node openings, the colour images (raw and compressed: compressed wins when the
/// capture has it), the depth images and the camera infos by stamp. [`Accumulator::finish`] assembles the
/// nodes and views.
struct Accumulator<'p> {
    scene: String,
    params: &'p Params,
    report: Report,
    tf: TfBuffer,
    node_opens: Vec<(i64, PoseStamped)>,
    raw: ColourTrack,
    compressed: ColourTrack,
    depths: BTreeMap<i64, Depth>,
    /// Usable depth images seen per stamp (a depth's occurrence).
    depth_seen: BTreeMap<i64, usize>,
    infos: BTreeMap<i64, CameraInfo>,
    /// The last `/map` message's CDR bytes (a later survey's map is compared with the first's).
    map: Option<Vec<u8>>,
}

/// A view that cannot be used: the reason it is counted under, and the problem named.
type Dropped = (&'static str, String);

impl<'p> Accumulator<'p> {
    fn new(scene: &str, params: &'p Params) -> Self {
        Self {
            scene: scene.to_owned(),
            params,
            report: Report { scene_id: scene.to_owned(), ..Default::default() },
            tf: TfBuffer::new(params.tf_tolerance_ns),
            node_opens: Vec::new(),
            raw: ColourTrack::default(),
            compressed: ColourTrack::default(),
            depths: BTreeMap::new(),
            depth_seen: BTreeMap::new(),
            infos: BTreeMap::new(),
            map: None,
        }
    }

    /// Whether `m` has type `ty`; a problem named with its topic and stamp when not.
    fn typed(m: &RawMessage, ty: &str) -> Result<(), String> {
        if m.type_name == ty {
            return Ok(());
        }
        Err(format!(
            "{} at {}: type {:?}; expected {ty} (remap the topic if this robot publishes it elsewhere)",
            m.topic,
            stamp_text(m.log_time_ns as i64),
            m.type_name
        ))
    }

    fn decode_problem(m: &RawMessage) -> impl Fn(sstg_ros::Error) -> String + '_ {
        move |e| format!("{} at {}: cannot decode: {e}", m.topic, stamp_text(m.log_time_ns as i64))
    }

    /// Takes one message of the recording, in log order.
    fn feed(&mut self, m: &RawMessage) {
        let t = &self.params.topics;
        let problem = if m.topic == t.tf || m.topic == t.tf_static {
            self.on_tf(m, m.topic == t.tf_static)
        } else if m.topic == t.node {
            self.on_node(m)
        } else if m.topic == t.rgb || m.topic == t.rgb_compressed {
            // A type problem on a colour topic counts only if that topic's images are the ones ingested.
            let compressed = m.topic == t.rgb_compressed;
            if let Err(p) = self.on_colour(m, compressed) {
                let track = if compressed { &mut self.compressed } else { &mut self.raw };
                track.problems.push(p);
            }
            Ok(())
        } else if m.topic == t.depth {
            self.on_depth(m)
        } else if m.topic == t.camera_info {
            self.on_camera_info(m)
        } else if m.topic == topics::MAP {
            self.map = Some(m.data.clone());
            Ok(())
        } else {
            Ok(())
        };
        if let Err(p) = problem {
            self.report.problems.push(p);
        }
    }

    fn on_tf(&mut self, m: &RawMessage, is_static: bool) -> Result<(), String> {
        Self::typed(m, TfMessage::TYPE)?;
        let msg = TfMessage::decode(&m.data).map_err(Self::decode_problem(m))?;
        for ts in msg.transforms {
            let (t, q) = (&ts.transform.translation, &ts.transform.rotation);
            if let Err(why) = rigid([t.x, t.y, t.z], [q.x, q.y, q.z, q.w]) {
                // The transform is left out (a lookup through it fails, naming the view), and counted here.
                self.report.problems.push(format!(
                    "{} at {}: transform {} -> {}: {why}",
                    m.topic,
                    stamp_text(ts.header.stamp.to_ns()),
                    strip(&ts.header.frame_id),
                    strip(&ts.child_frame_id)
                ));
                continue;
            }
            self.tf.insert(
                strip(&ts.header.frame_id),
                strip(&ts.child_frame_id),
                ts.header.stamp.to_ns(),
                isometry(&ts.transform),
                is_static,
            );
        }
        Ok(())
    }

    fn on_node(&mut self, m: &RawMessage) -> Result<(), String> {
        Self::typed(m, PoseStamped::TYPE)?;
        let p = PoseStamped::decode(&m.data).map_err(Self::decode_problem(m))?;
        let (t, q) = (&p.pose.position, &p.pose.orientation);
        rigid([t.x, t.y, t.z], [q.x, q.y, q.z, q.w]).map_err(|why| {
            format!("{} at {}: node pose: {why}; the node is left out", m.topic, stamp_text(p.header.stamp.to_ns()))
        })?;
        self.node_opens.push((p.header.stamp.to_ns(), p));
        Ok(())
    }

    fn on_colour(&mut self, m: &RawMessage, compressed: bool) -> Result<(), String> {
        Self::typed(m, if compressed { CompressedImage::TYPE } else { Image::TYPE })?;
        let colour = if compressed {
            CompressedImage::decode(&m.data)
                .map_err(Self::decode_problem(m))
                .and_then(|c| compressed_colour(&c, &m.topic))
        } else {
            Image::decode(&m.data).map_err(Self::decode_problem(m)).and_then(|i| raw_colour(i, &m.topic))
        };
        let track = if compressed { &mut self.compressed } else { &mut self.raw };
        track.images += 1;
        let stamp = match &colour {
            Ok(c) => c.stamp,
            Err(_) => header_stamp(m, compressed),
        };
        let occurrence = {
            let n = track.seen.entry(stamp).or_default();
            *n += 1;
            *n - 1
        };
        // The pixels are not kept: the second read (`fill_frames`) takes them for the views that use them.
        let colour = colour.map(|c| Colour { data: Vec::new(), occurrence, ..c });
        track.colours.push(colour.map_err(|problem| (stamp, problem)));
        Ok(())
    }

    fn on_depth(&mut self, m: &RawMessage) -> Result<(), String> {
        Self::typed(m, Image::TYPE)?;
        let img = Image::decode(&m.data).map_err(Self::decode_problem(m))?;
        let stamp = img.header.stamp.to_ns();
        let d = depth_image(&img).map_err(|what| format!("{} at {}: {what}", m.topic, stamp_text(stamp)))?;
        let occurrence = {
            let n = self.depth_seen.entry(stamp).or_default();
            *n += 1;
            *n - 1
        };
        self.depths.insert(stamp, Depth { data: Vec::new(), occurrence, ..d });
        Ok(())
    }

    fn on_camera_info(&mut self, m: &RawMessage) -> Result<(), String> {
        Self::typed(m, CameraInfo::TYPE)?;
        let info = CameraInfo::decode(&m.data).map_err(Self::decode_problem(m))?;
        self.infos.insert(info.header.stamp.to_ns(), info);
        Ok(())
    }

    fn drop_view(&mut self, (reason, problem): Dropped) {
        *self.report.dropped.entry(reason.to_owned()).or_default() += 1;
        self.report.problems.push(problem);
    }

    /// The nodes, the views and the scene row of everything fed; the frames without their pixels (`fill_frames`
    /// reads them), where each frame's images are, and whether the compressed colour topic was used.
    fn finish(mut self, capture: &Capture<'_>, space: &NavSpace) -> Result<(Output, Vec<FrameRef>, bool)> {
        let compressed = self.compressed.images > 0 || !self.compressed.problems.is_empty();
        let track = if compressed { std::mem::take(&mut self.compressed) } else { std::mem::take(&mut self.raw) };
        self.report.images = track.images;
        self.report.problems.extend(track.problems);
        let mut colours = track.colours;
        colours.sort_by_key(|c| match c {
            Ok(c) => c.stamp,
            Err((stamp, _)) => *stamp,
        });
        let (nodes, placed) = match self.params.nodes {
            NodeSource::Topic => self.place_by_topic(colours),
            NodeSource::Trajectory => self.place_by_trajectory(colours),
        };

        let mesh = space.mesh(&self.scene)?;
        let mut out = Output::default();
        for (k, pose) in nodes.iter().enumerate() {
            out.nodes.push(node_row(&self.scene, k as u32, pose, &mesh));
        }
        self.report.nodes = out.nodes.len();
        let mut refs = Vec::new();
        for p in placed {
            let (c, node_id, view_index) = match p {
                Ok(p) => p,
                Err(dropped) => {
                    self.drop_view(dropped);
                    continue;
                }
            };
            match self.view(&c, (node_id, view_index), out.nodes[node_id as usize].yaw_rad) {
                Ok((view, frame)) => {
                    out.views.push(view);
                    if let Some((f, at)) = frame {
                        out.frames.push(f);
                        refs.push(at);
                    }
                }
                Err(dropped) => self.drop_view(dropped),
            }
        }
        self.report.views = out.views.len();
        self.check_node_views(&out.views);
        out.scenes.push(scene_row(&self.scene, capture.scene_index, space, &mesh));
        out.reports.push(self.report);
        Ok((out, refs, compressed))
    }

    /// The nodes opened by `/survey/node`, and each colour image (in stamp order) placed in the latest node
    /// opened at or before it, at its position within the node.
    fn place_by_topic(&mut self, colours: Vec<Result<Colour, (i64, String)>>) -> (Vec<PoseStamped>, Vec<Placed>) {
        let t = &self.params.topics;
        if self.node_opens.is_empty() {
            self.report.problems.push(format!(
                "no {} message: nothing opens a node (schemas/capture.md); expected geometry_msgs/msg/PoseStamped in \
                 frame {}, or ingest.nodes = \"trajectory\" for nodes from the {} -> {} track",
                t.node, self.params.map_frame, self.params.map_frame, self.params.base_frame
            ));
        }
        self.node_opens.sort_by_key(|(s, _)| *s);
        let mut per_node: BTreeMap<u32, u32> = BTreeMap::new();
        let mut placed = Vec::with_capacity(colours.len());
        for c in colours {
            let stamp = match &c {
                Ok(c) => c.stamp,
                Err((stamp, _)) => *stamp,
            };
            let Some(k) = self.node_opens.iter().rposition(|(s, _)| *s <= stamp) else {
                let problem = format!("colour image at {}: before the first {} message", stamp_text(stamp), t.node);
                placed.push(Err(("before_first_node", problem)));
                continue;
            };
            // A view's index is its colour image's position within the node, dropped ones included, so
            // indices keep matching the survey's view order (0/90/180/270°) when a view is lost.
            let node_id = k as u32;
            let view_index = {
                let n = per_node.entry(node_id).or_default();
                *n += 1;
                *n - 1
            };
            placed.push(c.map(|c| (c, node_id, view_index)).map_err(|(_, problem)| ("bad_colour_image", problem)));
        }
        (self.node_opens.iter().map(|(_, p)| p.clone()).collect(), placed)
    }

    /// The nodes of the `map → base` track at the colour images' stamps ([`crate::trajectory`]), and the images
    /// chosen at each node's four offsets, node by node (index = offset). The node's other images are counted as
    /// `between_offsets`; an image whose base pose cannot be looked up is dropped as `no_transform`.
    fn place_by_trajectory(&mut self, colours: Vec<Result<Colour, (i64, String)>>) -> (Vec<PoseStamped>, Vec<Placed>) {
        let params = self.params;
        let mut placed = Vec::new();
        let mut track: Vec<(Colour, Sample, Isometry3<f64>)> = Vec::with_capacity(colours.len());
        for c in colours {
            let c = match c {
                Ok(c) => c,
                Err((_, problem)) => {
                    placed.push(Err(("bad_colour_image", problem)));
                    continue;
                }
            };
            match self.tf.lookup(&params.map_frame, &params.base_frame, c.stamp) {
                Ok(base) => {
                    let s = Sample { x: base.translation.x, y: base.translation.y, yaw: yaw_of(&base) };
                    track.push((c, s, base));
                }
                Err(e) => {
                    let problem = format!(
                        "{} at {}: {e}; nodes = \"trajectory\" needs the base pose {} -> {} at every colour image",
                        c.topic,
                        stamp_text(c.stamp),
                        params.map_frame,
                        params.base_frame
                    );
                    placed.push(Err(("no_transform", problem)));
                }
            }
        }
        let samples: Vec<Sample> = track.iter().map(|(_, s, _)| *s).collect();
        let found = crate::trajectory::nodes(&samples, &params.trajectory);
        let anchors: Vec<PoseStamped> = found
            .iter()
            .map(|n| {
                let (c, _, base) = &track[n.anchor];
                base_pose(&params.map_frame, c.stamp, base)
            })
            .collect();
        let mut slots: Vec<Option<Colour>> = track.into_iter().map(|(c, _, _)| Some(c)).collect();
        let mut between = 0;
        for (k, node) in found.iter().enumerate() {
            for (offset, chosen) in node.views.iter().enumerate() {
                if let Some(c) = chosen.and_then(|i| slots[i].take()) {
                    placed.push(Ok((c, k as u32, offset as u32)));
                }
            }
            between += slots[node.anchor..node.end].iter().filter(|c| c.is_some()).count();
        }
        if between > 0 {
            *self.report.dropped.entry("between_offsets".to_owned()).or_default() += between;
        }
        (anchors, placed)
    }

    /// A node with more views than the survey convention (`views_per_node`, the four 90° offsets), or two views
    /// at one yaw offset, is a problem: most likely a lost `/survey/node` merged two nodes into one.
    fn check_node_views(&mut self, views: &[ViewRow]) {
        let expected = self.params.views_per_node;
        if expected == 0 {
            return;
        }
        let mut by_node: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
        for v in views {
            by_node.entry(v.node_id).or_default().push(v.yaw_offset_deg);
        }
        for (node, mut yaws) in by_node {
            if yaws.len() > expected as usize {
                self.report.problems.push(format!(
                    "node {node}: {} views, the survey convention has {expected}; is a {} message missing (two nodes \
                     merged)?",
                    yaws.len(),
                    self.params.topics.node
                ));
                continue;
            }
            yaws.sort_by(f64::total_cmp);
            let circular = |a: f64, b: f64| ((a - b).rem_euclid(360.0)).min((b - a).rem_euclid(360.0));
            let same = (0..yaws.len()).flat_map(|i| (i + 1..yaws.len()).map(move |j| (i, j)));
            if let Some((a, _)) = same.map(|(i, j)| (yaws[i], yaws[j])).find(|&(a, b)| circular(a, b) < 1.0) {
                self.report.problems.push(format!(
                    "node {node}: two views at yaw offset {a:.1}°; expected one view per offset (0/90/180/270°)"
                ));
            }
        }
    }

    /// The view of colour image `c` (and its frame, when frames are kept), or why it cannot be used.
    fn view(
        &self,
        c: &Colour,
        (node_id, view_index): (u32, u32),
        node_yaw: f64,
    ) -> Result<(ViewRow, Option<(FrameRow, FrameRef)>), Dropped> {
        let (params, t) = (self.params, &self.params.topics);
        let at = stamp_text(c.stamp);
        let tol = params.pair_tolerance_ns;
        let (depth_stamp, depth) = nearest_entry(&self.depths, c.stamp, tol).ok_or_else(|| {
            ("no_depth", format!("{} at {at}: no depth image on {} within {tol} ns", c.topic, t.depth))
        })?;
        let info = nearest(&self.infos, c.stamp, tol).ok_or_else(|| {
            ("no_camera_info", format!("{} at {at}: no CameraInfo on {} within {tol} ns", c.topic, t.camera_info))
        })?;
        if (depth.width, depth.height) != (c.width, c.height) || (info.width, info.height) != (c.width, c.height) {
            return Err((
                "size_mismatch",
                format!(
                    "{} at {at}: colour {}x{}, depth {}x{}, CameraInfo {}x{}; expected depth aligned to colour (the same size)",
                    c.topic, c.width, c.height, depth.width, depth.height, info.width, info.height
                ),
            ));
        }
        let camera = CameraModel::from_k(c.width, c.height, info.k)
            .map_err(|e| ("bad_camera_info", format!("{} at {at}: {e}", t.camera_info)))?;
        let optical = if params.optical_frame.is_empty() { strip(&c.frame_id) } else { params.optical_frame.as_str() };
        let (map_from_optical, map_from_base) = self
            .tf
            .lookup(&params.map_frame, optical, c.stamp)
            .and_then(|cam| self.tf.lookup(&params.map_frame, &params.base_frame, c.stamp).map(|base| (cam, base)))
            .map_err(|e| {
                (
                    "no_transform",
                    format!(
                        "{} at {at}: {e}; expected {} -> {} -> {optical} on {} and {}",
                        c.topic, params.map_frame, params.base_frame, t.tf, t.tf_static
                    ),
                )
            })?;
        let base_yaw = yaw_of(&map_from_base);
        let offset = sstg_core::frames::wrap_angle(base_yaw - node_yaw).to_degrees().rem_euclid(360.0);
        let (ct, cq) = (map_from_optical.translation.vector, map_from_optical.rotation);
        let k = camera.k();
        let view = ViewRow {
            scene_id: self.scene.clone(),
            node_id,
            view_index,
            yaw_offset_deg: (offset * 1e6).round() / 1e6,
            stamp_ns: c.stamp,
            base_x_m: map_from_base.translation.x,
            base_y_m: map_from_base.translation.y,
            base_z_m: map_from_base.translation.z,
            base_yaw_rad: base_yaw,
            camera_x_m: ct.x,
            camera_y_m: ct.y,
            camera_z_m: ct.z,
            camera_qx: cq.i,
            camera_qy: cq.j,
            camera_qz: cq.k,
            camera_qw: cq.w,
            width: c.width,
            height: c.height,
            fx: k[0],
            fy: k[4],
            cx: k[2],
            cy: k[5],
            hfov_deg: camera.hfov_deg(),
            frame_id: optical.to_owned(),
            epoch: 1,
        };
        let frame = params.keep_frames.then(|| FrameRow {
            scene_id: self.scene.clone(),
            node_id,
            view_index,
            stamp_ns: c.stamp,
            rgb_encoding: c.encoding.clone(),
            rgb_width: c.width,
            rgb_height: c.height,
            rgb: c.data.clone(),
            depth_encoding: depth.encoding.clone(),
            depth_width: depth.width,
            depth_height: depth.height,
            depth: depth.data.clone(),
        });
        let at = FrameRef { colour: (c.stamp, c.occurrence), depth: (depth_stamp, depth.occurrence) };
        Ok((view, frame.map(|f| (f, at))))
    }
}

/// A colour image placed in a node: the image, the node id and the view index.
type Placed = std::result::Result<(Colour, u32, u32), Dropped>;

/// A node pose at `stamp` from a base pose: its position and its heading (yaw only, as `/survey/node` has it).
fn base_pose(map_frame: &str, stamp: i64, base: &Isometry3<f64>) -> PoseStamped {
    let t = base.translation.vector;
    let q = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_of(base));
    PoseStamped {
        header: sstg_ros::msg::Header::new(sstg_ros::msg::Time::from_ns(stamp), map_frame),
        pose: sstg_ros::msg::Pose {
            position: sstg_ros::msg::Point { x: t.x, y: t.y, z: t.z },
            orientation: sstg_ros::msg::Quaternion { x: q.i, y: q.j, z: q.k, w: q.w },
        },
    }
}

/// The `nodes` row of the node opened by `pose`.
fn node_row(scene: &str, node_id: u32, pose: &PoseStamped, mesh: &sstg_nav::NavMesh) -> NodeRow {
    let p = &pose.pose;
    let q = UnitQuaternion::from_quaternion(Quaternion::new(
        p.orientation.w,
        p.orientation.x,
        p.orientation.y,
        p.orientation.z,
    ));
    let position = Point3::new(p.position.x, p.position.y, p.position.z);
    NodeRow {
        scene_id: scene.to_owned(),
        node_id,
        x_m: position.x,
        y_m: position.y,
        z_m: position.z,
        yaw_rad: yaw_of(&Isometry3::from_parts(Translation3::identity(), q)),
        floor: mesh.snap(&position, 0.5).map_or(0, |l| mesh.layers()[l.layer].floor),
        source: "survey_capture".into(),
        sampling_seed: None,
    }
}

/// The `scenes` row of a capture's navigable space.
fn scene_row(scene: &str, scene_index: u32, space: &NavSpace, mesh: &sstg_nav::NavMesh) -> SceneRow {
    let (lo, hi) = mesh.bounds();
    let mut floors: Vec<u32> = mesh.layers().iter().map(|l| l.floor).collect();
    floors.sort_unstable();
    floors.dedup();
    SceneRow {
        scene_id: scene.to_owned(),
        scene_index,
        source: space.source().label().to_owned(),
        floor_count: floors.len() as u32,
        min_x_m: lo.x,
        min_y_m: lo.y,
        min_z_m: lo.z,
        max_x_m: hi.x,
        max_y_m: hi.y,
        max_z_m: hi.z,
        navigable_area_m2: Some(mesh.area_m2()),
    }
}

/// Whether a pose is a rigid transform: a finite translation and a finite unit quaternion (to 1e-3). A zero or
/// NaN quaternion would turn every pose through it into NaN.
fn rigid(t: [f64; 3], q: [f64; 4]) -> Result<(), String> {
    if !t.iter().all(|v| v.is_finite()) {
        return Err(format!("translation {t:?} is not finite"));
    }
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !(norm.is_finite() && (norm - 1.0).abs() <= 1e-3) {
        return Err(format!("rotation {q:?} (x, y, z, w) has norm {norm}; expected a unit quaternion"));
    }
    Ok(())
}

/// The header stamp of a colour message, or its receive time when it does not decode.
fn header_stamp(m: &RawMessage, compressed: bool) -> i64 {
    let stamp = if compressed {
        CompressedImage::decode(&m.data).map(|c| c.header.stamp.to_ns()).ok()
    } else {
        Image::decode(&m.data).map(|c| c.header.stamp.to_ns()).ok()
    };
    stamp.unwrap_or(m.log_time_ns as i64)
}

fn raw_colour(img: Image, topic: &str) -> Result<Colour, String> {
    let at = stamp_text(img.header.stamp.to_ns());
    let (w, h) = (img.width as usize, img.height as usize);
    if !matches!(img.encoding.as_str(), "rgb8" | "bgr8") {
        return Err(format!("{topic} at {at}: encoding {:?}; expected rgb8 or bgr8", img.encoding));
    }
    if w == 0 || h == 0 || (img.step as usize) < 3 * w || img.data.len() < img.step as usize * h {
        return Err(format!(
            "{topic} at {at}: {}x{} step {} with {} bytes; expected at least step x height bytes and step >= 3 x width",
            img.width,
            img.height,
            img.step,
            img.data.len()
        ));
    }
    let mut data = Vec::with_capacity(3 * w * h);
    for row in 0..h {
        let line = &img.data[row * img.step as usize..row * img.step as usize + 3 * w];
        if img.encoding == "bgr8" {
            for px in line.chunks_exact(3) {
                data.extend_from_slice(&[px[2], px[1], px[0]]);
            }
        } else {
            data.extend_from_slice(line);
        }
    }
    Ok(Colour {
        stamp: img.header.stamp.to_ns(),
        frame_id: img.header.frame_id,
        width: img.width,
        height: img.height,
        encoding: "rgb8".into(),
        data,
        topic: topic.to_owned(),
        occurrence: 0,
    })
}

fn compressed_colour(img: &CompressedImage, topic: &str) -> Result<Colour, String> {
    let at = stamp_text(img.header.stamp.to_ns());
    let format = img.format.to_ascii_lowercase();
    let (encoding, size) = if format.contains("jpeg") || format.contains("jpg") {
        let mut d = jpeg_decoder::Decoder::new(img.data.as_slice());
        d.decode().map_err(|e| format!("{topic} at {at}: the JPEG does not decode: {e}"))?;
        let info = d.info().ok_or_else(|| format!("{topic} at {at}: the JPEG has no header"))?;
        ("jpeg", (u32::from(info.width), u32::from(info.height)))
    } else if format.contains("png") {
        let decoder = png::Decoder::new(std::io::Cursor::new(img.data.as_slice()));
        let mut reader = decoder.read_info().map_err(|e| format!("{topic} at {at}: the PNG does not decode: {e}"))?;
        let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
        let frame =
            reader.next_frame(&mut buf).map_err(|e| format!("{topic} at {at}: the PNG does not decode: {e}"))?;
        ("png", (frame.width, frame.height))
    } else {
        return Err(format!("{topic} at {at}: format {:?}; expected jpeg or png", img.format));
    };
    Ok(Colour {
        stamp: img.header.stamp.to_ns(),
        frame_id: img.header.frame_id.clone(),
        width: size.0,
        height: size.1,
        encoding: encoding.into(),
        data: img.data.clone(),
        topic: topic.to_owned(),
        occurrence: 0,
    })
}

/// Depth as little-endian 16UC1 or 32FC1 rows without padding, or what is wrong with it.
fn depth_image(img: &Image) -> Result<Depth, String> {
    let bpp = match img.encoding.as_str() {
        "16UC1" | "mono16" => 2,
        "32FC1" => 4,
        other => return Err(format!("encoding {other:?}; expected 16UC1 (millimetres) or 32FC1 (metres)")),
    };
    let (w, h, step) = (img.width as usize, img.height as usize, img.step as usize);
    if w == 0 || h == 0 || step < bpp * w || img.data.len() < step * h {
        return Err(format!(
            "{}x{} step {} with {} bytes; expected at least step x height bytes and step >= {bpp} x width",
            img.width,
            img.height,
            img.step,
            img.data.len()
        ));
    }
    let mut data = Vec::with_capacity(bpp * w * h);
    for row in 0..h {
        let line = &img.data[row * step..row * step + bpp * w];
        if img.is_bigendian != 0 {
            for px in line.chunks_exact(bpp) {
                data.extend(px.iter().rev());
            }
        } else {
            data.extend_from_slice(line);
        }
    }
    let encoding = if bpp == 2 { "16UC1" } else { "32FC1" };
    Ok(Depth { width: img.width, height: img.height, encoding: encoding.into(), data, occurrence: 0 })
}

/// The depth of a frame in metres (16UC1 millimetres converted; 0 and NaN stay invalid).
pub fn depth_metres(frame: &FrameRow) -> Result<Vec<f32>, String> {
    let n = frame.depth_width as usize * frame.depth_height as usize;
    match frame.depth_encoding.as_str() {
        "16UC1" if frame.depth.len() == 2 * n => Ok(sstg_ros::msg::pixels::u16_le_over(&frame.depth, 1000.0)),
        "32FC1" if frame.depth.len() == 4 * n => Ok(sstg_ros::msg::pixels::f32_le(&frame.depth)),
        other => Err(format!(
            "frame node {} view {}: depth {other} with {} bytes for {}x{}",
            frame.node_id,
            frame.view_index,
            frame.depth.len(),
            frame.depth_width,
            frame.depth_height
        )),
    }
}
