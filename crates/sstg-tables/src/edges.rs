//! `edges`: topology edges. Sorted by `scene_id, source_node, target_node`, with `source_node < target_node`.

crate::define_table! {
    /// One undirected topology edge between two nodes.
    pub struct EdgeRow => "edges", version 1, made_by "topology", partitioned true,
    key [scene_id, source_node, target_node],
    {
        /// Scene id.
        scene_id: String,
        /// Lower node id.
        source_node: u32,
        /// Higher node id.
        target_node: u32,
        /// 3-D Euclidean distance between the nodes, metres.
        euclidean_m: f64,
        /// Navmesh geodesic distance between the nodes, metres.
        geodesic_m: f64,
    }
}
