use super::{Message, SchemaPart};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `std_msgs/msg/ColorRGBA`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ColorRgba {
    /// Red, 0–1.
    pub r: f32,
    /// Green, 0–1.
    pub g: f32,
    /// Blue, 0–1.
    pub b: f32,
    /// Alpha, 0–1.
    pub a: f32,
}

impl ColorRgba {
    /// From 8-bit RGB and an alpha.
    pub fn rgb8(rgb: [u8; 3], a: f32) -> Self {
        Self { r: f32::from(rgb[0]) / 255.0, g: f32::from(rgb[1]) / 255.0, b: f32::from(rgb[2]) / 255.0, a }
    }
}

impl Message for ColorRgba {
    const TYPE: &'static str = "std_msgs/msg/ColorRGBA";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "std_msgs/ColorRGBA",
        definition: "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
        deps: &[],
    };
    fn write(&self, w: &mut Writer) {
        for v in [self.r, self.g, self.b, self.a] {
            w.f32(v);
        }
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self { r: r.f32()?, g: r.f32()?, b: r.f32()?, a: r.f32()? })
    }
}
