use super::{Message, Point, Quaternion, SchemaPart};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Pose {
    /// Position.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

impl Pose {
    /// The identity pose.
    pub fn identity() -> Self {
        Self::default()
    }
}

impl Message for Pose {
    const TYPE: &'static str = "geometry_msgs/msg/Pose";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "geometry_msgs/Pose",
        definition: "Point position\nQuaternion orientation\n",
        deps: &[&Point::SCHEMA, &Quaternion::SCHEMA],
    };
    fn write(&self, w: &mut Writer) {
        self.position.write(w);
        self.orientation.write(w);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self { position: Point::read(r)?, orientation: Quaternion::read(r)? })
    }
}
