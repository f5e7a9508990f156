use super::{Header, Message, SchemaPart};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `sensor_msgs/msg/Image`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Image {
    /// Header (stamp and optical frame).
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `rgb8`, `bgr8`, `16UC1`, `32FC1`, `32SC1`, ….
    pub encoding: String,
    /// 1 if big-endian.
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// Pixels.
    pub data: Vec<u8>,
}

impl Message for Image {
    const TYPE: &'static str = "sensor_msgs/msg/Image";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "sensor_msgs/Image",
        definition: "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n",
        deps: &[&Header::SCHEMA],
    };
    fn write(&self, w: &mut Writer) {
        self.header.write(w);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.encoding);
        w.u8(self.is_bigendian);
        w.u32(self.step);
        w.bytes(&self.data);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self {
            header: Header::read(r)?,
            height: r.u32()?,
            width: r.u32()?,
            encoding: r.string()?,
            is_bigendian: r.u8()?,
            step: r.u32()?,
            data: r.bytes()?,
        })
    }
}

/// Pixel decoders for `Image` payloads. A survey's images are tens of millions of pixels, so these live here,
/// in a crate the dev profile optimises (`Cargo.toml`), rather than as iterator chains in each caller.
pub mod pixels {
    /// Little-endian u16 values (16UC1, mono16) divided by `divisor` (1000 turns millimetres into metres); a
    /// trailing odd byte is ignored.
    pub fn u16_le_over(data: &[u8], divisor: f32) -> Vec<f32> {
        data.chunks_exact(2).map(|b| f32::from(u16::from_le_bytes([b[0], b[1]])) / divisor).collect()
    }

    /// Little-endian f32 values (32FC1); trailing bytes short of a value are ignored.
    pub fn f32_le(data: &[u8]) -> Vec<f32> {
        data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
    }

    /// Little-endian i32 values (32SC1); trailing bytes short of a value are ignored.
    pub fn i32_le(data: &[u8]) -> Vec<i32> {
        data.chunks_exact(4).map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn values_decode_little_endian() {
            assert_eq!(u16_le_over(&[0xe8, 0x03, 0x01, 0x00, 0xff], 1000.0), vec![1.0, 0.001]);
            assert_eq!(f32_le(&[0, 0, 0x80, 0x3f, 9]), vec![1.0]);
            assert_eq!(i32_le(&[0xff, 0xff, 0xff, 0xff, 7, 0, 0, 0]), vec![-1, 7]);
        }
    }
}
