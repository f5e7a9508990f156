use super::{Header, Message, Pose, SchemaPart};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PoseStamped {
    /// Header.
    pub header: Header,
    /// Pose.
    pub pose: Pose,
}

impl Message for PoseStamped {
    const TYPE: &'static str = "geometry_msgs/msg/PoseStamped";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "geometry_msgs/PoseStamped",
        definition: "std_msgs/Header header\nPose pose\n",
        deps: &[&Header::SCHEMA, &Pose::SCHEMA],
    };
    fn write(&self, w: &mut Writer) {
        self.header.write(w);
        self.pose.write(w);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self { header: Header::read(r)?, pose: Pose::read(r)? })
    }
}
