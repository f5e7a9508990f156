//! `views`: one camera view per row. Sorted by `scene_id, node_id, view_index`.
//!
//! A scene surveyed several times has each survey's views under its `epoch` (1, 2, … in stamp order); a later
//! survey's nodes are numbered after the earlier surveys' (`node_id` stays unique in the scene).

crate::define_table! {
    /// One camera view taken at a node: pose, intrinsics and stamp.
    pub struct ViewRow => "views", version 2, made_by "ingest", partitioned true,
    key [scene_id, node_id, view_index],
    {
        /// Scene id.
        scene_id: String,
        /// Node the view was taken at.
        node_id: u32,
        /// View index within the node (0..4 for the paper's survey, yaw 0/90/180/270°).
        view_index: u32,
        /// Yaw of the view relative to the node heading, degrees.
        yaw_offset_deg: f64,
        /// Image stamp, nanoseconds (header.stamp of the colour image).
        stamp_ns: i64,
        /// Base position x at the stamp, metres (map frame).
        base_x_m: f64,
        /// Base position y at the stamp, metres.
        base_y_m: f64,
        /// Base position z at the stamp, metres.
        base_z_m: f64,
        /// Base heading at the stamp, radians.
        base_yaw_rad: f64,
        /// map_from_camera translation x (optical frame origin), metres.
        camera_x_m: f64,
        /// map_from_camera translation y, metres.
        camera_y_m: f64,
        /// map_from_camera translation z, metres.
        camera_z_m: f64,
        /// map_from_camera rotation quaternion x (optical frame: z forward, x right, y down).
        camera_qx: f64,
        /// map_from_camera rotation quaternion y.
        camera_qy: f64,
        /// map_from_camera rotation quaternion z.
        camera_qz: f64,
        /// map_from_camera rotation quaternion w.
        camera_qw: f64,
        /// Image width, pixels.
        width: u32,
        /// Image height, pixels.
        height: u32,
        /// Focal length x, pixels (CameraInfo K[0]).
        fx: f64,
        /// Focal length y, pixels (K[4]).
        fy: f64,
        /// Principal point x, pixels (K[2]; pixel centres at integers).
        cx: f64,
        /// Principal point y, pixels (K[5]).
        cy: f64,
        /// Horizontal field of view, degrees (derived from fx and width).
        hfov_deg: f64,
        /// Camera optical frame id of the images.
        frame_id: String,
        /// The survey the view belongs to: 1 for the first (the only one of a single survey), 2 for the next.
        epoch: u32,
    }
}
