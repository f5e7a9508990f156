//! `candidates`: the residual layer H^R. Sorted by `scene_id, candidate_id`.
//!
//! Every kept detection gets a row, grounded or not; `status` says whether it became a STOP pose.
//! `candidate_id` follows node order, then detection order, as the authors' code iterates.

crate::define_table! {
    /// One detection grounded in 3-D: depth, object estimate, standoff and snapped STOP pose.
    pub struct CandidateRow => "candidates", version 1, made_by "ground", partitioned true,
    key [scene_id, candidate_id],
    {
        /// Scene id.
        scene_id: String,
        /// Candidate id within the scene (node order, then detection order).
        candidate_id: u32,
        /// Source node (where the detection was seen).
        node_id: u32,
        /// Detector backend.
        backend: String,
        /// Detection index within the response.
        det_index: u32,
        /// View the box is in.
        view_index: u32,
        /// Category.
        category: String,
        /// Raw detection confidence.
        confidence: f64,
        /// Box centre u, normalised.
        center_u: f64,
        /// Box centre v, normalised.
        center_v: f64,
        /// `ok`, or why the detection gave no reachable STOP pose.
        status: Status,
        /// 7×7 patch-median depth at the box centre, metres.
        depth_m: Option<f64>,
        /// Object estimate x (Eq. 2), metres (map frame).
        object_x_m: Option<f64>,
        /// Object estimate y, metres.
        object_y_m: Option<f64>,
        /// Object estimate z, metres.
        object_z_m: Option<f64>,
        /// Source base position x, metres.
        source_x_m: f64,
        /// Source base position y, metres.
        source_y_m: f64,
        /// Source base position z, metres.
        source_z_m: f64,
        /// Snapped STOP position x (Eq. 3 then snap), metres.
        stop_x_m: Option<f64>,
        /// Snapped STOP position y, metres.
        stop_y_m: Option<f64>,
        /// Snapped STOP position z, metres.
        stop_z_m: Option<f64>,
        /// STOP heading facing the object estimate, radians.
        stop_yaw_rad: Option<f64>,
        /// Geodesic from the source node to the STOP, metres.
        source_geodesic_m: Option<f64>,
    }
}

crate::vocabulary! {
    /// Whether a kept detection became a reachable STOP pose, and why not.
    pub enum Status {
        /// Grounded, with a reachable STOP pose.
        Ok = "ok",
        /// The detection names a view the node does not have.
        NoView = "no_view",
        /// No valid depth in the patch.
        NoDepth = "no_depth",
        /// Object and source (nearly) coincide in the ground plane.
        DegenerateDirection = "degenerate_direction",
        /// No navigable point near the standoff.
        SnapFailed = "snap_failed",
        /// No path from the source node.
        Unreachable = "unreachable",
    }
}
