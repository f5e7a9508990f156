use super::{Header, Message, SchemaPart, Transform};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `geometry_msgs/msg/TransformStamped`: `header.frame_id` is the parent, `child_frame_id` the child.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TransformStamped {
    /// Header (parent frame).
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// parent_from_child.
    pub transform: Transform,
}

impl Message for TransformStamped {
    const TYPE: &'static str = "geometry_msgs/msg/TransformStamped";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "geometry_msgs/TransformStamped",
        definition: "std_msgs/Header header\nstring child_frame_id\nTransform transform\n",
        deps: &[&Header::SCHEMA, &Transform::SCHEMA],
    };
    fn write(&self, w: &mut Writer) {
        self.header.write(w);
        w.string(&self.child_frame_id);
        self.transform.write(w);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self { header: Header::read(r)?, child_frame_id: r.string()?, transform: Transform::read(r)? })
    }
}
