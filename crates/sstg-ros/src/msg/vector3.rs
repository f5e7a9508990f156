use super::{Message, SchemaPart};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

impl Message for Vector3 {
    const TYPE: &'static str = "geometry_msgs/msg/Vector3";
    const SCHEMA: SchemaPart =
        SchemaPart { name: "geometry_msgs/Vector3", definition: "float64 x\nfloat64 y\nfloat64 z\n", deps: &[] };
    fn write(&self, w: &mut Writer) {
        w.f64(self.x);
        w.f64(self.y);
        w.f64(self.z);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self { x: r.f64()?, y: r.f64()?, z: r.f64()? })
    }
}
