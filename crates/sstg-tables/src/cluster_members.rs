//! `cluster_members`: which candidates form each cluster. Sorted by
//! `scene_id, category, cluster_id, candidate_id`.

crate::define_table! {
    /// One candidate's membership in a cluster.
    pub struct ClusterMemberRow => "cluster_members", version 1, made_by "fuse", partitioned true,
    key [scene_id, category, cluster_id, candidate_id],
    {
        /// Scene id.
        scene_id: String,
        /// Category.
        category: String,
        /// Cluster id.
        cluster_id: u32,
        /// Member candidate.
        candidate_id: u32,
        /// Whether this member is the cluster's representative.
        is_representative: bool,
    }
}
