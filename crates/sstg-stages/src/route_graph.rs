//! The survey topology as a Nav2 Route Server graph (GeoJSON, `nav2_route/graphs/*.geojson`): nodes are
//! `Point` features (`id`, `frame`), edges are directed `MultiLineString` features (`id`, `startid`, `endid`,
//! `cost`), one per direction; ids are unique over nodes and edges. The metadata carries the node's floor and
//! the edge's geodesic length, so Nav2 plugins can score by it.

use sstg_tables::edges::EdgeRow;
use sstg_tables::nodes::NodeRow;

use crate::error::{Error, Result};

/// The GeoJSON text of `scene`'s topology.
pub fn geojson(scene: &str, nodes: &[NodeRow], edges: &[EdgeRow]) -> Result<String> {
    let mut ns: Vec<&NodeRow> = nodes.iter().filter(|n| n.scene_id == scene).collect();
    if ns.is_empty() {
        let mut scenes: Vec<&str> = nodes.iter().map(|n| n.scene_id.as_str()).collect();
        scenes.sort_unstable();
        scenes.dedup();
        return Err(Error::BadInput(format!("no nodes for scene {scene:?}; the run has {}", scenes.join(", "))));
    }
    ns.sort_by_key(|n| n.node_id);
    let index: std::collections::BTreeMap<u32, &NodeRow> = ns.iter().map(|n| (n.node_id, *n)).collect();
    let mut features = Vec::new();
    for n in &ns {
        features.push(serde_json::json!({
            "type": "Feature",
            "properties": {"id": n.node_id, "frame": "map", "metadata": {"floor": n.floor, "z_m": n.z_m, "source": n.source}},
            "geometry": {"type": "Point", "coordinates": [n.x_m, n.y_m]},
        }));
    }
    let mut next_id = ns.last().map_or(0, |n| u64::from(n.node_id) + 1);
    for e in edges.iter().filter(|e| e.scene_id == scene) {
        let (Some(a), Some(b)) = (index.get(&e.source_node), index.get(&e.target_node)) else {
            return Err(Error::BadTable {
                table: "edges",
                problem: format!(
                    "scene {scene}: edge {} -> {} names a node that is not in nodes",
                    e.source_node, e.target_node
                ),
            });
        };
        for (s, t) in [(a, b), (b, a)] {
            features.push(serde_json::json!({
                "type": "Feature",
                "properties": {
                    "id": next_id,
                    "startid": s.node_id,
                    "endid": t.node_id,
                    "cost": e.geodesic_m,
                    "overridable": true,
                    "metadata": {"geodesic_m": e.geodesic_m, "euclidean_m": e.euclidean_m},
                },
                "geometry": {"type": "MultiLineString", "coordinates": [[[s.x_m, s.y_m], [t.x_m, t.y_m]]]},
            }));
            next_id += 1;
        }
    }
    let doc = serde_json::json!({
        "type": "FeatureCollection",
        "name": format!("sstg_{scene}"),
        "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::3857"}},
        "features": features,
    });
    serde_json::to_string_pretty(&doc).map(|s| s + "\n").map_err(|e| Error::BadInput(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nodes_then_both_directions_of_each_edge_with_unique_ids() {
        let node = |id: u32, x: f64| NodeRow {
            scene_id: "s".into(),
            node_id: id,
            x_m: x,
            y_m: 0.0,
            z_m: 0.0,
            yaw_rad: 0.0,
            floor: 0,
            source: "uniform_farthest_point".into(),
            sampling_seed: None,
        };
        let edge = EdgeRow { scene_id: "s".into(), source_node: 0, target_node: 1, euclidean_m: 1.0, geodesic_m: 1.2 };
        let text = geojson("s", &[node(0, 0.0), node(1, 1.0)], &[edge]).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let f = v["features"].as_array().unwrap();
        assert_eq!(f.len(), 4);
        assert_eq!(f[2]["properties"]["id"], 2);
        assert_eq!(
            (f[2]["properties"]["startid"].as_u64(), f[3]["properties"]["startid"].as_u64()),
            (Some(0), Some(1))
        );
        assert_eq!(f[3]["properties"]["cost"], 1.2);
        assert!(geojson("t", &[node(0, 0.0)], &[]).unwrap_err().to_string().contains("the run has s"));
    }
}
