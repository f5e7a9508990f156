//! `object_changes`: the objects a changed world (`sstg world rearrange`) moved, removed or added, for the
//! evaluator only (it names objects and where they stand). Sorted by `scene_id, object_id`.

crate::vocabulary! {
    /// How an object changed.
    pub enum Change {
        /// It stands elsewhere in its room.
        Moved = "moved",
        /// It is gone.
        Removed = "removed",
        /// It is new.
        Added = "added",
    }
}

crate::define_table! {
    /// One object that changed between a world and its rearranged copy.
    pub struct ObjectChangeRow => "object_changes", version 1, made_by "changes", partitioned true,
    key [scene_id, object_id],
    {
        /// Scene id.
        scene_id: String,
        /// Object instance id.
        object_id: u32,
        /// Its category.
        category: String,
        /// `moved`, `removed` or `added`.
        change: Change,
        /// Centre before (moved), x, metres.
        from_x_m: Option<f64>,
        /// Centre before, y, metres.
        from_y_m: Option<f64>,
        /// Centre after (moved), x, metres.
        to_x_m: Option<f64>,
        /// Centre after, y, metres.
        to_y_m: Option<f64>,
    }
}
