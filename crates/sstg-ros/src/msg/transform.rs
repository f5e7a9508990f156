use super::{Message, Quaternion, SchemaPart, Vector3};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `geometry_msgs/msg/Transform`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Transform {
    /// Translation.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

impl Message for Transform {
    const TYPE: &'static str = "geometry_msgs/msg/Transform";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "geometry_msgs/Transform",
        definition: "Vector3 translation\nQuaternion rotation\n",
        deps: &[&Vector3::SCHEMA, &Quaternion::SCHEMA],
    };
    fn write(&self, w: &mut Writer) {
        self.translation.write(w);
        self.rotation.write(w);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self { translation: Vector3::read(r)?, rotation: Quaternion::read(r)? })
    }
}
