//! `visits`: the planned sequence of stops per episode and variant. Sorted by
//! `scene_id, variant, episode_key, rank`.

crate::define_table! {
    /// One planned visit: the candidate at a rank and the leg that reaches it.
    pub struct VisitRow => "visits", version 1, made_by "plan", partitioned true,
    key [scene_id, variant, episode_key, rank],
    {
        /// Scene id.
        scene_id: String,
        /// Variant name (see `variants`).
        variant: String,
        /// Episode key.
        episode_key: String,
        /// Rank, from 1; skipped unreachable legs still use up their rank.
        rank: u32,
        /// Layer of the candidate.
        layer: Layer,
        /// Category.
        category: String,
        /// Candidate id, for raw visits.
        candidate_id: Option<u32>,
        /// Cluster id, for fused visits.
        cluster_id: Option<u32>,
        /// Node id, for camera-node visits.
        node_id: Option<u32>,
        /// Ranking score: Q, confidence, or the camera-node maximum.
        score: f64,
        /// Support (distinct source nodes; 1 for raw visits).
        support: u32,
        /// STOP x, metres.
        stop_x_m: f64,
        /// STOP y, metres.
        stop_y_m: f64,
        /// STOP z, metres.
        stop_z_m: f64,
        /// STOP heading, radians.
        stop_yaw_rad: f64,
        /// Whether the leg from the previous stop is reachable.
        reachable: bool,
        /// Length of the leg from the previous stop (the start for rank 1), metres.
        leg_m: Option<f64>,
        /// Cumulative planned length up to this stop, metres.
        cumulative_m: Option<f64>,
    }
}

crate::vocabulary! {
    /// Which layer of the map a visit's candidate comes from.
    pub enum Layer {
        /// The fused layer H^F (a cluster).
        Fused = "H^F",
        /// The residual layer H^R (a grounded candidate).
        Residual = "H^R",
        /// A camera node (the camera-node baseline).
        Node = "node",
    }
}
