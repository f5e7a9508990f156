use super::{Header, Message, SchemaPart};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `sensor_msgs/msg/CompressedImage`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CompressedImage {
    /// Header.
    pub header: Header,
    /// `jpeg` or `png` (image_transport may write e.g. `rgb8; jpeg compressed bgr8`).
    pub format: String,
    /// The compressed file.
    pub data: Vec<u8>,
}

impl Message for CompressedImage {
    const TYPE: &'static str = "sensor_msgs/msg/CompressedImage";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "sensor_msgs/CompressedImage",
        definition: "std_msgs/Header header\nstring format\nuint8[] data\n",
        deps: &[&Header::SCHEMA],
    };
    fn write(&self, w: &mut Writer) {
        self.header.write(w);
        w.string(&self.format);
        w.bytes(&self.data);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self { header: Header::read(r)?, format: r.string()?, data: r.bytes()? })
    }
}
