use super::{Message, SchemaPart};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `sensor_msgs/msg/RegionOfInterest`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RegionOfInterest {
    /// Left column.
    pub x_offset: u32,
    /// Top row.
    pub y_offset: u32,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Whether to rectify.
    pub do_rectify: bool,
}

impl Message for RegionOfInterest {
    const TYPE: &'static str = "sensor_msgs/msg/RegionOfInterest";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "sensor_msgs/RegionOfInterest",
        definition: "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n",
        deps: &[],
    };
    fn write(&self, w: &mut Writer) {
        w.u32(self.x_offset);
        w.u32(self.y_offset);
        w.u32(self.height);
        w.u32(self.width);
        w.bool(self.do_rectify);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self { x_offset: r.u32()?, y_offset: r.u32()?, height: r.u32()?, width: r.u32()?, do_rectify: r.bool()? })
    }
}
