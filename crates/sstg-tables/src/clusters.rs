//! `clusters`: the fused layer H^F. Sorted by `scene_id, category, cluster_id`.
//!
//! Categories are fused in sorted order; `cluster_id` is the order in which each cluster's lowest-index
//! member appears. Dropped clusters stay with `retained = false`.

crate::define_table! {
    /// One fused object hypothesis.
    pub struct ClusterRow => "clusters", version 1, made_by "fuse", partitioned true,
    key [scene_id, category, cluster_id],
    {
        /// Scene id.
        scene_id: String,
        /// Category.
        category: String,
        /// Cluster id within (scene, category).
        cluster_id: u32,
        /// Support: number of distinct source nodes.
        support: u32,
        /// Number of member candidates.
        member_count: u32,
        /// Q: noisy-OR of per-source maxima, each capped at 0.99 (Eq. 4).
        q: f64,
        /// Highest raw confidence among members.
        best_confidence: f64,
        /// The representative: the highest-confidence member (first on ties).
        representative_candidate_id: u32,
        /// Representative STOP x, metres.
        stop_x_m: f64,
        /// Representative STOP y, metres.
        stop_y_m: f64,
        /// Representative STOP z, metres.
        stop_z_m: f64,
        /// Representative STOP heading, radians.
        stop_yaw_rad: f64,
        /// Representative object estimate x, metres.
        object_x_m: f64,
        /// Representative object estimate y, metres.
        object_y_m: f64,
        /// Representative object estimate z, metres.
        object_z_m: f64,
        /// Whether the cluster passes retention (support ≥ min_support or best confidence ≥ keep_single).
        retained: bool,
    }
}
