use super::{Message, SchemaPart};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `builtin_interfaces/msg/Duration`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nanosec: u32,
}

impl Message for Duration {
    const TYPE: &'static str = "builtin_interfaces/msg/Duration";
    const SCHEMA: SchemaPart =
        SchemaPart { name: "builtin_interfaces/Duration", definition: "int32 sec\nuint32 nanosec\n", deps: &[] };
    fn write(&self, w: &mut Writer) {
        w.i32(self.sec);
        w.u32(self.nanosec);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self { sec: r.i32()?, nanosec: r.u32()? })
    }
}
