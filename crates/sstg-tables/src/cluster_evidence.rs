//! `cluster_evidence`: what each survey said about each fused hypothesis (fusion over time). Sorted by
//! `scene_id, category, cluster_id, epoch`.
//!
//! One row per hypothesis and survey epoch that saw it (`seen`: members from that epoch's views) or looked where
//! it stood without seeing it (`missed`: views of a later epoch with the estimate in frame, valid depth showing a
//! clear line of sight, and no detection of the category near it). A map of one survey has one `seen` row per
//! cluster. A hypothesis whose latest evidence is a miss that brings its Q below `fuse.time.gone_below` is not
//! retained in `clusters`; its rows here keep its history.

crate::vocabulary! {
    /// What one survey said about a hypothesis.
    pub enum State {
        /// Members from that epoch's views.
        Seen = "seen",
        /// Views of a later epoch looked where it stood and did not see it.
        Missed = "missed",
    }
}

crate::define_table! {
    /// One survey's evidence about one fused hypothesis.
    pub struct ClusterEvidenceRow => "cluster_evidence", version 1, made_by "fuse", partitioned true,
    key [scene_id, category, cluster_id, epoch],
    {
        /// Scene id.
        scene_id: String,
        /// Category.
        category: String,
        /// Cluster id within (scene, category) (`clusters.cluster_id`).
        cluster_id: u32,
        /// Survey epoch (`views.epoch`).
        epoch: u32,
        /// `seen` or `missed`.
        state: State,
        /// Distinct source nodes of this epoch among the members (0 when missed).
        support: u32,
        /// Views of this epoch that should have seen it and did not (0 when seen: misses count only after the
        /// latest epoch that saw it).
        misses: u32,
        /// Q after this epoch's evidence (log-odds: each miss adds ln(1 − fuse.time.detect_prob)).
        q_after: f64,
    }
}
