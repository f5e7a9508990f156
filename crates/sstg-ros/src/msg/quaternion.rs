use super::{Message, SchemaPart};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

impl Quaternion {
    /// A rotation by `yaw_rad` about +z.
    pub fn from_yaw(yaw_rad: f64) -> Self {
        Self { x: 0.0, y: 0.0, z: (yaw_rad / 2.0).sin(), w: (yaw_rad / 2.0).cos() }
    }
}

impl Message for Quaternion {
    const TYPE: &'static str = "geometry_msgs/msg/Quaternion";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "geometry_msgs/Quaternion",
        definition: "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
        deps: &[],
    };
    fn write(&self, w: &mut Writer) {
        w.f64(self.x);
        w.f64(self.y);
        w.f64(self.z);
        w.f64(self.w);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self { x: r.f64()?, y: r.f64()?, z: r.f64()?, w: r.f64()? })
    }
}
