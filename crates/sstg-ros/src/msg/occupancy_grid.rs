use super::{Header, MapMetaData, Message, SchemaPart};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `nav_msgs/msg/OccupancyGrid`: values 0–100 or −1 (unknown), row-major from cell (0, 0).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OccupancyGrid {
    /// Header.
    pub header: Header,
    /// Geometry of the grid.
    pub info: MapMetaData,
    /// Cells.
    pub data: Vec<i8>,
}

impl Message for OccupancyGrid {
    const TYPE: &'static str = "nav_msgs/msg/OccupancyGrid";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "nav_msgs/OccupancyGrid",
        definition: "std_msgs/Header header\nMapMetaData info\nint8[] data\n",
        deps: &[&Header::SCHEMA, &MapMetaData::SCHEMA],
    };
    fn write(&self, w: &mut Writer) {
        self.header.write(w);
        self.info.write(w);
        w.count(self.data.len());
        for v in &self.data {
            w.i8(*v);
        }
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        let header = Header::read(r)?;
        let info = MapMetaData::read(r)?;
        let n = r.count()?;
        Ok(Self { header, info, data: (0..n).map(|_| r.i8()).collect::<Result<_>>()? })
    }
}
