use super::{Header, Message, Quaternion, SchemaPart, Time, Transform, Vector3};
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

impl TransformStamped {
    /// `parent ← child` at `stamp_ns`: a translation and a unit rotation `[x, y, z, w]`.
    pub fn new(stamp_ns: i64, parent: &str, child: &str, translation: [f64; 3], rotation: [f64; 4]) -> Self {
        let [x, y, z] = translation;
        let [qx, qy, qz, qw] = rotation;
        Self {
            header: Header::new(Time::from_ns(stamp_ns), parent),
            child_frame_id: child.to_owned(),
            transform: Transform {
                translation: Vector3 { x, y, z },
                rotation: Quaternion { x: qx, y: qy, z: qz, w: qw },
            },
        }
    }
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
