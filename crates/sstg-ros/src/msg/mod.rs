//! ROS 2 message types, one file each, with their `ros2msg` definitions.

mod camera_info;
mod color_rgba;
mod compressed_image;
mod duration;
mod header;
mod image;
mod map_meta_data;
mod marker;
mod occupancy_grid;
mod path;
mod point;
mod pose;
mod pose_stamped;
mod quaternion;
mod region_of_interest;
mod string;
mod tf_message;
mod time;
mod transform;
mod transform_stamped;
mod vector3;

pub use camera_info::CameraInfo;
pub use color_rgba::ColorRgba;
pub use compressed_image::CompressedImage;
pub use duration::Duration;
pub use header::Header;
pub use image::{Image, pixels};
pub use map_meta_data::MapMetaData;
pub use marker::{Marker, MarkerArray, MeshFile, UvCoordinate};
pub use occupancy_grid::OccupancyGrid;
pub use path::Path;
pub use point::Point;
pub use pose::Pose;
pub use pose_stamped::PoseStamped;
pub use quaternion::Quaternion;
pub use region_of_interest::RegionOfInterest;
pub use string::StringMsg;
pub use tf_message::TfMessage;
pub use time::Time;
pub use transform::Transform;
pub use transform_stamped::TransformStamped;
pub use vector3::Vector3;

use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// One `.msg` definition and the definitions it uses.
#[derive(Debug)]
pub struct SchemaPart {
    /// `pkg/Type`, as in the `MSG:` lines of a `ros2msg` schema.
    pub name: &'static str,
    /// The `.msg` text.
    pub definition: &'static str,
    /// Types this definition refers to.
    pub deps: &'static [&'static SchemaPart],
}

/// A ROS 2 message with a byte-exact CDR encoding.
pub trait Message: Sized {
    /// `pkg/msg/Type`, the MCAP schema name and rosbag2 topic type.
    const TYPE: &'static str;
    /// The definition and its dependencies.
    const SCHEMA: SchemaPart;
    /// Writes the fields (no header).
    fn write(&self, w: &mut Writer);
    /// Reads the fields (no header).
    fn read(r: &mut Reader<'_>) -> Result<Self>;

    /// The CDR payload, with its encapsulation header.
    fn encode(&self) -> Vec<u8> {
        let mut w = Writer::new();
        self.write(&mut w);
        w.finish()
    }

    /// Decodes a CDR payload.
    fn decode(bytes: &[u8]) -> Result<Self> {
        let mut r = Reader::new(bytes, Self::TYPE)?;
        Self::read(&mut r)
    }

    /// The complete `ros2msg` schema: the definition, then every dependency once, each after a line of 80
    /// `=` and `MSG: pkg/Type`.
    fn schema_text() -> String {
        let mut seen = Vec::new();
        let mut out = Self::SCHEMA.definition.to_owned();
        collect(Self::SCHEMA.deps, &mut seen, &mut out);
        out
    }
}

fn collect(deps: &'static [&'static SchemaPart], seen: &mut Vec<&'static str>, out: &mut String) {
    for d in deps {
        if seen.contains(&d.name) {
            continue;
        }
        seen.push(d.name);
        out.push('\n');
        out.push_str(&"=".repeat(80));
        out.push_str("\nMSG: ");
        out.push_str(d.name);
        out.push('\n');
        out.push_str(d.definition);
        collect(d.deps, seen, out);
    }
}
