//! The camera-node baseline (REFERENCE.md §10): the destinations are the topology nodes themselves (the
//! sampled base position, not the camera, a box or a depth point), each scored per category by the maximum
//! confidence of its kept detections over all four views. No boxes or depth are used; nodes whose
//! detections have no valid depth or standoff are still candidates.

use std::collections::BTreeMap;

use sstg_tables::detections::DetectionRow;
use sstg_tables::nodes::NodeRow;

/// One node as a camera-node candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraNode {
    /// Scene.
    pub scene_id: String,
    /// Node.
    pub node_id: u32,
    /// The node's own position (its destination), metres.
    pub position: [f64; 3],
    /// Categories with a score, sorted.
    pub categories_all: Vec<String>,
    /// The best category (ties to the first seen), if any.
    pub category_primary: Option<String>,
    /// Max confidence per category.
    pub scores: BTreeMap<String, f64>,
}

/// The baseline over `nodes`, from the kept (`ok`) detections of `backend` (empty: all).
pub fn baseline<'a>(
    nodes: &[NodeRow],
    detections: impl IntoIterator<Item = &'a DetectionRow>,
    backend: &str,
) -> Vec<CameraNode> {
    let mut per: BTreeMap<(&str, u32), Vec<(&str, f64)>> = BTreeMap::new();
    let mut dets: Vec<&DetectionRow> = detections
        .into_iter()
        .filter(|d| d.status == sstg_tables::detections::Status::Ok && (backend.is_empty() || d.backend == backend))
        .collect();
    dets.sort_by_key(|d| (d.scene_id.as_str(), d.node_id, d.det_index));
    for d in dets {
        if let (Some(c), Some(conf)) = (d.category.as_deref(), d.confidence) {
            per.entry((d.scene_id.as_str(), d.node_id)).or_default().push((c, conf));
        }
    }
    nodes
        .iter()
        .map(|n| {
            let mut scores: BTreeMap<String, f64> = BTreeMap::new();
            let mut first_seen: Vec<String> = Vec::new();
            for (c, conf) in per.get(&(n.scene_id.as_str(), n.node_id)).into_iter().flatten() {
                let e = scores.entry((*c).to_owned()).or_insert_with(|| {
                    first_seen.push((*c).to_owned());
                    f64::NEG_INFINITY
                });
                *e = e.max(*conf);
            }
            // argmax over insertion order, ties to the first key (Python's max over a dict).
            let primary = first_seen.iter().fold(None::<&String>, |best, c| match best {
                Some(b) if scores[b] >= scores[c] => Some(b),
                _ => Some(c),
            });
            CameraNode {
                scene_id: n.scene_id.clone(),
                node_id: n.node_id,
                position: [n.x_m, n.y_m, n.z_m],
                categories_all: scores.keys().cloned().collect(),
                category_primary: primary.cloned(),
                scores,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(node: u32, i: u32, cat: &str, conf: f64) -> DetectionRow {
        DetectionRow {
            scene_id: "s".into(),
            node_id: node,
            backend: "sim-gpt54".into(),
            det_index: i,
            status: sstg_tables::detections::Status::Ok,
            view_index: Some(0),
            category: Some(cat.into()),
            confidence: Some(conf),
            x1: Some(0.1),
            y1: Some(0.1),
            x2: Some(0.2),
            y2: Some(0.2),
            scaled_from_1000: false,
        }
    }

    /// The authors' `test_camera_node_baseline_reuses_semantics_without_geometry`: node 3 at (1, 0, 2) with
    /// chair .6, chair .8, plant .7 keeps its position, categories [chair, plant], primary chair, scores
    /// {chair .8, plant .7}; no depth is involved.
    #[test]
    fn camera_node_baseline_reuses_semantics_without_geometry() {
        let node = NodeRow {
            scene_id: "s".into(),
            node_id: 3,
            x_m: 1.0,
            y_m: 0.0,
            z_m: 2.0,
            yaw_rad: 0.0,
            floor: 0,
            source: "uniform_farthest_point".into(),
            sampling_seed: None,
        };
        let mut rejected = det(3, 3, "bed", 0.99);
        rejected.status = sstg_tables::detections::Status::RejectedBox;
        let dets = [det(3, 0, "chair", 0.6), det(3, 1, "chair", 0.8), det(3, 2, "plant", 0.7), rejected];
        let out = baseline(&[node], &dets, "");
        assert_eq!(out.len(), 1);
        let c = &out[0];
        assert_eq!(c.position, [1.0, 0.0, 2.0]);
        assert_eq!(c.categories_all, ["chair", "plant"]);
        assert_eq!(c.category_primary.as_deref(), Some("chair"));
        assert_eq!(c.scores, BTreeMap::from([("chair".to_owned(), 0.8), ("plant".to_owned(), 0.7)]));
    }
}
