//! `scenes`: one row per scene. Sorted by `scene_id`.

crate::define_table! {
    /// One scene: where it came from, its floors and bounds.
    pub struct SceneRow => "scenes", version 1, made_by "ingest", partitioned true,
    key [scene_id],
    {
        /// Scene id (the partition directory; letters, digits, '.', '_', '-').
        scene_id: String,
        /// Position in the sorted scene list; seeds derive from it (seed = base + scene_index).
        scene_index: u32,
        /// Where the scene came from: `synthetic`, `robot_bag` or `habitat`.
        source: String,
        /// Number of floors (navmesh layers).
        floor_count: u32,
        /// Minimum x of the navigable bounds, metres (map frame).
        min_x_m: f64,
        /// Minimum y of the navigable bounds, metres.
        min_y_m: f64,
        /// Minimum z of the navigable bounds, metres.
        min_z_m: f64,
        /// Maximum x of the navigable bounds, metres.
        max_x_m: f64,
        /// Maximum y of the navigable bounds, metres.
        max_y_m: f64,
        /// Maximum z of the navigable bounds, metres.
        max_z_m: f64,
        /// Navigable floor area, square metres, when known.
        navigable_area_m2: Option<f64>,
    }
}
