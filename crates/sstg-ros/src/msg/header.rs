use super::{Message, SchemaPart, Time};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Header {
    /// Stamp.
    pub stamp: Time,
    /// Frame id.
    pub frame_id: String,
}

impl Header {
    /// A header at `stamp` in `frame_id`.
    pub fn new(stamp: Time, frame_id: &str) -> Self {
        Self { stamp, frame_id: frame_id.to_owned() }
    }
}

impl Message for Header {
    const TYPE: &'static str = "std_msgs/msg/Header";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "std_msgs/Header",
        definition: "builtin_interfaces/Time stamp\nstring frame_id\n",
        deps: &[&Time::SCHEMA],
    };
    fn write(&self, w: &mut Writer) {
        self.stamp.write(w);
        w.string(&self.frame_id);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self { stamp: Time::read(r)?, frame_id: r.string()? })
    }
}
