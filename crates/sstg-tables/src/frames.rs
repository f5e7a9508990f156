//! `frames`: the image bytes of each view. Sorted by `scene_id, node_id, view_index`.
//!
//! Raw images are stored tightly packed (row step = width × bytes per pixel), row-major, little-endian;
//! compressed colour images keep their JPEG or PNG bytes.

crate::define_table! {
    /// The colour and depth images of one view.
    pub struct FrameRow => "frames", version 1, made_by "ingest", partitioned true,
    key [scene_id, node_id, view_index],
    {
        /// Scene id.
        scene_id: String,
        /// Node id.
        node_id: u32,
        /// View index within the node.
        view_index: u32,
        /// Image stamp, nanoseconds.
        stamp_ns: i64,
        /// Colour encoding: `rgb8`, `bgr8`, `jpeg` or `png`.
        rgb_encoding: String,
        /// Colour image width, pixels.
        rgb_width: u32,
        /// Colour image height, pixels.
        rgb_height: u32,
        /// Colour image bytes (packed pixels, or the compressed file).
        rgb: Vec<u8>,
        /// Depth encoding: `16UC1` (millimetres) or `32FC1` (metres).
        depth_encoding: String,
        /// Depth image width, pixels.
        depth_width: u32,
        /// Depth image height, pixels.
        depth_height: u32,
        /// Depth image bytes, packed, little-endian.
        depth: Vec<u8>,
    }
}
