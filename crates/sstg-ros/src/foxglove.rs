//! A Foxglove layout for a bag: `foxglove_layout.json`, written beside `metadata.yaml` in every rosbag2
//! directory sstg writes, so `foxglove` opens the bag ready to read (Layouts → Import from file).
//!
//! The layout names only the bag's own topics: a 3D panel (following the `map` frame) with every topic the 3D
//! panel draws (`/map`, `/plan`, `/sstg/candidates`, `/goal_pose`, poses, TF), an Image panel on the colour
//! camera when the bag has one (a survey capture), and a Raw Messages panel on the first `std_msgs/String`
//! topic (`/sstg/events`) or on the node openings of a survey. The JSON is Foxglove's own layout format
//! (`configById`, `layout` as a split tree, `globalVariables`, `userNodes`, `playbackConfig`), with keys in a
//! fixed order, so the same bag gives the same file.

use serde_json::{Value, json};

/// The file name, inside the bag directory.
pub const LAYOUT_FILE: &str = "foxglove_layout.json";

/// Message types the 3D panel draws.
const THREE_D: &[&str] = &[
    "nav_msgs/msg/OccupancyGrid",
    "nav_msgs/msg/Path",
    "visualization_msgs/msg/MarkerArray",
    "geometry_msgs/msg/PoseStamped",
    "tf2_msgs/msg/TFMessage",
];

/// The layout of a bag with these `(topic, type)` pairs.
pub fn layout(topics: &[(&str, &str)]) -> Value {
    let three_d: Vec<&str> = topics.iter().filter(|(_, t)| THREE_D.contains(t)).map(|(n, _)| *n).collect();
    // The colour camera, not the simulation's semantic ids.
    let image = topics
        .iter()
        .filter(|(n, t)| *t == "sensor_msgs/msg/Image" && !n.contains("semantic") && !n.contains("depth"))
        .map(|(n, _)| *n)
        .next();
    let raw = topics
        .iter()
        .find(|(_, t)| *t == "std_msgs/msg/String")
        .or_else(|| topics.iter().find(|(n, t)| *t == "geometry_msgs/msg/PoseStamped" && n.contains("node")))
        .map(|(n, _)| *n);
    let visible: serde_json::Map<String, Value> =
        three_d.iter().map(|t| ((*t).to_owned(), json!({ "visible": true }))).collect();
    let mut config = serde_json::Map::new();
    config.insert(
        "3D!sstg3d".into(),
        json!({ "followTf": "map", "topics": visible, "cameraState": { "distance": 25, "perspective": false } }),
    );
    let mut side = Vec::new();
    if let Some(i) = image {
        config.insert("Image!sstgimage".into(), json!({ "imageMode": { "imageTopic": i } }));
        side.push("Image!sstgimage");
    }
    if let Some(r) = raw {
        config.insert("RawMessages!sstgevents".into(), json!({ "topicPath": r, "diffEnabled": false }));
        side.push("RawMessages!sstgevents");
    }
    let tree = match side.as_slice() {
        [] => json!("3D!sstg3d"),
        [one] => json!({ "first": "3D!sstg3d", "second": one, "direction": "row", "splitPercentage": 65 }),
        [a, b, ..] => json!({
            "first": "3D!sstg3d",
            "second": { "first": a, "second": b, "direction": "column", "splitPercentage": 50 },
            "direction": "row",
            "splitPercentage": 60,
        }),
    };
    json!({
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": { "speed": 1 },
        "layout": tree,
    })
}

/// Every topic a layout names (its panels' topics), for checking it against the bag.
pub fn topics_named(layout: &Value) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(config) = layout.get("configById").and_then(Value::as_object) {
        for panel in config.values() {
            if let Some(t) = panel.get("topics").and_then(Value::as_object) {
                out.extend(t.keys().cloned());
            }
            for key in ["topicPath"] {
                if let Some(t) = panel.get(key).and_then(Value::as_str) {
                    out.push(t.to_owned());
                }
            }
            if let Some(t) = panel.pointer("/imageMode/imageTopic").and_then(Value::as_str) {
                out.push(t.to_owned());
            }
        }
    }
    out.sort();
    out.dedup();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_layout_names_only_the_bags_topics() {
        let nav = [
            ("/tf_static", "tf2_msgs/msg/TFMessage"),
            ("/sstg/events", "std_msgs/msg/String"),
            ("/sstg/candidates", "visualization_msgs/msg/MarkerArray"),
            ("/plan", "nav_msgs/msg/Path"),
            ("/goal_pose", "geometry_msgs/msg/PoseStamped"),
            ("/map", "nav_msgs/msg/OccupancyGrid"),
        ];
        let l = layout(&nav);
        let named = topics_named(&l);
        assert!(named.iter().all(|t| nav.iter().any(|(n, _)| n == t)), "{named:?}");
        assert!(named.contains(&"/map".to_owned()) && named.contains(&"/sstg/events".to_owned()));
        assert_eq!(l["layout"]["first"], "3D!sstg3d");
        let survey = [
            ("/camera/color/image_raw", "sensor_msgs/msg/Image"),
            ("/camera/semantic/image_raw", "sensor_msgs/msg/Image"),
            ("/survey/node", "geometry_msgs/msg/PoseStamped"),
        ];
        let l = layout(&survey);
        assert_eq!(l["configById"]["Image!sstgimage"]["imageMode"]["imageTopic"], "/camera/color/image_raw");
        assert_eq!(l["configById"]["RawMessages!sstgevents"]["topicPath"], "/survey/node");
    }
}
