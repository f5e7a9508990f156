//! `outcomes`: evaluator-lane results per episode, variant and visit budget k. Sorted by
//! `scene_id, variant, episode_key, k`.

crate::define_table! {
    /// One episode's result under one variant when k visits are allowed.
    pub struct OutcomeRow => "outcomes", version 1, made_by "evaluate", partitioned true,
    key [scene_id, variant, episode_key, k],
    {
        /// Scene id.
        scene_id: String,
        /// Variant name.
        variant: String,
        /// Episode key.
        episode_key: String,
        /// Visit budget k (1 for single-target variants).
        k: u32,
        /// Target category.
        category: String,
        /// Measures used: `paper` (1.0 m to viewpoints) or `habitat-lab` (0.1 m, SPL from the reset distance).
        protocol: Protocol,
        /// Success within k visits.
        success: bool,
        /// SPL = S·ℓ/max(ℓ, p).
        spl: f64,
        /// Distance to goal of the final stop, metres (null when unreachable).
        dtg_m: Option<f64>,
        /// p: planned path length, metres.
        planned_m: f64,
        /// ℓ: optimal path length, metres.
        optimal_m: f64,
        /// Rank of the first successful visit, if any within the list.
        success_rank: Option<u32>,
        /// Visits attempted (reachable legs) within k.
        attempts: u32,
        /// Rank the verifier accepted, for autonomous variants.
        accepted_rank: Option<u32>,
        /// Failure reason: empty on success.
        failure: Failure,
        /// Verifier true accepts within k.
        true_accepts: u32,
        /// Verifier false accepts within k.
        false_accepts: u32,
        /// Verifier false rejects within k.
        false_rejects: u32,
        /// Verifier true rejects within k.
        true_rejects: u32,
    }
}

crate::vocabulary! {
    /// The evaluation protocol of a row.
    pub enum Protocol {
        /// The authors' code: success within 1.0 m (inclusive) of a goal viewpoint.
        Paper = "paper",
        /// habitat-lab's ObjectNav measures: success within 0.1 m (strict), SPL from the reset distance.
        Habitat = "habitat-lab",
    }
}

crate::vocabulary! {
    /// Why an episode failed.
    pub enum Failure {
        /// It did not: the episode succeeded.
        None = "",
        /// The map has no reachable candidate of the category.
        NoSemanticCandidate = "no_semantic_candidate",
        /// Every visit within k missed the goal.
        WrongSemanticCandidate = "wrong_semantic_candidate",
        /// The verifier accepted a visit that missed the goal (autonomous variants).
        FalseAccept = "false_accept",
        /// The verifier accepted no visit within k (autonomous variants).
        NoVerifierAccept = "no_verifier_accept",
    }
}
