use super::{Message, Pose, SchemaPart, Time};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `nav_msgs/msg/MapMetaData`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MapMetaData {
    /// When the map was loaded.
    pub map_load_time: Time,
    /// Metres per cell.
    pub resolution: f32,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Pose of cell (0, 0)'s corner in the map frame.
    pub origin: Pose,
}

impl Message for MapMetaData {
    const TYPE: &'static str = "nav_msgs/msg/MapMetaData";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "nav_msgs/MapMetaData",
        definition: "builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\ngeometry_msgs/Pose origin\n",
        deps: &[&Time::SCHEMA, &Pose::SCHEMA],
    };
    fn write(&self, w: &mut Writer) {
        self.map_load_time.write(w);
        w.f32(self.resolution);
        w.u32(self.width);
        w.u32(self.height);
        self.origin.write(w);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self {
            map_load_time: Time::read(r)?,
            resolution: r.f32()?,
            width: r.u32()?,
            height: r.u32()?,
            origin: Pose::read(r)?,
        })
    }
}
