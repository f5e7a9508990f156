//! rosbag2 directories: `metadata.yaml` (version 8) and one MCAP file, as Humble and Jazzy write them.
//!
//! ROS2.md §A has the facts this follows: version 8 with the QoS profiles as a YAML *string* is the one version
//! both Humble and Jazzy decode; every key version 8 promises is written; the same QoS string goes into each
//! MCAP channel's `offered_qos_profiles`; chunks are zstd-compressed (message compression is not supported for
//! MCAP); the `rosbag2` metadata record carries `ROS_DISTRO` and `serialized_metadata`.
//!
//! The bag is written into a staging directory beside `<dir>` ([`sstg_core::fsx::Staging`]) and swapped into
//! place by [`BagWriter::finish`], so a crash never leaves a directory that looks like a complete bag. Output is deterministic: single-threaded zstd, no clock.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::msg::Message;

/// `metadata.yaml` version written.
pub const METADATA_VERSION: u32 = 8;

const INFINITE: &str = "    sec: 9223372036\n    nsec: 854775807";

/// An offered QoS profile, as rosbag2 records it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// 1 keep_last, 2 keep_all.
    pub history: u8,
    /// Queue depth.
    pub depth: u32,
    /// 1 reliable, 2 best_effort.
    pub reliability: u8,
    /// 1 transient_local, 2 volatile.
    pub durability: u8,
}

impl Qos {
    /// Reliable, volatile, keep last 10: sensor and goal topics.
    pub fn reliable_volatile() -> Self {
        Self { history: 1, depth: 10, reliability: 1, durability: 2 }
    }

    /// Reliable, transient local, keep last 1: `/tf_static` and `/map`, which late joiners must receive.
    pub fn latched() -> Self {
        Self { history: 1, depth: 1, reliability: 1, durability: 1 }
    }

    /// The v8 YAML string (a one-element list), identical in metadata.yaml and the MCAP channel metadata.
    pub fn yaml(&self) -> String {
        format!(
            "- history: {}\n  depth: {}\n  reliability: {}\n  durability: {}\n  deadline:\n{INFINITE}\n  lifespan:\n{INFINITE}\n  \
             liveliness: 1\n  liveliness_lease_duration:\n{INFINITE}\n  avoid_ros_namespace_conventions: false",
            self.history, self.depth, self.reliability, self.durability
        )
    }
}

/// A topic handle returned by [`BagWriter::add_topic`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicId(usize);

#[derive(Debug)]
struct Topic {
    name: String,
    type_name: &'static str,
    qos: Qos,
    channel: u16,
    count: u64,
}

/// Writes one rosbag2 directory.
pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    mcap: mcap::Writer<BufWriter<File>>,
    /// Declared after the MCAP writer, so an abandoned bag's file is closed before its directory goes.
    staging: sstg_core::fsx::Staging,
    topics: Vec<Topic>,
    schemas: BTreeMap<&'static str, u16>,
    start_ns: Option<i64>,
    end_ns: i64,
    count: u64,
    distro: String,
}

impl std::fmt::Debug for BagWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BagWriter").field("dir", &self.dir).field("messages", &self.count).finish_non_exhaustive()
    }
}

fn yaml_quote(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

impl BagWriter {
    /// Starts a bag at `dir`, which must not exist yet.
    pub fn create(dir: &Path) -> Result<Self> {
        if dir.exists() {
            return Err(Error::Bag {
                path: dir.to_path_buf(),
                problem: "already exists; choose a new directory (rosbag2 refuses to overwrite too)".into(),
            });
        }
        Self::start(dir)
    }

    /// Starts a bag that will replace the bag at `dir` when finished (the old one stays until then). `dir`
    /// must be absent or a rosbag2 directory (it holds `metadata.yaml`).
    pub fn create_replacing(dir: &Path) -> Result<Self> {
        if dir.exists() && !dir.join("metadata.yaml").exists() {
            return Err(Error::Bag {
                path: dir.to_path_buf(),
                problem: "exists and is not a bag (no metadata.yaml); not replacing it".into(),
            });
        }
        Self::start(dir)
    }

    fn start(dir: &Path) -> Result<Self> {
        let bag_err = |problem: String| Error::Bag { path: dir.to_path_buf(), problem };
        let name = dir
            .file_name()
            .and_then(|n| n.to_str())
            .filter(|n| !n.is_empty())
            .ok_or_else(|| bag_err("needs a directory name".into()))?
            .to_owned();
        let staging = sstg_core::fsx::Staging::beside(dir).map_err(|source| {
            Error::Io(sstg_core::fsx::FileError { action: "creating", path: dir.to_path_buf(), source })
        })?;
        let file_name = format!("{name}_0.mcap");
        let path = staging.path().join(&file_name);
        let file = staging.file(&path).map_err(|source| {
            Error::Io(sstg_core::fsx::FileError { action: "creating", path: path.clone(), source })
        })?;
        let mcap = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(1)
            .compression_threads(0)
            .profile("ros2")
            .library("sstg-ros")
            .create(BufWriter::new(file))
            .map_err(|source| Error::Mcap { path: path.clone(), source })?;
        Ok(Self {
            dir: dir.to_path_buf(),
            file_name,
            mcap,
            staging,
            topics: Vec::new(),
            schemas: BTreeMap::new(),
            start_ns: None,
            end_ns: 0,
            count: 0,
            distro: "humble".into(),
        })
    }

    fn mcap_path(&self) -> PathBuf {
        self.staging.path().join(&self.file_name)
    }

    /// Declares a topic of message type `M`.
    pub fn add_topic<M: Message>(&mut self, name: &str, qos: Qos) -> Result<TopicId> {
        if self.topics.iter().any(|t| t.name == name) {
            return Err(Error::Bag { path: self.dir.clone(), problem: format!("topic {name} declared twice") });
        }
        let path = self.mcap_path();
        let schema = if let Some(id) = self.schemas.get(M::TYPE) {
            *id
        } else {
            {
                let id = self
                    .mcap
                    .add_schema(M::TYPE, "ros2msg", M::schema_text().as_bytes())
                    .map_err(|source| Error::Mcap { path: path.clone(), source })?;
                self.schemas.insert(M::TYPE, id);
                id
            }
        };
        let metadata = BTreeMap::from([
            ("offered_qos_profiles".to_owned(), qos.yaml()),
            ("topic_type_hash".to_owned(), String::new()),
        ]);
        let channel =
            self.mcap.add_channel(schema, name, "cdr", &metadata).map_err(|source| Error::Mcap { path, source })?;
        self.topics.push(Topic { name: name.to_owned(), type_name: M::TYPE, qos, channel, count: 0 });
        Ok(TopicId(self.topics.len() - 1))
    }

    /// Writes `msg` on `topic`, received at `stamp_ns`. The topic must have been declared for `M`.
    pub fn write<M: Message>(&mut self, topic: TopicId, stamp_ns: i64, msg: &M) -> Result<()> {
        let t = self
            .topics
            .get_mut(topic.0)
            .ok_or_else(|| Error::Bag { path: self.dir.clone(), problem: "unknown topic id".into() })?;
        if t.type_name != M::TYPE {
            return Err(Error::Bag {
                path: self.dir.clone(),
                problem: format!("topic {} is {}, not {}", t.name, t.type_name, M::TYPE),
            });
        }
        let stamp = u64::try_from(stamp_ns).map_err(|_| Error::Bag {
            path: self.dir.clone(),
            problem: format!("negative stamp {stamp_ns} on {}", t.name),
        })?;
        let header =
            mcap::records::MessageHeader { channel_id: t.channel, sequence: 0, log_time: stamp, publish_time: stamp };
        let path = self.staging.path().join(&self.file_name);
        self.mcap.write_to_known_channel(&header, &msg.encode()).map_err(|source| Error::Mcap { path, source })?;
        t.count += 1;
        self.count += 1;
        self.start_ns = Some(self.start_ns.map_or(stamp_ns, |s| s.min(stamp_ns)));
        self.end_ns = self.end_ns.max(stamp_ns);
        Ok(())
    }

    /// Number of messages written so far.
    pub fn message_count(&self) -> u64 {
        self.count
    }

    fn metadata_yaml(&self) -> String {
        let start = self.start_ns.unwrap_or(0);
        let duration = self.end_ns - start;
        let mut s = format!(
            "rosbag2_bagfile_information:\n  version: {METADATA_VERSION}\n  storage_identifier: mcap\n  duration:\n    nanoseconds: {duration}\n  \
             starting_time:\n    nanoseconds_since_epoch: {start}\n  message_count: {}\n  topics_with_message_count:\n",
            self.count
        );
        for t in &self.topics {
            let _ = write!(
                s,
                "    - topic_metadata:\n        name: {}\n        type: {}\n        serialization_format: cdr\n        \
                 offered_qos_profiles: {}\n        type_description_hash: \"\"\n      message_count: {}\n",
                t.name,
                t.type_name,
                yaml_quote(&t.qos.yaml()),
                t.count
            );
        }
        let _ = write!(
            s,
            "  compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    - {f}\n  files:\n    - path: {f}\n      \
             starting_time:\n        nanoseconds_since_epoch: {start}\n      duration:\n        nanoseconds: {duration}\n      \
             message_count: {}\n  custom_data: ~\n  ros_distro: {}\n",
            self.count,
            self.distro,
            f = self.file_name
        );
        s
    }

    /// Gives up: removes the partial bag, leaving nothing behind (an existing bag at the target stays).
    pub fn abandon(self) {
        drop(self);
    }

    /// Finishes the MCAP file, writes `metadata.yaml` and renames the bag into place.
    pub fn finish(mut self) -> Result<PathBuf> {
        let path = self.mcap_path();
        let yaml = self.metadata_yaml();
        let record = mcap::records::Metadata {
            name: "rosbag2".into(),
            metadata: BTreeMap::from([
                ("ROS_DISTRO".to_owned(), self.distro.clone()),
                ("serialized_metadata".to_owned(), yaml.clone()),
            ]),
        };
        self.mcap.write_metadata(&record).map_err(|source| Error::Mcap { path: path.clone(), source })?;
        self.mcap.finish().map_err(|source| Error::Mcap { path: path.clone(), source })?;
        let meta = self.staging.path().join("metadata.yaml");
        sstg_core::fsx::write_atomic(&meta, yaml.as_bytes())
            .map_err(|source| Error::Io(sstg_core::fsx::FileError { action: "writing", path: meta, source }))?;
        let topics: Vec<(&str, &str)> = self.topics.iter().map(|t| (t.name.as_str(), t.type_name)).collect();
        let layout = crate::foxglove::layout(&topics);
        let text = serde_json::to_string_pretty(&layout).unwrap_or_default() + "\n";
        let file = self.staging.path().join(crate::foxglove::LAYOUT_FILE);
        sstg_core::fsx::write_atomic(&file, text.as_bytes())
            .map_err(|source| Error::Io(sstg_core::fsx::FileError { action: "writing", path: file, source }))?;
        let dir = self.dir.clone();
        drop(self.mcap);
        self.staging.commit().map_err(|source| {
            Error::Io(sstg_core::fsx::FileError { action: "renaming into place", path: dir.clone(), source })
        })?;
        Ok(dir)
    }
}
