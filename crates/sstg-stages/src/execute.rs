//! **execute**: planned visits as a ROS 2 bag a robot can replay into Nav2 (REFERENCE.md §13, ROS2.md §B).
//!
//! Per episode (a request, or a benchmark episode of a variant), in time order:
//! * `/sstg/events` (`std_msgs/String`, JSON): `request`, then per leg `leg_start`, `arrive`, `verdict` (the
//!   recorded verdict with `accept`/`move_on`, or `verify_on_arrival` when none was recorded) or `skip`;
//! * `/sstg/candidates` (`visualization_msgs/MarkerArray`): every ranked candidate as a STOP arrow, the object
//!   estimate as a sphere joined to its STOP, and a text label (rank, layer, category, score, support);
//! * per leg `/plan` (`nav_msgs/Path`, the navmesh path of the leg) and `/goal_pose` (`geometry_msgs/PoseStamped`,
//!   frame `map`, facing the object estimate), which bt_navigator turns into a NavigateToPose goal;
//! * `/tf_static` (`map → odom`, identity) once, and with [`write_bag_on`] the scene's ground floor as `/map`
//!   (`nav_msgs/OccupancyGrid`, 0.1 m); the bag directory also holds a Foxglove layout (`sstg_ros::foxglove`).
//!
//! Stamps are spaced as a robot would send them: the next goal goes out after the leg's length at a nominal
//! speed plus the verification time, so `ros2 bag play` sends one goal at a time.

use std::path::Path as FsPath;

use nalgebra::{Point3, UnitQuaternion};
use sstg_core::frames::yaw_toward;
use sstg_nav::NavMesh;
use sstg_ros::bag::{BagWriter, Qos};
use sstg_ros::msg::{
    ColorRgba, Header, MapMetaData, Marker, MarkerArray, OccupancyGrid, Path, Point, Pose, PoseStamped, Quaternion,
    StringMsg, TfMessage, Time, Transform, TransformStamped, Vector3,
};
use sstg_tables::candidates::CandidateRow;
use sstg_tables::clusters::ClusterRow;
use sstg_tables::visits::VisitRow;

use crate::error::{Error, Result};

/// Parameters of the bag.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Nominal driving speed, m/s.
    pub speed_m_s: f64,
    /// Time spent verifying on arrival, seconds.
    pub verify_s: f64,
    /// Stamp of the first message, ns since the epoch (fixed, so bags are reproducible).
    pub start_ns: i64,
}

impl Default for Params {
    fn default() -> Self {
        Self { speed_m_s: 0.5, verify_s: 5.0, start_ns: 1_767_225_600_000_000_000 }
    }
}

/// One leg to execute.
#[derive(Debug, Clone, PartialEq)]
pub struct Leg {
    /// The planned visit.
    pub visit: VisitRow,
    /// The object estimate, when the candidate has one.
    pub object: Option<Point3<f64>>,
    /// The navmesh path from the previous STOP (or the start).
    pub path: Vec<Point3<f64>>,
    /// A recorded verdict: accept or not.
    pub verdict: Option<bool>,
}

impl Leg {
    /// The goal heading: toward the object estimate, else the visit's own.
    pub fn yaw(&self) -> f64 {
        let stop = self.stop();
        self.object
            .filter(|o| (o.xy() - stop.xy()).norm() > 1e-6)
            .map_or(self.visit.stop_yaw_rad, |o| yaw_toward(&stop, &o))
    }

    /// The STOP position.
    pub fn stop(&self) -> Point3<f64> {
        Point3::new(self.visit.stop_x_m, self.visit.stop_y_m, self.visit.stop_z_m)
    }
}

/// One request with its legs.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// Episode key (or `request`).
    pub key: String,
    /// The request text.
    pub request: String,
    /// Its category.
    pub category: String,
    /// Start position.
    pub start: Point3<f64>,
    /// Legs in rank order.
    pub legs: Vec<Leg>,
}

/// The legs of one planned visit list: object estimates from `candidates`/`clusters`, navmesh paths between
/// consecutive reachable STOPs, and recorded verdicts by rank.
pub fn legs(
    visits: &[&VisitRow],
    candidates: &[CandidateRow],
    clusters: &[ClusterRow],
    verdicts: &[(u32, bool)],
    mesh: &NavMesh,
    start: &Point3<f64>,
) -> Vec<Leg> {
    let mut sorted: Vec<&VisitRow> = visits.to_vec();
    sorted.sort_by_key(|v| v.rank);
    let mut current = *start;
    let mut out = Vec::new();
    for v in sorted {
        let object = match (v.layer.as_str(), v.cluster_id, v.candidate_id) {
            ("H^F", Some(k), _) => clusters
                .iter()
                .find(|c| c.scene_id == v.scene_id && c.category == v.category && c.cluster_id == k)
                .map(|c| Point3::new(c.object_x_m, c.object_y_m, c.object_z_m)),
            (_, _, Some(id)) => candidates
                .iter()
                .find(|c| c.scene_id == v.scene_id && c.candidate_id == id)
                .and_then(|c| Some(Point3::new(c.object_x_m?, c.object_y_m?, c.object_z_m?))),
            _ => None,
        };
        let stop = Point3::new(v.stop_x_m, v.stop_y_m, v.stop_z_m);
        let path = if v.reachable {
            match (mesh.snap(&current, 0.5), mesh.locate(&stop).or_else(|| mesh.snap(&stop, 0.05))) {
                (Some(a), Some(b)) => mesh.path_between(&a, &b).unwrap_or_default(),
                _ => Vec::new(),
            }
        } else {
            Vec::new()
        };
        if v.reachable {
            current = stop;
        }
        let verdict = verdicts.iter().find(|(r, _)| *r == v.rank).map(|(_, a)| *a);
        out.push(Leg { visit: v.clone(), object, path, verdict });
    }
    out
}

fn quat(yaw: f64) -> Quaternion {
    let q = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
    Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }
}

fn point(p: &Point3<f64>) -> Point {
    Point { x: p.x, y: p.y, z: p.z }
}

fn pose(p: &Point3<f64>, yaw: f64) -> Pose {
    Pose { position: point(p), orientation: quat(yaw) }
}

/// The colour of a category (the embedded world's palette).
pub fn category_colour(category: &str) -> [u8; 3] {
    sstg_world::topdown::category_colour(category)
}

/// The candidate markers of one episode.
pub fn markers(ep: &Episode, stamp_ns: i64) -> MarkerArray {
    let header = Header::new(Time::from_ns(stamp_ns), "map");
    let mut out =
        vec![Marker { header: header.clone(), ns: "sstg".into(), action: Marker::DELETEALL, ..Marker::default() }];
    let colour = category_colour(&ep.category);
    for leg in &ep.legs {
        let v = &leg.visit;
        let alpha = if v.reachable { 1.0 - 0.2 * (v.rank.saturating_sub(1) as f32).min(3.0) } else { 0.3 };
        let stop = leg.stop();
        let id = v.rank as i32 * 10;
        let base = Marker {
            header: header.clone(),
            ns: "sstg/candidates".into(),
            color: ColorRgba::rgb8(colour, alpha),
            ..Marker::default()
        };
        out.push(Marker {
            id,
            kind: Marker::ARROW,
            pose: pose(&stop, leg.yaw()),
            scale: Vector3 { x: 0.6, y: 0.1, z: 0.1 },
            ..base.clone()
        });
        if let Some(o) = leg.object {
            out.push(Marker {
                id: id + 1,
                kind: Marker::SPHERE,
                pose: pose(&o, 0.0),
                scale: Vector3 { x: 0.25, y: 0.25, z: 0.25 },
                ..base.clone()
            });
            out.push(Marker {
                id: id + 2,
                kind: Marker::LINE_STRIP,
                pose: Pose::identity(),
                scale: Vector3 { x: 0.03, y: 0.0, z: 0.0 },
                points: vec![point(&stop), point(&o)],
                ..base.clone()
            });
        }
        let score = if v.layer == sstg_tables::visits::Layer::Fused {
            format!("Q {:.2}", v.score)
        } else {
            format!("conf {:.2}", v.score)
        };
        out.push(Marker {
            id: id + 3,
            kind: Marker::TEXT_VIEW_FACING,
            pose: pose(&Point3::new(stop.x, stop.y, stop.z + 0.8), 0.0),
            scale: Vector3 { x: 0.0, y: 0.0, z: 0.25 },
            color: ColorRgba { r: 1.0, g: 1.0, b: 1.0, a: 1.0 },
            text: format!(
                "{}. {} {} {score} ({} node{})",
                v.rank,
                v.layer,
                v.category,
                v.support,
                if v.support == 1 { "" } else { "s" }
            ),
            ..base
        });
    }
    MarkerArray { markers: out }
}

/// One line of `/sstg/events` (JSON, `{"event": "<kind>", …}`): what the robot is doing and why.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event<'a> {
    /// A request arrives: the category it resolved to, the start and how many visits are planned.
    Request {
        /// Episode key.
        episode: &'a str,
        /// The request's words.
        request: &'a str,
        /// The category.
        category: &'a str,
        /// Start position, metres (to the millimetre).
        start: [f64; 3],
        /// Planned visits.
        candidates: usize,
    },
    /// A planned visit whose leg is unreachable is skipped.
    Skip {
        /// Episode key.
        episode: &'a str,
        /// Rank of the visit.
        rank: u32,
        /// Why (`unreachable`).
        reason: &'static str,
    },
    /// The robot sets off towards a visit's STOP pose.
    LegStart {
        /// Episode key.
        episode: &'a str,
        /// Rank of the visit.
        rank: u32,
        /// The visit's layer.
        layer: sstg_tables::visits::Layer,
        /// Candidate id, for H^R visits.
        candidate_id: Option<u32>,
        /// Cluster id, for H^F visits.
        cluster_id: Option<u32>,
        /// Leg length, metres (to the millimetre).
        leg_m: f64,
    },
    /// The robot reaches the STOP pose.
    Arrive {
        /// Episode key.
        episode: &'a str,
        /// Rank of the visit.
        rank: u32,
    },
    /// The arrival check: accepted, rejected, or left to the robot's own verifier.
    Verdict {
        /// Episode key.
        episode: &'a str,
        /// Rank of the visit.
        rank: u32,
        /// The recorded verdict, if any.
        accept: Option<bool>,
        /// `accept`, `move_on` or `verify_on_arrival`.
        decision: &'static str,
    },
}

impl Event<'_> {
    /// The `std_msgs/msg/String` that carries it.
    fn message(&self) -> StringMsg {
        StringMsg { data: serde_json::to_string(self).unwrap_or_default() }
    }
}

/// `x` to the millimetre, as the events print lengths.
fn mm(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// What a bag holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Summary {
    /// Goals sent.
    pub goals: usize,
    /// Messages written.
    pub messages: u64,
    /// From the first to the last stamp, ns.
    pub duration_ns: i64,
}

/// Writes `episodes` as a rosbag2 directory at `out` (which must not exist). Nothing is left behind on error.
pub fn write_bag(out: &FsPath, episodes: &[Episode], params: &Params) -> Result<Summary> {
    write_bag_on(out, episodes, None, params)
}

/// The ground floor of `mesh` as a `/map` occupancy grid (0 free, 100 not navigable) at `resolution` metres.
pub fn occupancy(mesh: &NavMesh, resolution: f64, stamp_ns: i64) -> OccupancyGrid {
    let (lo, hi) = mesh.bounds();
    let z = mesh.layers().iter().find(|l| l.floor == 0).map_or(lo.z, |l| l.z_m);
    let (w, h) = (((hi.x - lo.x) / resolution).ceil() as u32, ((hi.y - lo.y) / resolution).ceil() as u32);
    let mut data = Vec::with_capacity(w as usize * h as usize);
    for j in 0..h {
        for i in 0..w {
            let p = Point3::new(lo.x + (f64::from(i) + 0.5) * resolution, lo.y + (f64::from(j) + 0.5) * resolution, z);
            data.push(if mesh.is_navigable(&p) { 0 } else { 100 });
        }
    }
    OccupancyGrid {
        header: Header::new(Time::from_ns(stamp_ns), "map"),
        info: MapMetaData {
            map_load_time: Time::from_ns(stamp_ns),
            resolution: resolution as f32,
            width: w,
            height: h,
            origin: Pose { position: Point { x: lo.x, y: lo.y, z }, orientation: Quaternion::default() },
        },
        data,
    }
}

/// [`write_bag`], with the navigable space as `/map` when the episodes are of one scene (`mesh`).
pub fn write_bag_on(out: &FsPath, episodes: &[Episode], mesh: Option<&NavMesh>, params: &Params) -> Result<Summary> {
    if episodes.is_empty() {
        return Err(Error::BadInput("nothing to execute: no episode has a planned visit".into()));
    }
    if !(params.speed_m_s > 0.0 && params.verify_s >= 0.0) {
        return Err(Error::BadInput(format!(
            "execute: speed_m_s must be positive and verify_s non-negative (got {} and {})",
            params.speed_m_s, params.verify_s
        )));
    }
    let mut bag = BagWriter::create(out)?;
    let result = (|| -> Result<Summary> {
        let t_static = bag.add_topic::<TfMessage>("/tf_static", Qos::latched())?;
        let t_events = bag.add_topic::<StringMsg>("/sstg/events", Qos::reliable_volatile())?;
        let t_markers = bag.add_topic::<MarkerArray>("/sstg/candidates", Qos::reliable_volatile())?;
        let t_plan = bag.add_topic::<Path>("/plan", Qos::reliable_volatile())?;
        let t_goal = bag.add_topic::<PoseStamped>("/goal_pose", Qos::reliable_volatile())?;
        let mut t = params.start_ns;
        if let Some(mesh) = mesh {
            let t_map = bag.add_topic::<OccupancyGrid>("/map", Qos::latched())?;
            bag.write(t_map, t, &occupancy(mesh, 0.1, t))?;
        }
        bag.write(
            t_static,
            t,
            &TfMessage {
                transforms: vec![TransformStamped {
                    header: Header::new(Time::from_ns(t), "map"),
                    child_frame_id: "odom".into(),
                    transform: Transform {
                        translation: Vector3::default(),
                        rotation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
                    },
                }],
            },
        )?;
        let secs = |s: f64| (s * 1e9).round() as i64;
        let mut goals = 0;
        for ep in episodes {
            t += secs(0.1);
            let request = Event::Request {
                episode: &ep.key,
                request: &ep.request,
                category: &ep.category,
                start: [mm(ep.start.x), mm(ep.start.y), mm(ep.start.z)],
                candidates: ep.legs.len(),
            };
            bag.write(t_events, t, &request.message())?;
            bag.write(t_markers, t, &markers(ep, t))?;
            for leg in &ep.legs {
                let v = &leg.visit;
                t += secs(0.1);
                if !v.reachable {
                    let skip = Event::Skip { episode: &ep.key, rank: v.rank, reason: "unreachable" };
                    bag.write(t_events, t, &skip.message())?;
                    continue;
                }
                let leg_m = v.leg_m.unwrap_or(0.0);
                let start = Event::LegStart {
                    episode: &ep.key,
                    rank: v.rank,
                    layer: v.layer,
                    candidate_id: v.candidate_id,
                    cluster_id: v.cluster_id,
                    leg_m: mm(leg_m),
                };
                bag.write(t_events, t, &start.message())?;
                let header = Header::new(Time::from_ns(t), "map");
                let yaw = leg.yaw();
                let poses = leg
                    .path
                    .iter()
                    .enumerate()
                    .map(|(i, p)| {
                        let heading = leg.path.get(i + 1).map_or(yaw, |n| (n.y - p.y).atan2(n.x - p.x));
                        PoseStamped { header: header.clone(), pose: pose(p, heading) }
                    })
                    .collect();
                bag.write(t_plan, t, &Path { header: header.clone(), poses })?;
                bag.write(t_goal, t, &PoseStamped { header, pose: pose(&leg.stop(), yaw) })?;
                goals += 1;
                t += secs(leg_m / params.speed_m_s);
                bag.write(t_events, t, &Event::Arrive { episode: &ep.key, rank: v.rank }.message())?;
                t += secs(params.verify_s);
                let decision = match leg.verdict {
                    Some(true) => "accept",
                    Some(false) => "move_on",
                    None => "verify_on_arrival",
                };
                let verdict = Event::Verdict { episode: &ep.key, rank: v.rank, accept: leg.verdict, decision };
                bag.write(t_events, t, &verdict.message())?;
                if leg.verdict == Some(true) {
                    break;
                }
            }
            t += secs(1.0);
        }
        Ok(Summary { goals, messages: bag.message_count(), duration_ns: t - params.start_ns })
    })();
    match result {
        Ok(summary) => {
            bag.finish()?;
            Ok(summary)
        }
        Err(e) => {
            bag.abandon();
            Err(e)
        }
    }
}
