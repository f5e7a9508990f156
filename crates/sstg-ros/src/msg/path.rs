use super::{Header, Message, PoseStamped, SchemaPart};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `nav_msgs/msg/Path`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Path {
    /// Header.
    pub header: Header,
    /// Poses along the path.
    pub poses: Vec<PoseStamped>,
}

impl Message for Path {
    const TYPE: &'static str = "nav_msgs/msg/Path";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "nav_msgs/Path",
        definition: "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
        deps: &[&Header::SCHEMA, &PoseStamped::SCHEMA],
    };
    fn write(&self, w: &mut Writer) {
        self.header.write(w);
        w.count(self.poses.len());
        for p in &self.poses {
            p.write(w);
        }
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        let header = Header::read(r)?;
        let n = r.count()?;
        Ok(Self { header, poses: (0..n).map(|_| PoseStamped::read(r)).collect::<Result<_>>()? })
    }
}
