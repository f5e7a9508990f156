use super::{Message, SchemaPart, TransformStamped};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `tf2_msgs/msg/TFMessage`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TfMessage {
    /// Transforms.
    pub transforms: Vec<TransformStamped>,
}

impl Message for TfMessage {
    const TYPE: &'static str = "tf2_msgs/msg/TFMessage";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "tf2_msgs/TFMessage",
        definition: "geometry_msgs/TransformStamped[] transforms\n",
        deps: &[&TransformStamped::SCHEMA],
    };
    fn write(&self, w: &mut Writer) {
        w.count(self.transforms.len());
        for t in &self.transforms {
            t.write(w);
        }
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        let n = r.count()?;
        Ok(Self { transforms: (0..n).map(|_| TransformStamped::read(r)).collect::<Result<_>>()? })
    }
}
