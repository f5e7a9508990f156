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
        /// Verifier backend: `sim-<profile>` for the simulated verifier, or `replay`.
        backend: String,
        /// Whether the verifier's answer came back and parsed; when not `ok`, accept is false.
        status: crate::responses::Status,
        /// Signature of the candidate pose (the verification cache key).
        signature: String,
        /// The verifier said the target is visible.
        target_visible: bool,
        /// The verifier's STOP geometry (`uncertain` when it gave none or something else).
        stop_geometry: Geometry,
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
        /// Decision rule the accept was decided under.
        decision_rule: DecisionRule,
        /// Whether the robot accepts this stop.
        accept: bool,
    }
}

crate::vocabulary! {
    /// The verifier's judgement of the STOP geometry.
    pub enum Geometry {
        /// A valid place to stop and look at the target.
        Valid = "valid",
        /// Not a valid place (too close, blocked, facing away).
        Invalid = "invalid",
        /// The verifier could not tell, or answered something else.
        Uncertain = "uncertain",
    }
}

crate::vocabulary! {
    /// How an arrival is accepted from the verifier's answer and the measured depth.
    pub enum DecisionRule {
        /// Visible, confidence ≥ 0.75, depth 0.25–2.5 m, and the verifier's geometry valid (the paper's).
        StrictDualGeometry = "strict_dual_geometry",
        /// Visible, confidence ≥ 0.75 and depth in range: geometry from depth alone.
        RgbdOnly = "rgbd_only",
        /// Visible and depth in range, no confidence test (`arrival_evaluate --decision-policy visible_depth`).
        VisibleDepth = "visible_depth",
        /// Visible alone.
        Visible = "visible",
    }
}
