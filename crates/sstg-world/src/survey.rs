//! The survey capture: a rosbag2 directory per scene following `schemas/capture.md`.
//!
//! The robot visits the goal-independent topology nodes (sstg-nav's farthest-point cover, seed 20260719 +
//! scene index) in node order; at each it publishes `/survey/node`, then turns in place to yaw 0/90/180/270°
//! and takes one view each: `/tf` (map → base_link), colour, aligned depth and `CameraInfo` sharing one stamp,
//! and the simulation-only `/sim/semantic/image_raw`. `/tf_static` and `/map` are latched at the start.
//! Depth goes through the survey's depth camera ([`crate::depth`]; D435-like by default).

use std::path::Path;

use nalgebra::UnitQuaternion;
use sstg_core::camera::CameraModel;
use sstg_core::frames::{base_from_optical, map_from_camera, pose_from_xyz_yaw};
use sstg_nav::topology::{TopologyParams, build_topology};
use sstg_ros::bag::{BagWriter, Qos};
use sstg_ros::msg::{
    CameraInfo, Header, Image, MapMetaData, OccupancyGrid, Point, Pose, PoseStamped, Quaternion, RegionOfInterest,
    TfMessage, Time, Transform, TransformStamped, Vector3,
};

use crate::depth::DepthModel;
use crate::error::{Error, Result, io};
use crate::house::House;
use crate::render::{Lens, View, render_with};
use crate::rng::Rng;
use crate::scene::Scene;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sstg_stage_api::{Ctx, Input, Kind, Port, Report, Stage, paths};
use sstg_tables::frames::DepthEncoding;

/// Topic names of the capture convention.
pub mod topics {
    /// The base pose on arriving at a node; opens node k.
    pub const NODE: &str = "/survey/node";
    /// Dynamic transforms.
    pub const TF: &str = "/tf";
    /// Static transforms (latched).
    pub const TF_STATIC: &str = "/tf_static";
    /// Colour images.
    pub const RGB: &str = "/camera/color/image_raw";
    /// Depth aligned to colour.
    pub const DEPTH: &str = "/camera/aligned_depth_to_color/image_raw";
    /// Camera intrinsics.
    pub const CAMERA_INFO: &str = "/camera/color/camera_info";
    /// The navigable map (latched).
    pub const MAP: &str = "/map";
    /// Simulation only: instance ids per pixel.
    pub const SEMANTIC: &str = "/sim/semantic/image_raw";
}

/// Frame ids of the capture convention.
pub mod frames {
    /// The world.
    pub const MAP: &str = "map";
    /// The robot base.
    pub const BASE: &str = "base_link";
    /// The camera body.
    pub const CAMERA: &str = "camera_link";
    /// The colour camera's optical frame.
    pub const OPTICAL: &str = "camera_color_optical_frame";
}

/// Which of the survey positions a survey visits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NodeSubset {
    /// Every one (a first survey).
    All,
    /// This fraction of them, drawn with the scene's seed and the epoch, visited in node order.
    Fraction(f64),
    /// Those inside the rooms whose ids are set in this mask (bit k: room k).
    Rooms(u64),
}

impl NodeSubset {
    /// `all`, a fraction in (0, 1] (`0.25`; `1` is `all`) or `rooms:ID,ID,...` (room ids below 64).
    ///
    /// # Errors
    /// What was expected, naming the text.
    pub fn parse(text: &str) -> std::result::Result<Self, String> {
        if text == "all" {
            return Ok(Self::All);
        }
        if let Some(list) = text.strip_prefix("rooms:") {
            let mut mask = 0u64;
            for id in list.split(',') {
                let k: u32 = id.trim().parse().ok().filter(|k| *k < 64).ok_or_else(|| {
                    format!("{text}: room id {id:?} is not a number below 64 (sstg world info lists the rooms)")
                })?;
                mask |= 1 << k;
            }
            return Ok(Self::Rooms(mask));
        }
        match text.parse::<f64>() {
            Ok(f) if f > 0.0 && f <= 1.0 => Ok(if f == 1.0 { Self::All } else { Self::Fraction(f) }),
            _ => Err(format!("{text}: expected all, a fraction in (0, 1] such as 0.25, or rooms:ID,ID,...")),
        }
    }
}

/// Capture settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurveyParams {
    /// Horizontal FoV: 90 (640×360) or 120 (640×640), the paper's two cameras.
    pub hfov_deg: f64,
    /// Resolution scale of the 640-pixel-wide presets (0.25 gives 160 pixels).
    pub scale: f64,
    /// Depth as 16UC1 millimetres (default) or 32FC1 metres.
    pub depth_32fc1: bool,
    /// Scene index (seeds the topology: 20260719 + index).
    pub scene_index: u64,
    /// The depth camera ([`DepthModel`]): a D435-like sensor by default, `ideal` for exact geometry.
    pub depth_model: DepthModel,
    /// The survey's epoch (1: the first survey). Epoch e's clock starts (e − 1) × 30 days after epoch 1's.
    pub epoch: u32,
    /// Which survey positions it visits.
    pub nodes: NodeSubset,
    /// What the robot's SLAM does to the poses it records (off: exact poses, the paper's protocol).
    pub pose_noise: PoseNoise,
}

/// `survey.pose_noise`: the error a robot's SLAM leaves in the poses it records (PERCEPTION.md §5: 0.1–0.5 m
/// over a survey, loop-closure jumps). The views are rendered where the robot truly stood; the recorded node
/// poses and TF carry the error, as a real robot's do. Off by default, so the paper's protocol (exact poses, as
/// Habitat's) and its bytes are unchanged.
///
/// The drift is a walk whose direction turns slowly (σ 0.3 rad a step): each step between survey positions adds
/// `drift_per_m` × its length to the position error; each position's full turn (four views) adds
/// `drift_per_rad` × 2π × a gyro bias drawn once (N(0, 1)) plus N(0, 0.3) of it to the heading error. Every
/// `loop_closure_m` metres travelled, a loop closure corrects both to a tenth: a jump in the recorded trajectory.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PoseNoise {
    /// Position drift per metre travelled, metres (0.01: 1 m over 100 m).
    pub drift_per_m: f64,
    /// Heading drift per radian turned, radians.
    pub drift_per_rad: f64,
    /// Metres travelled between loop closures (0: none).
    pub loop_closure_m: f64,
}

impl PoseNoise {
    /// No error at all (the default).
    pub fn is_off(&self) -> bool {
        self.drift_per_m == 0.0 && self.drift_per_rad == 0.0
    }

    /// Refuses values that are not finite, negative or beyond what any robot drifts (20 % of the way).
    ///
    /// # Errors
    /// [`Error::BadInput`] naming the key and the range.
    pub fn check(&self) -> Result<()> {
        for (key, v, max) in [
            ("drift_per_m", self.drift_per_m, 0.2),
            ("drift_per_rad", self.drift_per_rad, 0.2),
            ("loop_closure_m", self.loop_closure_m, 1e6),
        ] {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Err(Error::BadInput(format!(
                    "survey.pose_noise.{key} = {}: expected a value in [0, {max}]",
                    sstg_core::text::number(v)
                )));
            }
        }
        Ok(())
    }

    /// The recorded error (dx, dy, dyaw) at each of `points`, in visiting order; all zero when off.
    pub fn errors(&self, points: &[nalgebra::Point3<f64>], stream: &str) -> Vec<([f64; 2], f64)> {
        if self.is_off() {
            return vec![([0.0, 0.0], 0.0); points.len()];
        }
        let mut rng = Rng::new(0, &format!("pose noise/{stream}"));
        let mut direction = rng.range(0.0, std::f64::consts::TAU);
        let gyro = rng.normal();
        let (mut e, mut yaw, mut since) = ([0.0f64; 2], 0.0f64, 0.0f64);
        let mut out = Vec::with_capacity(points.len());
        for (i, p) in points.iter().enumerate() {
            let step = i.checked_sub(1).map_or(0.0, |j| (p - points[j]).norm());
            direction += 0.3 * rng.normal();
            e = [e[0] + self.drift_per_m * step * direction.cos(), e[1] + self.drift_per_m * step * direction.sin()];
            yaw += self.drift_per_rad * std::f64::consts::TAU * (gyro + 0.3 * rng.normal());
            since += step;
            if self.loop_closure_m > 0.0 && since >= self.loop_closure_m {
                (e, yaw, since) = ([e[0] * 0.1, e[1] * 0.1], yaw * 0.1, 0.0);
            }
            out.push((e, yaw));
        }
        out
    }
}

impl Default for SurveyParams {
    fn default() -> Self {
        Self {
            hfov_deg: 120.0,
            scale: 0.25,
            depth_32fc1: false,
            scene_index: 0,
            depth_model: DepthModel::D435,
            epoch: 1,
            nodes: NodeSubset::All,
            pose_noise: PoseNoise::default(),
        }
    }
}

/// The camera of a preset: 640×360 at 90° or 640×640 at 120°, scaled.
pub fn camera_for(hfov_deg: f64, scale: f64) -> Result<CameraModel> {
    let (w, h) = if hfov_deg > 100.0 { (640.0, 640.0) } else { (640.0, 360.0) };
    Ok(CameraModel::from_hfov(((w * scale).round() as u32).max(8), ((h * scale).round() as u32).max(8), hfov_deg)?)
}

/// What a survey wrote.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurveyReport {
    /// Nodes visited.
    pub nodes: usize,
    /// Views taken.
    pub views: usize,
    /// Messages written.
    pub messages: u64,
    /// Survey positions left out because they are no longer on the navigable space (furniture moved there).
    pub unreachable: usize,
    /// The recorded position's error at the last survey position, metres (0 without pose noise).
    pub drift_end_m: f64,
}

const EPOCH_NS: i64 = 1_767_225_600_000_000_000; // 2026-01-01T00:00:00Z: a fixed clock, so captures are reproducible

fn tf(stamp: i64, parent: &str, child: &str, t: [f64; 3], q: &UnitQuaternion<f64>) -> TransformStamped {
    TransformStamped {
        header: Header::new(Time::from_ns(stamp), parent),
        child_frame_id: child.to_owned(),
        transform: Transform {
            translation: Vector3 { x: t[0], y: t[1], z: t[2] },
            rotation: Quaternion { x: q.i, y: q.j, z: q.k, w: q.w },
        },
    }
}

fn image(stamp: i64, view: &View, encoding: &str, bytes_per_pixel: u32, data: Vec<u8>) -> Image {
    Image {
        header: Header::new(Time::from_ns(stamp), frames::OPTICAL),
        height: view.height,
        width: view.width,
        encoding: encoding.to_owned(),
        is_bigendian: 0,
        step: view.width * bytes_per_pixel,
        data,
    }
}

/// The intrinsics message of `camera` at `stamp` (no distortion).
fn camera_info(camera: &CameraModel, stamp: i64) -> CameraInfo {
    let k = camera.k();
    CameraInfo {
        header: Header::new(Time::from_ns(stamp), frames::OPTICAL),
        height: camera.height,
        width: camera.width,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k,
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [k[0], 0.0, k[2], 0.0, 0.0, k[4], k[5], 0.0, 0.0, 0.0, 1.0, 0.0],
        binning_x: 0,
        binning_y: 0,
        roi: RegionOfInterest::default(),
    }
}

/// One rendered view's messages, before they are written.
struct Shot {
    stamp: i64,
    rotation: UnitQuaternion<f64>,
    rgb: Image,
    depth: Image,
    semantic: Image,
}

/// Nodes whose views render together (32 views: both cores stay busy while a batch is written).
const BATCH_NODES: usize = 8;

/// Days between the starts of successive epochs' clocks.
const EPOCH_DAYS: i64 = 30;

/// The start of epoch `epoch`'s clock.
fn epoch_start(epoch: u32) -> i64 {
    EPOCH_NS + i64::from(epoch.max(1) - 1) * EPOCH_DAYS * 86_400 * 1_000_000_000
}

/// The last second a ROS 2 stamp can hold (`builtin_interfaces/Time.sec` is an `int32`: 2038-01-19).
const ROS_TIME_MAX_NS: i64 = i32::MAX as i64 * 1_000_000_000;

/// The last survey epoch whose whole survey (a day of clock at most) stamps within ROS time.
pub fn last_epoch() -> u32 {
    let span = EPOCH_DAYS * 86_400 * 1_000_000_000;
    u32::try_from((ROS_TIME_MAX_NS - 86_400 * 1_000_000_000 - EPOCH_NS) / span + 1).unwrap_or(u32::MAX)
}

/// Whether `epoch`'s stamps fit ROS time; the error says which epochs do.
pub fn check_epoch(epoch: u32) -> std::result::Result<(), String> {
    let last = last_epoch();
    if epoch > last {
        return Err(format!(
            "{epoch}: its clock starts {} days after epoch 1's (2026-01-01), past what a ROS 2 stamp holds (int32 \
             seconds, to 2038-01-19); epochs run from 1 to {last}",
            i64::from(epoch - 1) * EPOCH_DAYS
        ));
    }
    Ok(())
}

/// The survey epoch whose clock a stamp falls in (1 before epoch 2's start): how the simulated detector knows
/// which epoch's house a view shows.
pub fn epoch_of_stamp(stamp_ns: i64) -> u32 {
    let span = EPOCH_DAYS * 86_400 * 1_000_000_000;
    u32::try_from((stamp_ns - EPOCH_NS).div_euclid(span) + 1).unwrap_or(1).max(1)
}

/// The stamp of node `n`'s `/survey/node` message: one node every 3 s from 1 s after the epoch's start.
fn node_stamp(t0: i64, n: usize) -> i64 {
    t0 + 1_000_000_000 + n as i64 * 3_000_000_000
}

/// The survey positions of `house` (scene index `scene_index`): the goal-independent topology of its floor plan,
/// as the first survey visits them.
pub fn survey_positions(house: &House, scene_index: u64) -> Result<Vec<nalgebra::Point3<f64>>> {
    let mesh = house.floor_plan().build(&sstg_nav::build::floorplan::FloorPlanParams::default())?;
    let topo = build_topology(&mesh, &TopologyParams { seed: 20_260_719 + scene_index, ..Default::default() });
    Ok(topo.nodes.iter().map(|n| n.point).collect())
}

/// Surveys `house` into the bag directory `out` (absent, or a bag it replaces once the new one is complete).
pub fn survey(house: &House, out: &Path, params: &SurveyParams) -> Result<SurveyReport> {
    survey_at(house, out, params, None)
}

/// [`survey`], at `positions` (a changed house surveyed again where the first survey stood; those no longer
/// on the navigable space are left out and counted) or, when `None`, at the house's own survey positions. Of
/// those, `params.nodes` picks the ones visited.
pub fn survey_at(
    house: &House,
    out: &Path,
    params: &SurveyParams,
    positions: Option<&[nalgebra::Point3<f64>]>,
) -> Result<SurveyReport> {
    check_request(house, params)?;
    let plan = house.floor_plan();
    let mesh = plan.build(&sstg_nav::build::floorplan::FloorPlanParams::default())?;
    let (points, unreachable) = stops(house, &mesh, params, positions);
    let errors = params.pose_noise.errors(&points, &format!("{}/{}", house.scene_id, params.epoch));
    let t0 = epoch_start(params.epoch);
    let camera = camera_for(params.hfov_deg, params.scale)?;
    let scene = Scene::new(house);
    let mut bag = BagWriter::create_replacing(out)?;
    let t_node = bag.add_topic::<PoseStamped>(topics::NODE, Qos::reliable_volatile())?;
    let t_tf = bag.add_topic::<TfMessage>(topics::TF, Qos::reliable_volatile())?;
    let t_static = bag.add_topic::<TfMessage>(topics::TF_STATIC, Qos::latched())?;
    let t_rgb = bag.add_topic::<Image>(topics::RGB, Qos::reliable_volatile())?;
    let t_depth = bag.add_topic::<Image>(topics::DEPTH, Qos::reliable_volatile())?;
    let t_info = bag.add_topic::<CameraInfo>(topics::CAMERA_INFO, Qos::reliable_volatile())?;
    let t_map = bag.add_topic::<OccupancyGrid>(topics::MAP, Qos::latched())?;
    let t_sem = bag.add_topic::<Image>(topics::SEMANTIC, Qos::reliable_volatile())?;

    let identity = UnitQuaternion::identity();
    bag.write(
        t_static,
        t0,
        &TfMessage {
            transforms: vec![
                tf(t0, frames::BASE, frames::CAMERA, [0.0, 0.0, sstg_core::geometry::CAMERA_HEIGHT_M], &identity),
                tf(t0, frames::CAMERA, frames::OPTICAL, [0.0, 0.0, 0.0], &base_from_optical()),
            ],
        },
    )?;
    // /map: the ground floor's free cells at 5 cm (0 free, 100 occupied).
    let mask = plan.floor_mask(0, 0.05)?;
    bag.write(
        t_map,
        t0,
        &OccupancyGrid {
            header: Header::new(Time::from_ns(t0), frames::MAP),
            info: MapMetaData {
                map_load_time: Time::from_ns(t0),
                resolution: 0.05,
                width: mask.width as u32,
                height: mask.height as u32,
                origin: Pose {
                    position: Point { x: mask.origin[0], y: mask.origin[1], z: 0.0 },
                    orientation: Quaternion::default(),
                },
            },
            data: mask.free.iter().map(|f| if *f { 0 } else { 100 }).collect(),
        },
    )?;
    let k = camera.k();
    let lens = Lens::new(&camera);
    // The views of a batch of nodes render in parallel while the previous batch's messages are written, so the
    // bag's bytes (written in node and stamp order) do not depend on the thread count.
    let shoot = |n: usize, v: u32| -> Shot {
        let p = points[n];
        let stamp = node_stamp(t0, n) + 100_000_000 + i64::from(v) * 500_000_000;
        let base = pose_from_xyz_yaw(p.x, p.y, p.z, f64::from(v) * std::f64::consts::FRAC_PI_2);
        let mut view = render_with(&scene, &lens, &map_from_camera(&base, sstg_core::geometry::CAMERA_HEIGHT_M));
        let mut noise = Rng::new(house.seed, &format!("depth/{}/{stamp}", house.scene_id));
        params.depth_model.apply(&mut view, k[0], &mut noise);
        let depth = if params.depth_32fc1 {
            image(stamp, &view, "32FC1", 4, view.depth_32fc1())
        } else {
            image(stamp, &view, "16UC1", 2, view.depth_16uc1())
        };
        let semantic = image(stamp, &view, "32SC1", 4, view.semantic_32sc1());
        let rgb_bytes = std::mem::take(&mut view.rgb);
        let rgb = image(stamp, &view, "rgb8", 3, rgb_bytes);
        Shot { stamp, rotation: base.rotation, rgb, depth, semantic }
    };
    let shoot_batch = |nodes: std::ops::Range<usize>| -> Vec<Shot> {
        let views: Vec<(usize, u32)> = nodes.flat_map(|n| (0..4u32).map(move |v| (n, v))).collect();
        views.into_par_iter().map(|(n, v)| shoot(n, v)).collect()
    };
    let mut write_batch = |nodes: std::ops::Range<usize>, shots: Vec<Shot>| -> Result<()> {
        let mut shots = shots.into_iter();
        for n in nodes {
            let (p, drift) = recorded(&points[n], errors[n]);
            let base_t = node_stamp(t0, n);
            bag.write(
                t_node,
                base_t,
                &PoseStamped {
                    header: Header::new(Time::from_ns(base_t), frames::MAP),
                    pose: Pose { position: Point { x: p.x, y: p.y, z: p.z }, orientation: Quaternion::default() },
                },
            )?;
            for s in shots.by_ref().take(4) {
                let stamp = s.stamp;
                bag.write(
                    t_tf,
                    stamp,
                    &TfMessage {
                        transforms: vec![tf(stamp, frames::MAP, frames::BASE, [p.x, p.y, p.z], &(drift * s.rotation))],
                    },
                )?;
                bag.write(t_rgb, stamp, &s.rgb)?;
                bag.write(t_depth, stamp, &s.depth)?;
                bag.write(t_info, stamp, &camera_info(&camera, stamp))?;
                bag.write(t_sem, stamp, &s.semantic)?;
            }
        }
        Ok(())
    };
    let mut pending: Option<(std::ops::Range<usize>, Vec<Shot>)> = None;
    let mut start = 0;
    while start < points.len() {
        let batch = start..(start + BATCH_NODES).min(points.len());
        start = batch.end;
        let (shots, written) = match pending.take() {
            Some((prev, prev_shots)) => rayon::join(|| shoot_batch(batch.clone()), || write_batch(prev, prev_shots)),
            None => (shoot_batch(batch.clone()), Ok(())),
        };
        written?;
        pending = Some((batch, shots));
    }
    if let Some((prev, prev_shots)) = pending {
        write_batch(prev, prev_shots)?;
    }
    let views = 4 * points.len();
    let messages = bag.message_count();
    bag.finish()?;
    let drift_end_m = errors.last().map_or(0.0, |(e, _)| e[0].hypot(e[1]));
    Ok(SurveyReport { nodes: points.len(), views, messages, unreachable, drift_end_m })
}

/// Where the robot records it stood at `truth`: the true position and heading, plus its SLAM's `error`.
fn recorded(truth: &nalgebra::Point3<f64>, error: ([f64; 2], f64)) -> (nalgebra::Point3<f64>, UnitQuaternion<f64>) {
    let ([ex, ey], eyaw) = error;
    let p = nalgebra::Point3::new(truth.x + ex, truth.y + ey, truth.z);
    (p, UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), eyaw))
}

/// Refuses a survey that would stamp outside ROS time or visit rooms the house does not have (which would survey
/// nothing and look like success).
fn check_request(house: &House, params: &SurveyParams) -> Result<()> {
    check_epoch(params.epoch).map_err(|e| crate::Error::BadInput(format!("survey epoch {e}")))?;
    if let NodeSubset::Rooms(mask) = params.nodes {
        let unknown: Vec<String> = (0..64)
            .filter(|k| mask & (1 << k) != 0 && !house.rooms.iter().any(|r| r.id == *k))
            .map(|k| k.to_string())
            .collect();
        if !unknown.is_empty() {
            let ids: Vec<String> = house.rooms.iter().map(|r| r.id.to_string()).collect();
            return Err(crate::Error::BadInput(format!(
                "survey nodes rooms:{}: scene {} has no room {} (its rooms are {}; sstg world info lists them)",
                unknown.join(","),
                house.scene_id,
                unknown.join(", "),
                ids.join(", ")
            )));
        }
    }
    Ok(())
}

/// Where a survey stands: `positions` (those still on `mesh`; the rest are counted) or the house's own topology,
/// narrowed to `params.nodes`.
fn stops(
    house: &House,
    mesh: &sstg_nav::NavMesh,
    params: &SurveyParams,
    positions: Option<&[nalgebra::Point3<f64>]>,
) -> (Vec<nalgebra::Point3<f64>>, usize) {
    // Given positions (a re-survey of a changed house) may now lie under moved furniture; the house's own
    // topology lies on its mesh by construction.
    let (on_mesh, unreachable) = if let Some(given) = positions {
        let kept: Vec<nalgebra::Point3<f64>> = given.iter().copied().filter(|p| mesh.locate(p).is_some()).collect();
        let left_out = given.len() - kept.len();
        (kept, left_out)
    } else {
        let topo =
            build_topology(mesh, &TopologyParams { seed: 20_260_719 + params.scene_index, ..Default::default() });
        (topo.nodes.iter().map(|n| n.point).collect(), 0)
    };
    (pick(house, on_mesh, params), unreachable)
}

/// The positions of `points` a survey with `params.nodes` visits, in their order.
fn pick(house: &House, points: Vec<nalgebra::Point3<f64>>, params: &SurveyParams) -> Vec<nalgebra::Point3<f64>> {
    match params.nodes {
        NodeSubset::All => points,
        NodeSubset::Fraction(f) => {
            let n = points.len();
            let keep = ((f.clamp(0.0, 1.0) * n as f64).round() as usize).clamp(usize::from(n > 0), n);
            let mut order: Vec<usize> = (0..n).collect();
            let mut rng = Rng::new(house.seed, &format!("resurvey/{}/{}", house.scene_id, params.epoch));
            for i in (1..n).rev() {
                order.swap(i, rng.index(i + 1));
            }
            let mut chosen: Vec<usize> = order[..keep].to_vec();
            chosen.sort_unstable();
            chosen.into_iter().map(|i| points[i]).collect()
        }
        NodeSubset::Rooms(mask) => points
            .into_iter()
            .filter(|p| {
                house.rooms.iter().any(|r| {
                    r.id < 64
                        && mask & (1 << r.id) != 0
                        && (r.rect[0]..=r.rect[2]).contains(&p.x)
                        && (r.rect[1]..=r.rect[3]).contains(&p.y)
                })
            })
            .collect(),
    }
}

/// One scene's survey and the seconds it took.
type Surveyed = (SurveyReport, f64);

/// The bytes of the files directly inside a recording directory (0 when it cannot be listed).
pub fn recording_bytes(dir: &Path) -> u64 {
    std::fs::read_dir(dir).map_or(0, |entries| entries.filter_map(|e| e.ok()?.metadata().ok()).map(|m| m.len()).sum())
}

/// `[survey]`: the camera that surveys the embedded world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SurveySection {
    /// Horizontal field of view, degrees: 90 (640×360) or 120 (640×640).
    pub fov_deg: f64,
    /// Resolution scale of the 640-pixel presets.
    pub scale: f64,
    /// Depth encoding: `16UC1` (millimetres) or `32FC1` (metres).
    pub depth: DepthEncoding,
    /// Depth camera: `d435` (a RealSense D435-like sensor: noise σ ∝ z², dropouts on dark screens, at grazing
    /// angles, below 0.28 m and beyond 8 m, occlusion bands and flying pixels at edges) or `ideal`.
    pub depth_model: DepthModel,
    /// Which survey positions to visit: `all`, a fraction such as `0.25`, or `rooms:ID,ID,...`.
    #[serde(skip_serializing_if = "is_all")]
    pub nodes: String,
    /// The survey's epoch (0: the world's own, 1 for a generated world); epoch e's clock starts (e − 1) × 30
    /// days after epoch 1's.
    #[serde(skip_serializing_if = "is_zero")]
    pub epoch: u32,
    /// The error a robot's SLAM leaves in the recorded poses (`drift_per_m`, `drift_per_rad`,
    /// `loop_closure_m`); off by default.
    #[serde(skip_serializing_if = "PoseNoise::is_off")]
    pub pose_noise: PoseNoise,
}

fn is_all(s: &str) -> bool {
    s == "all"
}

#[allow(clippy::trivially_copy_pass_by_ref)] // serde's signature
fn is_zero(e: &u32) -> bool {
    *e == 0
}

impl Default for SurveySection {
    fn default() -> Self {
        Self {
            fov_deg: 120.0,
            scale: 0.25,
            depth: DepthEncoding::Mm16,
            depth_model: DepthModel::D435,
            nodes: "all".into(),
            epoch: 0,
            pose_noise: PoseNoise::default(),
        }
    }
}

/// Surveys the embedded world into rosbag2 captures.
pub struct Survey;

impl Stage for Survey {
    type Params = SurveySection;
    type Error = Error;
    const NAME: &'static str = "survey";
    /// 2: furniture of parts; the D435 depth camera.
    /// 3: views rasterised (`sstg_world::raster`), not ray cast.
    /// 4: the faster rasteriser and depth camera (ziggurat noise from a per-view xoshiro stream), zstd level 1.
    /// 5: the depth camera's holes on black screens are whole surfaces; σ_d 0.075 px (the middle of the D435's).
    /// 6: `pose_noise` (off by default: the same captures).
    const VERSION: u32 = 6;
    const ABOUT: &'static str = "The survey of the embedded world: one rosbag2 capture per scene";
    const OUTPUTS: &'static [Port] = &[Port::Path(paths::CAPTURES)];
    const NAV: bool = false;
    const KIND: Kind = Kind::Command("sstg world survey");

    fn check(p: &SurveySection) -> Result<()> {
        if !(p.fov_deg == 90.0 || p.fov_deg == 120.0) {
            return Err(Error::BadInput(format!(
                "survey.fov_deg = {}: the paper's cameras are 90 (640×360) and 120 (640×640)",
                p.fov_deg
            )));
        }
        if !(p.scale > 0.0 && p.scale <= 1.0) {
            return Err(Error::BadInput(format!(
                "survey.scale = {}: expected a value in (0, 1]",
                sstg_core::text::number(p.scale)
            )));
        }
        NodeSubset::parse(&p.nodes).map_err(|e| Error::BadInput(format!("survey.nodes {e}")))?;
        p.pose_noise.check()?;
        Ok(())
    }

    fn inputs(_: &SurveySection) -> Result<Vec<Input>> {
        Ok(vec![Input::path(paths::WORLD)])
    }

    fn run(p: &SurveySection, ctx: &Ctx<'_>) -> Result<Report> {
        let world = crate::world::World::open(ctx.path(paths::WORLD)?)?;
        let subset =
            crate::survey::NodeSubset::parse(&p.nodes).map_err(|e| Error::BadInput(format!("survey.nodes {e}")))?;
        let epoch = if p.epoch == 0 { world.manifest.epoch } else { p.epoch };
        world.check_survey_epoch(epoch).map_err(|e| Error::BadInput(format!("survey.epoch {e}")))?;
        // Every scene, or the one a command names (`sstg world survey --scene ID`).
        let scenes: Vec<String> = match &ctx.scene {
            Some(s) => {
                world.scene_index(s)?;
                vec![s.clone()]
            }
            None => world.manifest.scenes.clone(),
        };
        let out = ctx.output(paths::CAPTURES);
        std::fs::create_dir_all(&out).map_err(io("creating", &out))?;
        ctx.progress.length(scenes.len() as u64);
        let survey_one = |id: &String| -> Result<Surveyed> {
            let started = std::time::Instant::now();
            let params = crate::survey::SurveyParams {
                hfov_deg: p.fov_deg,
                scale: p.scale,
                depth_32fc1: p.depth == DepthEncoding::M32,
                scene_index: world.scene_index(id)? as u64,
                depth_model: p.depth_model,
                epoch,
                nodes: subset,
                pose_noise: p.pose_noise,
            };
            let positions = world.survey_positions(id)?;
            let report = crate::survey::survey_at(&world.house(id)?, &out.join(id), &params, positions.as_deref())?;
            ctx.progress.step();
            Ok((report, started.elapsed().as_secs_f64()))
        };
        // Two scenes at a time: one scene's set-up (its navmesh, topology and scene) and its last batch's writing
        // overlap the other's rendering. Never more than two, so at most two scenes' views are held. Each of the
        // two workers takes the next scene as soon as its own is done (no wait for the slower of a pair); the
        // first failure in scene order is reported, and no scene is started after a failure.
        let next = std::sync::atomic::AtomicUsize::new(0);
        let failed = std::sync::atomic::AtomicBool::new(false);
        let reports: std::sync::Mutex<Vec<Option<Result<Surveyed>>>> =
            std::sync::Mutex::new((0..scenes.len()).map(|_| None).collect());
        let worker = || {
            use std::sync::atomic::Ordering::SeqCst;
            while !failed.load(SeqCst) {
                let i = next.fetch_add(1, SeqCst);
                let Some(id) = scenes.get(i) else { break };
                ctx.progress.message(id);
                let report = survey_one(id);
                failed.fetch_or(report.is_err(), SeqCst);
                reports.lock().unwrap_or_else(std::sync::PoisonError::into_inner)[i] = Some(report);
            }
        };
        rayon::join(worker, worker);
        // A worker's panic has already been raised again by `join`; the lock is never left poisoned here.
        let reports = reports.into_inner().unwrap_or_else(std::sync::PoisonError::into_inner);
        let (mut nodes, mut views, mut unreachable, mut drift) = (0, 0, 0, Vec::new());
        let mut r = Report::default();
        for (i, (id, report)) in scenes.iter().zip(reports).enumerate() {
            let Some(report) = report else { continue };
            let (report, seconds) = report?;
            if report.unreachable > 0 {
                r.notes.push(format!(
                    "{id}: {} of the first survey's positions are no longer navigable (furniture moved there) and \
                     are left out",
                    report.unreachable
                ));
            }
            let bytes = crate::survey::recording_bytes(&out.join(id));
            r.details.push(format!(
                "[{}/{}] {id}: {} nodes, {} views, {} messages, {:.1} MB, {seconds:.1} s",
                i + 1,
                scenes.len(),
                report.nodes,
                report.views,
                report.messages,
                bytes as f64 / 1e6
            ));
            nodes += report.nodes;
            views += report.views;
            unreachable += report.unreachable;
            drift.push(report.drift_end_m);
        }
        if !p.pose_noise.is_off() && !drift.is_empty() {
            r.figure("pose_drift_end_m_mean", drift.iter().sum::<f64>() / drift.len() as f64);
            r.figure("pose_drift_end_m_max", drift.iter().copied().fold(0.0, f64::max));
        }
        r.figure("nodes", nodes);
        r.figure("views", views);
        if unreachable > 0 {
            r.figure("unreachable", unreachable);
        }
        r.summary = format!("survey (epoch {epoch}): {nodes} nodes, {views} views");
        Ok(r)
    }
}
