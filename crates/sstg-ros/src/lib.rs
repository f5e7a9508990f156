//! # sstg-ros
//!
//! ROS 2 messages, byte-exact in CDR, and the containers they travel in: MCAP files with the `ros2` profile
//! and rosbag2 directories (`metadata.yaml` version 8, which Humble and Jazzy both read).
//!
//! * [`cdr`]: plain CDR (XCDR1) little-endian, alignment counted from after the 4-byte header.
//! * [`msg`]: one file per message type, each with its complete `ros2msg` schema (dependencies included, so
//!   Foxglove and `mcap_ros2` decode without a ROS install).
//! * [`read`]: every message of a rosbag2 directory or `.mcap` file, raw, for ingest to decode.
//! * [`bag`]: a rosbag2 writer (one MCAP file, zstd chunks, QoS identical in `metadata.yaml` and the MCAP
//!   channel metadata), written into a temporary directory and renamed into place when finished.
//!
//! Its dependency rules are ARCHITECTURE.md's `dependency-rules` block (checked by `tests/check_dependencies.py`).
//!
//! ```
//! use sstg_ros::bag::{BagWriter, Qos};
//! use sstg_ros::msg::{Header, Pose, PoseStamped, Time};
//!
//! let dir = tempfile::tempdir()?;
//! let out = dir.path().join("goals");
//! let mut bag = BagWriter::create(&out)?;
//! let topic = bag.add_topic::<PoseStamped>("/goal_pose", Qos::reliable_volatile())?;
//! let goal = PoseStamped { header: Header::new(Time::from_ns(1_000_000_000), "map"), pose: Pose::identity() };
//! bag.write(topic, 1_000_000_000, &goal)?;
//! bag.finish()?; // goals/metadata.yaml + goals/goals_0.mcap
//! assert!(out.join("metadata.yaml").exists());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod bag;
pub mod cdr;
mod error;
pub mod foxglove;
pub mod msg;
pub mod read;

pub use error::{Error, Result};
