use super::{Message, SchemaPart};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `std_msgs/msg/String`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}

impl Message for StringMsg {
    const TYPE: &'static str = "std_msgs/msg/String";
    const SCHEMA: SchemaPart = SchemaPart { name: "std_msgs/String", definition: "string data\n", deps: &[] };
    fn write(&self, w: &mut Writer) {
        w.string(&self.data);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self { data: r.string()? })
    }
}
