//! What ingest keeps of a recording while it reads it, one accumulator per topic, and how it assembles the nodes
//! and views.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion};
use sstg_core::camera::CameraModel;
use sstg_core::frames::yaw_of;
use sstg_core::tf::TfBuffer;
use sstg_ros::msg::{CameraInfo, CompressedImage, Image, Message, PoseStamped, TfMessage};
use sstg_ros::read::RawMessage;
use sstg_tables::frames::FrameRow;
use sstg_tables::nodes::NodeRow;
use sstg_tables::scenes::SceneRow;
use sstg_tables::views::ViewRow;

use super::decode::{
    Colour, Depth, compressed_colour, depth_image, header_stamp, nearest, nearest_entry, raw_colour, stamp_text,
};
use super::frames::FrameRef;
use super::{Capture, Output, Params, Report, isometry, strip, topics};
use crate::error::Result;
use crate::navspace::NavSpace;
use crate::trajectory::{NodeSource, Sample};

/// A colour topic's images, in arrival order; a bad image still takes its place in the node's view order.
#[derive(Default)]
pub(super) struct ColourTrack {
    pub(super) images: usize,
    pub(super) colours: Vec<Result<Colour, (i64, String)>>,
    pub(super) problems: Vec<String>,
    /// Messages seen per header stamp (a colour's occurrence).
    pub(super) seen: BTreeMap<i64, usize>,
}

/// What ingest keeps of a recording while it reads it, message by message, one accumulator per topic: the
/// transform buffer, the node openings, the colour images (raw and compressed: compressed wins when the
/// capture has it), the depth images and the camera infos by stamp. [`Accumulator::finish`] assembles the
/// nodes and views.
pub(super) struct Accumulator<'p> {
    pub(super) scene: String,
    pub(super) params: &'p Params,
    pub(super) report: Report,
    pub(super) tf: TfBuffer,
    pub(super) node_opens: Vec<(i64, PoseStamped)>,
    pub(super) raw: ColourTrack,
    pub(super) compressed: ColourTrack,
    pub(super) depths: BTreeMap<i64, Depth>,
    /// Usable depth images seen per stamp (a depth's occurrence).
    pub(super) depth_seen: BTreeMap<i64, usize>,
    pub(super) infos: BTreeMap<i64, CameraInfo>,
    /// The last `/map` message's CDR bytes (a later survey's map is compared with the first's).
    pub(super) map: Option<Vec<u8>>,
    /// The topics that carry images, of any name (what to suggest when the colour topic has none).
    pub(super) image_topics: std::collections::BTreeSet<String>,
    /// The frames whose transforms broke the tree (two parents, a cycle), each named once.
    pub(super) tf_conflicts: std::collections::BTreeSet<String>,
}

/// How far outside the map's bounds a node may lie before its pose is a problem, metres: a survey stands on the
/// map, and a SLAM pose a few metres off its edge is still a survey pose.
const FAR_OUTSIDE_M: f64 = 50.0;

/// A view that cannot be used: the reason it is counted under, and the problem named.
pub(super) type Dropped = (&'static str, String);

impl<'p> Accumulator<'p> {
    pub(super) fn new(scene: &str, params: &'p Params) -> Self {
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
            image_topics: std::collections::BTreeSet::new(),
            tf_conflicts: std::collections::BTreeSet::new(),
        }
    }

    /// Whether `m` has type `ty`; a problem named with its topic and stamp when not.
    pub(super) fn typed(m: &RawMessage, ty: &str) -> Result<(), String> {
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

    pub(super) fn decode_problem(m: &RawMessage) -> impl Fn(sstg_ros::Error) -> String + '_ {
        move |e| format!("{} at {}: cannot decode: {e}", m.topic, stamp_text(m.log_time_ns as i64))
    }

    /// Takes one message of the recording, in log order.
    pub(super) fn feed(&mut self, m: &RawMessage) {
        if (m.type_name == Image::TYPE || m.type_name == CompressedImage::TYPE) && !self.image_topics.contains(&m.topic)
        {
            self.image_topics.insert(m.topic.clone());
        }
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

    pub(super) fn on_tf(&mut self, m: &RawMessage, is_static: bool) -> Result<(), String> {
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
            let (parent, child) = (strip(&ts.header.frame_id), strip(&ts.child_frame_id));
            if let Some(why) = self.tf.conflict(parent, child) {
                // Named once per frame; a cycle is left out (a lookup would never end), a new parent taken as tf2
                // takes it.
                let cycle = why.contains("cycle");
                if self.tf_conflicts.insert(child.to_owned()) {
                    self.report.problems.push(format!("{} at {}: {why}", m.topic, stamp_text(ts.header.stamp.to_ns())));
                }
                if cycle {
                    continue;
                }
            }
            self.tf.insert(parent, child, ts.header.stamp.to_ns(), isometry(&ts.transform), is_static);
        }
        Ok(())
    }

    pub(super) fn on_node(&mut self, m: &RawMessage) -> Result<(), String> {
        Self::typed(m, PoseStamped::TYPE)?;
        let p = PoseStamped::decode(&m.data).map_err(Self::decode_problem(m))?;
        let (t, q) = (&p.pose.position, &p.pose.orientation);
        rigid([t.x, t.y, t.z], [q.x, q.y, q.z, q.w]).map_err(|why| {
            format!("{} at {}: node pose: {why}; the node is left out", m.topic, stamp_text(p.header.stamp.to_ns()))
        })?;
        self.node_opens.push((p.header.stamp.to_ns(), p));
        Ok(())
    }

    pub(super) fn on_colour(&mut self, m: &RawMessage, compressed: bool) -> Result<(), String> {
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

    pub(super) fn on_depth(&mut self, m: &RawMessage) -> Result<(), String> {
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

    pub(super) fn on_camera_info(&mut self, m: &RawMessage) -> Result<(), String> {
        Self::typed(m, CameraInfo::TYPE)?;
        let info = CameraInfo::decode(&m.data).map_err(Self::decode_problem(m))?;
        self.infos.insert(info.header.stamp.to_ns(), info);
        Ok(())
    }

    pub(super) fn drop_view(&mut self, (reason, problem): Dropped) {
        *self.report.dropped.entry(reason.to_owned()).or_default() += 1;
        self.report.problems.push(problem);
    }

    /// The nodes, the views and the scene row of everything fed; the frames without their pixels (`fill_frames`
    /// reads them), where each frame's images are, and whether the compressed colour topic was used.
    pub(super) fn finish(mut self, capture: &Capture<'_>, space: &NavSpace) -> Result<(Output, Vec<FrameRef>, bool)> {
        let compressed = self.compressed.images > 0 || !self.compressed.problems.is_empty();
        let track = if compressed { std::mem::take(&mut self.compressed) } else { std::mem::take(&mut self.raw) };
        self.report.images = track.images;
        if track.images == 0 && track.problems.is_empty() {
            // Nothing to make views of: a typo in a topic name would otherwise give an empty map and exit 0.
            let t = &self.params.topics;
            let elsewhere: Vec<&str> = self.image_topics.iter().map(String::as_str).filter(|n| *n != t.depth).collect();
            self.report.problems.push(format!(
                "no colour images on {} or {}; {} (set topics.rgb or topics.rgb_compressed)",
                t.rgb,
                t.rgb_compressed,
                if elsewhere.is_empty() {
                    "the recording has no other image topic".to_owned()
                } else {
                    format!("the recording's image topics are {}", elsewhere.join(", "))
                }
            ));
        }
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
        let (lo, hi) = mesh.bounds();
        let mut far = 0usize;
        for (k, pose) in nodes.iter().enumerate() {
            let row = node_row(&self.scene, k as u32, pose, &mesh);
            // A node far outside the map is a pose error (or the wrong map), not a place to map from.
            let outside = (lo.x - row.x_m).max(row.x_m - hi.x).max(lo.y - row.y_m).max(row.y_m - hi.y);
            if outside > FAR_OUTSIDE_M {
                if far < 3 {
                    self.report.problems.push(format!(
                        "node {k} at ({:.1}, {:.1}) m lies {outside:.3e} m outside the map ({:.1}..{:.1}, {:.1}..{:.1} m): a \
                         pose error, or the wrong map",
                        row.x_m, row.y_m, lo.x, hi.x, lo.y, hi.y
                    ));
                }
                far += 1;
            }
            out.nodes.push(row);
        }
        if far > 3 {
            self.report.problems.push(format!("… and {} more nodes far outside the map", far - 3));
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
    pub(super) fn place_by_topic(
        &mut self,
        colours: Vec<Result<Colour, (i64, String)>>,
    ) -> (Vec<PoseStamped>, Vec<Placed>) {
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
    pub(super) fn place_by_trajectory(
        &mut self,
        colours: Vec<Result<Colour, (i64, String)>>,
    ) -> (Vec<PoseStamped>, Vec<Placed>) {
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
    pub(super) fn check_node_views(&mut self, views: &[ViewRow]) {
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
    pub(super) fn view(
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
            rgb_encoding: c.encoding,
            rgb_width: c.width,
            rgb_height: c.height,
            rgb: c.data.clone(),
            depth_encoding: depth.encoding,
            depth_width: depth.width,
            depth_height: depth.height,
            depth: depth.data.clone(),
        });
        let at = FrameRef { colour: (c.stamp, c.occurrence), depth: (depth_stamp, depth.occurrence) };
        Ok((view, frame.map(|f| (f, at))))
    }
}

/// A colour image placed in a node: the image, the node id and the view index.
pub(super) type Placed = std::result::Result<(Colour, u32, u32), Dropped>;

/// A node pose at `stamp` from a base pose: its position and its heading (yaw only, as `/survey/node` has it).
pub(super) fn base_pose(map_frame: &str, stamp: i64, base: &Isometry3<f64>) -> PoseStamped {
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
pub(super) fn node_row(scene: &str, node_id: u32, pose: &PoseStamped, mesh: &sstg_nav::NavMesh) -> NodeRow {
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
pub(super) fn scene_row(scene: &str, scene_index: u32, space: &NavSpace, mesh: &sstg_nav::NavMesh) -> SceneRow {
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
pub(super) fn rigid(t: [f64; 3], q: [f64; 4]) -> Result<(), String> {
    if !t.iter().all(|v| v.is_finite()) {
        return Err(format!("translation {t:?} is not finite"));
    }
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !(norm.is_finite() && (norm - 1.0).abs() <= 1e-3) {
        return Err(format!("rotation {q:?} (x, y, z, w) has norm {norm}; expected a unit quaternion"));
    }
    Ok(())
}
