//! `goals`: ground truth, for the evaluator lane only. Sorted by
//! `scene_id, category, object_id, viewpoint_index`.
//!
//! One row per goal viewpoint; an object with no viewpoint has one row with a null `viewpoint_index`.
//! No mapping or planning stage may read this table.

crate::define_table! {
    /// One goal viewpoint of one goal object (evaluator lane only).
    pub struct GoalRow => "goals", version 1, made_by "episodes", partitioned true,
    key [scene_id, category, object_id, viewpoint_index],
    {
        /// Scene id.
        scene_id: String,
        /// Category.
        category: String,
        /// Object id within the scene.
        object_id: i64,
        /// Object centre x, metres (map frame).
        object_x_m: f64,
        /// Object centre y, metres.
        object_y_m: f64,
        /// Object centre z, metres.
        object_z_m: f64,
        /// Viewpoint index within the object, or null when it has none.
        viewpoint_index: Option<u32>,
        /// Viewpoint x, metres.
        viewpoint_x_m: Option<f64>,
        /// Viewpoint y, metres.
        viewpoint_y_m: Option<f64>,
        /// Viewpoint z, metres.
        viewpoint_z_m: Option<f64>,
        /// Viewpoint heading, radians.
        viewpoint_yaw_rad: Option<f64>,
        /// Fraction of the object visible from the viewpoint (Habitat's `iou`).
        iou: Option<f64>,
    }
}
