//! `variants`: the factors of each ablation variant. Not partitioned. Sorted by `variant`.
//!
//! Every paper table is a SQL query that joins `outcomes` with this table and groups by factors.

crate::define_table! {
    /// One variant: a named combination of factors.
    pub struct VariantRow => "variants", version 1, made_by "plan", partitioned false,
    key [variant],
    {
        /// Variant name.
        variant: String,
        /// Study it belongs to: `main`, `topk`, `arrival`, `target_view`, `oracle`, `density`, `corruption`, ….
        study: String,
        /// Evaluation protocol: `paper` or `habitat`.
        protocol: String,
        /// Detector backend (`sim`, `replay`, …), when the variant uses detections.
        detector_backend: Option<String>,
        /// Detector profile or model (`gpt54`, `gpt-5.4`, …).
        detector_profile: Option<String>,
        /// Camera horizontal field of view, degrees.
        fov_deg: Option<f64>,
        /// Representation: `camera_node`, `raw`, `fused`, `fusion_aware`, `target_view`, `oracle`.
        representation: String,
        /// Policy: `single`, `topk`, `fusion_aware`, `distance`.
        policy: String,
        /// Maximum visits K.
        k_max: u32,
        /// Top-K separation, metres.
        separation_m: Option<f64>,
        /// Retention rule, e.g. `support2_or_0.92` or `all`.
        retention: Option<String>,
        /// Arrival decision rule, for autonomous variants.
        decision_rule: Option<String>,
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
