//! `variants`: the factors of each ablation variant. Not partitioned. Sorted by `variant`.
//!
//! Every paper table is a SQL query that joins `outcomes` with this table and selects and groups by factors
//! (`depth`, `fusion`, `recovery`, `distance`, `k_max`, `separation_m`, `decision_rule`), not by names.

crate::define_table! {
    /// One variant: a named combination of factors.
    pub struct VariantRow => "variants", version 2, made_by "plan", partitioned false,
    key [variant],
    {
        /// Variant name.
        variant: String,
        /// Study it belongs to.
        study: Study,
        /// Evaluation protocol.
        protocol: crate::outcomes::Protocol,
        /// The lane it was planned in: `main`, or the name of a Table 5 control.
        lane: String,
        /// Detector backend (`sim-gpt54`, `replay`, …), when the variant uses detections.
        detector_backend: Option<String>,
        /// Detector profile or model (`gpt54`, `gpt-5.4`, …).
        detector_profile: Option<String>,
        /// Camera horizontal field of view, degrees.
        fov_deg: Option<f64>,
        /// Representation the destinations come from.
        representation: Representation,
        /// Policy.
        policy: Policy,
        /// Factor: detections are grounded metrically from RGB-D depth (false for camera nodes and the
        /// evaluator's studies).
        depth: bool,
        /// Factor: destinations come from the fused layer H^F.
        fusion: bool,
        /// Factor: where the visits after the first come from.
        recovery: Recovery,
        /// Factor: how leg lengths are measured, for planned variants.
        distance: Option<Distance>,
        /// Maximum visits K.
        k_max: u32,
        /// Top-K separation, metres.
        separation_m: Option<f64>,
        /// Retention rule, e.g. `min_support=2 or best>=0.92`, or `not fused`.
        retention: Option<String>,
        /// Arrival decision rule, for autonomous (verified) variants.
        decision_rule: Option<crate::verdicts::DecisionRule>,
        /// Density prefix fraction, for density variants.
        density_fraction: Option<f64>,
        /// Corruption: retained fraction of nodes.
        keep_probability: Option<f64>,
        /// Corruption: per-label dropout probability.
        semantic_dropout: Option<f64>,
        /// Corruption: false-positive probability.
        false_positive: Option<f64>,
        /// Corruption seed.
        corruption_seed: Option<i64>,
        /// One line for people.
        description: String,
    }
}

crate::vocabulary! {
    /// The study a variant belongs to.
    pub enum Study {
        /// A planned single-target variant (Tables 4, 5, S5).
        Single = "single",
        /// A planned Top-K variant (Tables 4, 6, S9).
        Topk = "topk",
        /// A verified (autonomous) copy of a planned variant (Table S10).
        Verification = "verification",
        /// Target-view coverage (Tables 3, S2).
        Coverage = "coverage",
        /// The independent oracle (Tables 3, S5).
        Oracle = "oracle",
        /// Topology density prefixes (Table S8).
        Density = "density",
        /// The corruption grid (Table S11).
        Corruption = "corruption",
    }
}

crate::vocabulary! {
    /// Where a variant's destinations come from.
    pub enum Representation {
        /// The best camera node of the category (the baseline).
        CameraNode = "camera_node",
        /// The residual layer H^R (grounded detections).
        Raw = "raw",
        /// The fused layer H^F.
        Fused = "fused",
        /// A primary from H^F, backups from H^R.
        FusionAware = "fusion_aware",
        /// One node per goal instance at its best viewpoint (evaluator geometry).
        TargetView = "target_view",
        /// Topology nodes labelled by the evaluator.
        IndependentOracle = "independent_oracle",
    }
}

crate::vocabulary! {
    /// How a variant picks and orders its destinations.
    pub enum Policy {
        /// One target: the best-ranked candidate.
        Single = "single",
        /// Up to K ranked targets, visited in order with oracle feedback (or until the verifier accepts).
        Topk = "topk",
        /// The nearest reachable labelled node (the evaluator's studies).
        Nearest = "nearest",
    }
}

crate::vocabulary! {
    /// Where the visits after the first come from.
    pub enum Recovery {
        /// There is one visit.
        None = "none",
        /// From the same layer as the first (raw Top-K, fused-only Top-K).
        SameLayer = "same_layer",
        /// From the residual layer H^R, after a fused primary (fusion-aware).
        Residual = "residual",
    }
}

crate::vocabulary! {
    /// How a planner measures leg lengths.
    pub enum Distance {
        /// Exact geodesics on the navmesh (the authors' code).
        Geodesic = "geodesic",
        /// Shortest paths on the topology graph (the paper text's reading).
        Graph = "graph",
    }
}

impl Representation {
    /// Whether destinations of this representation are grounded metrically from RGB-D depth.
    pub fn depth(self) -> bool {
        matches!(self, Self::Raw | Self::Fused | Self::FusionAware)
    }

    /// Whether destinations come from the fused layer H^F.
    pub fn fusion(self) -> bool {
        matches!(self, Self::Fused | Self::FusionAware)
    }

    /// Where the visits after the first come from, with at most `k_max` visits.
    pub fn recovery(self, k_max: u32) -> Recovery {
        match (self, k_max) {
            (_, 0 | 1) => Recovery::None,
            (Self::FusionAware, _) => Recovery::Residual,
            _ => Recovery::SameLayer,
        }
    }
}
