//! `verdicts`: arrival verification at each visit. Sorted by `scene_id, variant, episode_key, rank`.

crate::define_table! {
    /// One arrival check: the verifier's answer, the depth rule and the decision.
    pub struct VerdictRow => "verdicts", version 1, made_by "verify", partitioned true,
    key [scene_id, variant, episode_key, rank],
    {
        /// Scene id.
        scene_id: String,
        /// Variant name.
        variant: String,
        /// Episode key.
        episode_key: String,
        /// Rank of the visit.
        rank: u32,
        /// Verifier backend: `sim` or `replay`.
        backend: String,
        /// `ok`, or `error` when the response could not be used (then accept is false).
        status: String,
        /// Signature of the candidate pose (the verification cache key).
        signature: String,
        /// The verifier said the target is visible.
        target_visible: bool,
        /// The verifier's STOP geometry: `valid`, `invalid` or `uncertain`.
        stop_geometry: String,
        /// The verifier's confidence, clamped to [0, 1].
        confidence: f64,
        /// Arrival view the box is in, when valid.
        view_index: Option<u32>,
        /// Central-half-box median depth, metres, when valid.
        depth_m: Option<f64>,
        /// Check: confidence ≥ 0.75.
        check_confidence: bool,
        /// Check: 0.25 ≤ depth ≤ 2.5 m.
        check_depth: bool,
        /// Check: stop geometry is `valid`.
        check_geometry: bool,
        /// Decision rule: `strict_dual_geometry`, `rgbd_only` or `visible_depth`.
        decision_rule: String,
        /// Whether the robot accepts this stop.
        accept: bool,
    }
}
