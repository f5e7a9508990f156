//! `frames`: the image bytes of each view. Sorted by `scene_id, node_id, view_index`.
//!
//! Raw images are stored tightly packed (row step = width × bytes per pixel), row-major, little-endian;
//! compressed colour images keep their JPEG or PNG bytes.

crate::vocabulary! {
    /// How a colour image's bytes are stored.
    pub enum RgbEncoding {
        /// Packed red, green, blue bytes.
        Rgb8 = "rgb8",
        /// Packed blue, green, red bytes.
        Bgr8 = "bgr8",
        /// A JPEG file.
        Jpeg = "jpeg",
        /// A PNG file.
        Png = "png",
    }
}

crate::vocabulary! {
    /// How a depth image's bytes are stored.
    pub enum DepthEncoding {
        /// Unsigned 16-bit millimetres, 0 invalid.
        Mm16 = "16UC1",
        /// 32-bit float metres, 0 or NaN invalid.
        M32 = "32FC1",
    }
}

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
        rgb_encoding: RgbEncoding,
        /// Colour image width, pixels.
        rgb_width: u32,
        /// Colour image height, pixels.
        rgb_height: u32,
        /// Colour image bytes (packed pixels, or the compressed file).
        rgb: Vec<u8>,
        /// Depth encoding: `16UC1` (millimetres) or `32FC1` (metres).
        depth_encoding: DepthEncoding,
        /// Depth image width, pixels.
        depth_width: u32,
        /// Depth image height, pixels.
        depth_height: u32,
        /// Depth image bytes, packed, little-endian.
        depth: Vec<u8>,
    }
}
