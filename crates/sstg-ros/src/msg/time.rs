use super::{Message, SchemaPart};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Time {
    /// From nanoseconds since the epoch.
    pub fn from_ns(ns: i64) -> Self {
        Self { sec: ns.div_euclid(1_000_000_000) as i32, nanosec: ns.rem_euclid(1_000_000_000) as u32 }
    }
    /// Nanoseconds since the epoch.
    pub fn to_ns(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

impl Message for Time {
    const TYPE: &'static str = "builtin_interfaces/msg/Time";
    const SCHEMA: SchemaPart =
        SchemaPart { name: "builtin_interfaces/Time", definition: "int32 sec\nuint32 nanosec\n", deps: &[] };
    fn write(&self, w: &mut Writer) {
        w.i32(self.sec);
        w.u32(self.nanosec);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self { sec: r.i32()?, nanosec: r.u32()? })
    }
}
