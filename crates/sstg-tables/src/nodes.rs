//! `nodes`: the goal-independent topology. Sorted by `scene_id, node_id`.
//!
//! `node_id` is the farthest-point selection order, so the first ⌈f·N⌉ nodes are the density prefix f.

crate::define_table! {
    /// One topology node: a survey stop of the robot base.
    pub struct NodeRow => "nodes", version 1, made_by "topology", partitioned true,
    key [scene_id, node_id],
    {
        /// Scene id.
        scene_id: String,
        /// Node id = farthest-point selection order (density prefixes are nested).
        node_id: u32,
        /// Base position x, metres (map frame, REP-103).
        x_m: f64,
        /// Base position y, metres.
        y_m: f64,
        /// Base position z (floor height), metres.
        z_m: f64,
        /// Base heading about +z, radians (0 for farthest-point nodes).
        yaw_rad: f64,
        /// Navmesh floor (layer) index.
        floor: u32,
        /// How the node was made: `uniform_farthest_point`, `survey` (from a capture) or `target_view`.
        source: String,
        /// Seed of the navigable pool the node was drawn from, when sampled.
        sampling_seed: Option<i64>,
    }
}
