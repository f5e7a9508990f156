//! A transform buffer, as ROS `tf2` keeps one: static and timestamped transforms between named frames, looked up
//! along the frame tree and interpolated at a stamp (linear in translation, spherical in rotation).
//!
//! Pure data: the ingest stage fills it from `/tf` and `/tf_static` and asks for `map_from_optical` at each image
//! stamp.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Translation3};

use crate::frames::Pose;

/// Why a lookup failed; each names the frames and the stamp.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TfError {
    /// No chain of transforms joins the two frames.
    #[error("no transform chain from {source_frame} to {target_frame} (known frames: {known})")]
    Unconnected {
        /// The frame asked for.
        target_frame: String,
        /// The frame given.
        source_frame: String,
        /// Frames the buffer has.
        known: String,
    },
    /// The stamp lies outside the recorded span of a dynamic transform (beyond the tolerance).
    #[error("transform {parent} -> {child} is not known at {stamp_ns} ns: recorded from {first_ns} to {last_ns} ns")]
    OutOfRange {
        /// Parent frame.
        parent: String,
        /// Child frame.
        child: String,
        /// The stamp asked for.
        stamp_ns: i64,
        /// First recorded stamp.
        first_ns: i64,
        /// Last recorded stamp.
        last_ns: i64,
    },
}

#[derive(Debug, Clone, Default)]
struct Edge {
    parent: String,
    is_static: bool,
    /// Samples sorted by stamp (one for static transforms).
    samples: Vec<(i64, Pose)>,
}

/// Transforms between frames. Each child has one parent, as in tf2.
#[derive(Debug, Clone, Default)]
pub struct TfBuffer {
    edges: BTreeMap<String, Edge>,
    /// How far outside a dynamic transform's recorded span a lookup may still use its end value, ns.
    tolerance_ns: i64,
}

/// Interpolates two poses at fraction `t` ∈ [0, 1]: lerp of translations, slerp of rotations.
pub fn interpolate(a: &Pose, b: &Pose, t: f64) -> Pose {
    let translation = a.translation.vector.lerp(&b.translation.vector, t);
    let rotation = a.rotation.slerp(&b.rotation, t);
    Isometry3::from_parts(Translation3::from(translation), rotation)
}

impl TfBuffer {
    /// An empty buffer that tolerates `tolerance_ns` of extrapolation at the ends of a dynamic transform.
    pub fn new(tolerance_ns: i64) -> Self {
        Self { edges: BTreeMap::new(), tolerance_ns }
    }

    /// Why recording `parent → child` would break the tree, as tf2 warns of it: `child` already has another
    /// parent (tf2 re-parents it, and every lookup through it changes), or `parent` descends from `child` (a
    /// cycle). `None` when the edge is new or the one already recorded.
    pub fn conflict(&self, parent: &str, child: &str) -> Option<String> {
        if let Some(e) = self.edges.get(child)
            && e.parent != parent
        {
            return Some(format!(
                "frame {child} has two parents, {} and {parent}: tf2 re-parents it, so every lookup through it changes",
                e.parent
            ));
        }
        let mut at = parent;
        for _ in 0..=self.edges.len() {
            if at == child {
                return Some(format!("transform {parent} -> {child} closes a cycle: {child} is above {parent}"));
            }
            match self.edges.get(at) {
                Some(e) => at = e.parent.as_str(),
                None => return None,
            }
        }
        None
    }

    /// Records `parent_from_child` at `stamp_ns` (static transforms hold at every stamp).
    pub fn insert(&mut self, parent: &str, child: &str, stamp_ns: i64, parent_from_child: Pose, is_static: bool) {
        let edge = self.edges.entry(child.to_owned()).or_default();
        parent.clone_into(&mut edge.parent);
        edge.is_static = is_static;
        if is_static {
            edge.samples = vec![(stamp_ns, parent_from_child)];
        } else {
            let at = edge.samples.partition_point(|(s, _)| *s <= stamp_ns);
            if at > 0 && edge.samples[at - 1].0 == stamp_ns {
                edge.samples[at - 1].1 = parent_from_child;
            } else {
                edge.samples.insert(at, (stamp_ns, parent_from_child));
            }
        }
    }

    fn edge_at(&self, child: &str, edge: &Edge, stamp_ns: i64) -> Result<Pose, TfError> {
        let s = &edge.samples;
        if edge.is_static || (s.len() == 1 && (s[0].0 - stamp_ns).abs() <= self.tolerance_ns) {
            return Ok(s[0].1);
        }
        let (first, last) = (s[0].0, s[s.len() - 1].0);
        let out_of_range = || TfError::OutOfRange {
            parent: edge.parent.clone(),
            child: child.to_owned(),
            stamp_ns,
            first_ns: first,
            last_ns: last,
        };
        if stamp_ns < first {
            return if first - stamp_ns <= self.tolerance_ns { Ok(s[0].1) } else { Err(out_of_range()) };
        }
        if stamp_ns > last {
            return if stamp_ns - last <= self.tolerance_ns { Ok(s[s.len() - 1].1) } else { Err(out_of_range()) };
        }
        let i = s.partition_point(|(t, _)| *t <= stamp_ns);
        if i == 0 {
            return Ok(s[0].1);
        }
        let (t0, p0) = s[i - 1];
        if t0 == stamp_ns || i == s.len() {
            return Ok(p0);
        }
        let (t1, p1) = s[i];
        Ok(interpolate(&p0, &p1, (stamp_ns - t0) as f64 / (t1 - t0) as f64))
    }

    /// `root_from_frame` and the root's name: the chain from `frame` up to the top of its tree.
    fn to_root(&self, frame: &str, stamp_ns: i64) -> Result<(String, Pose), TfError> {
        let mut pose = Pose::identity();
        let mut at = frame.to_owned();
        let mut hops = 0;
        while let Some(edge) = self.edges.get(&at) {
            pose = self.edge_at(&at, edge, stamp_ns)? * pose;
            at.clone_from(&edge.parent);
            hops += 1;
            if hops > self.edges.len() {
                break; // a cycle: stop rather than loop
            }
        }
        Ok((at, pose))
    }

    /// `target_from_source` at `stamp_ns`.
    pub fn lookup(&self, target: &str, source: &str, stamp_ns: i64) -> Result<Pose, TfError> {
        let (root_s, root_from_source) = self.to_root(source, stamp_ns)?;
        let (root_t, root_from_target) = self.to_root(target, stamp_ns)?;
        if root_s != root_t {
            let mut known: Vec<&str> =
                self.edges.keys().map(String::as_str).chain(self.edges.values().map(|e| e.parent.as_str())).collect();
            known.sort_unstable();
            known.dedup();
            return Err(TfError::Unconnected {
                target_frame: target.to_owned(),
                source_frame: source.to_owned(),
                known: known.join(", "),
            });
        }
        Ok(root_from_target.inverse() * root_from_source)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::{base_from_optical, pose_from_xyz_yaw};
    use std::f64::consts::FRAC_PI_2;

    fn buffer() -> TfBuffer {
        let mut tf = TfBuffer::new(0);
        tf.insert("base_link", "camera_link", 0, pose_from_xyz_yaw(0.0, 0.0, 1.25, 0.0), true);
        tf.insert(
            "camera_link",
            "optical",
            0,
            Isometry3::from_parts(Translation3::identity(), base_from_optical()),
            true,
        );
        tf.insert("map", "base_link", 1_000, pose_from_xyz_yaw(1.0, 0.0, 0.0, 0.0), false);
        tf.insert("map", "base_link", 3_000, pose_from_xyz_yaw(3.0, 2.0, 0.0, FRAC_PI_2), false);
        tf
    }

    /// Halfway between (1, 0, yaw 0) at 1 µs and (3, 2, yaw 90°) at 3 µs: (2, 1) with yaw 45°; the camera is
    /// 1.25 m above it, its optical z axis along the base heading.
    #[test]
    fn chains_and_interpolates() {
        let tf = buffer();
        let cam = tf.lookup("map", "optical", 2_000).unwrap();
        assert!((cam.translation.vector - nalgebra::Vector3::new(2.0, 1.0, 1.25)).norm() < 1e-12);
        let z = cam.rotation * nalgebra::Vector3::z();
        assert!(z.z.abs() < 1e-12, "the optical axis stays level");
        assert!((z.y.atan2(z.x) - FRAC_PI_2 / 2.0).abs() < 1e-12);
        // The inverse direction composes to identity.
        let back = tf.lookup("optical", "map", 2_000).unwrap();
        assert!((back * cam).translation.vector.norm() < 1e-12);
    }

    #[test]
    fn gaps_are_errors_naming_the_frames() {
        let tf = buffer();
        let err = tf.lookup("map", "optical", 5_000).unwrap_err();
        assert!(matches!(err, TfError::OutOfRange { ref child, .. } if child == "base_link"), "{err}");
        let err = tf.lookup("map", "lidar", 2_000).unwrap_err().to_string();
        assert!(err.contains("lidar") && err.contains("base_link"), "{err}");
        let tolerant = TfBuffer { tolerance_ns: 2_000, ..buffer() };
        assert!(tolerant.lookup("map", "optical", 5_000).is_ok());
    }
}
