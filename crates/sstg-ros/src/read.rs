//! Reading ROS 2 recordings: a rosbag2 directory (its `metadata.yaml` names the storage files) or a bare
//! `.mcap` file. Messages come back raw (topic, type, receive time, CDR bytes) in file order, to be decoded
//! with [`crate::msg::Message::decode`]; the MCAP reader checks chunk CRCs.
//!
//! This is the transport layer of ingest: what a message *means* (TF, views, nodes) is the ingest stage's job.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// One recorded message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    /// Topic name.
    pub topic: String,
    /// Schema name (`pkg/msg/Type`), empty when the channel has no schema.
    pub type_name: String,
    /// Receive time, nanoseconds.
    pub log_time_ns: u64,
    /// The CDR payload.
    pub data: Vec<u8>,
}

/// The storage files of a recording: the MCAP files a rosbag2 `metadata.yaml` lists, or the file itself.
pub fn storage_files(path: &Path) -> Result<Vec<PathBuf>> {
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    let meta = path.join("metadata.yaml");
    if !meta.exists() {
        // A directory without metadata: every .mcap in it, sorted (what `ros2 bag reindex` would find).
        let mut files: Vec<PathBuf> = std::fs::read_dir(path)
            .map_err(|source| Error::Io { action: "listing", path: path.to_path_buf(), source })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(Error::Bag {
                path: path.to_path_buf(),
                problem: "no metadata.yaml and no .mcap file; expected a rosbag2 directory or an .mcap file".into(),
            });
        }
        return Ok(files);
    }
    let text =
        std::fs::read_to_string(&meta).map_err(|source| Error::Io { action: "reading", path: meta.clone(), source })?;
    // relative_file_paths is a YAML list of plain scalars: read its items without a YAML library.
    let mut files = Vec::new();
    let mut in_list = false;
    for line in text.lines() {
        let trimmed = line.trim();
        if trimmed.starts_with("relative_file_paths:") {
            in_list = true;
            let rest = trimmed.trim_start_matches("relative_file_paths:").trim();
            for item in
                rest.trim_start_matches('[').trim_end_matches(']').split(',').map(str::trim).filter(|s| !s.is_empty())
            {
                files.push(path.join(item.trim_matches('"')));
            }
            continue;
        }
        if in_list {
            if let Some(item) = trimmed.strip_prefix("- ") {
                files.push(path.join(item.trim().trim_matches('"')));
            } else {
                in_list = false;
            }
        }
    }
    if files.is_empty() {
        return Err(Error::Bag { path: meta, problem: "relative_file_paths lists no storage file".into() });
    }
    Ok(files)
}

/// Every message of a recording, in file order. A damaged file (bad CRC, truncated) is an error naming it.
pub fn read_messages(path: &Path) -> Result<Vec<RawMessage>> {
    let mut out = Vec::new();
    for file in storage_files(path)? {
        let bytes =
            std::fs::read(&file).map_err(|source| Error::Io { action: "reading", path: file.clone(), source })?;
        let stream = mcap::MessageStream::new(&bytes).map_err(|source| Error::Mcap { path: file.clone(), source })?;
        for message in stream {
            let m = message.map_err(|source| Error::Mcap { path: file.clone(), source })?;
            out.push(RawMessage {
                topic: m.channel.topic.clone(),
                type_name: m.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
                log_time_ns: m.log_time,
                data: m.data.into_owned(),
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::{BagWriter, Qos};
    use crate::msg::{Header, Message, PoseStamped, Time};

    fn bag(dir: &Path) -> PathBuf {
        let out = dir.join("b");
        let mut w = BagWriter::create(&out).unwrap();
        let t = w.add_topic::<PoseStamped>("/survey/node", Qos::reliable_volatile()).unwrap();
        for i in 0..3 {
            w.write(
                t,
                100 + i,
                &PoseStamped { header: Header::new(Time::from_ns(100 + i), "map"), ..Default::default() },
            )
            .unwrap();
        }
        w.finish().unwrap()
    }

    #[test]
    fn reads_a_bag_directory_a_bare_mcap_and_a_directory_without_metadata() {
        let dir = tempfile::tempdir().unwrap();
        let out = bag(dir.path());
        let msgs = read_messages(&out).unwrap();
        assert_eq!(msgs.len(), 3);
        assert_eq!(msgs[1].type_name, "geometry_msgs/msg/PoseStamped");
        assert_eq!(PoseStamped::decode(&msgs[2].data).unwrap().header.stamp.to_ns(), 102);
        assert_eq!(read_messages(&out.join("b_0.mcap")).unwrap(), msgs);
        std::fs::remove_file(out.join("metadata.yaml")).unwrap();
        assert_eq!(read_messages(&out).unwrap(), msgs);
    }

    #[test]
    fn a_damaged_file_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let out = bag(dir.path());
        let file = out.join("b_0.mcap");
        let bytes = std::fs::read(&file).unwrap();
        std::fs::write(&file, &bytes[..bytes.len() / 2]).unwrap();
        let err = read_messages(&out).unwrap_err().to_string();
        assert!(err.contains("b_0.mcap"), "{err}");
        let empty = dir.path().join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        assert!(read_messages(&empty).unwrap_err().to_string().contains("no metadata.yaml"));
    }
}
