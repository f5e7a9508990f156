//! Reading ROS 2 recordings: a rosbag2 directory (its `metadata.yaml` names the storage files) or a bare
//! `.mcap` file. Messages come back raw (topic, type, receive time, CDR bytes) in file order, to be decoded
//! with [`crate::msg::Message::decode`]. [`read_recording`] checks the file as `mcap doctor` does and keeps
//! everything readable from a damaged one.
//!
//! This is the transport layer of ingest: what a message *means* (TF, views, nodes) is the ingest stage's job.

use std::collections::BTreeMap;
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
            .map_err(|source| {
                Error::Io(sstg_core::fsx::FileError { action: "listing", path: path.to_path_buf(), source })
            })?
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
    let text = std::fs::read_to_string(&meta)
        .map_err(|source| Error::Io(sstg_core::fsx::FileError { action: "reading", path: meta.clone(), source }))?;
    let mut files: Vec<PathBuf> = Vec::new();
    for name in metadata_files(&meta, &text)? {
        let file = path.join(&name);
        let same = |f: &PathBuf| {
            f == &file || (f.canonicalize().ok().is_some() && f.canonicalize().ok() == file.canonicalize().ok())
        };
        if files.iter().any(same) {
            // Read twice, every message would count twice.
            return Err(Error::Bag {
                path: meta,
                problem: format!("relative_file_paths lists {name} twice; each storage file is read once"),
            });
        }
        files.push(file);
    }
    if files.is_empty() {
        return Err(Error::Bag { path: meta, problem: "relative_file_paths lists no storage file".into() });
    }
    Ok(files)
}

/// The storage files a rosbag2 `metadata.yaml` (its text; `meta` names it in errors) lists, as written.
pub fn metadata_files(meta: &Path, text: &str) -> Result<Vec<String>> {
    let bad = |problem: String| Error::Bag { path: meta.to_path_buf(), problem };
    let docs = sstg_nav::yaml::load(text).map_err(bad)?;
    let info = docs.first().map(|d| &d["rosbag2_bagfile_information"]);
    let Some(list) = info.and_then(|i| i["relative_file_paths"].as_vec()) else {
        return Err(bad(
            "no rosbag2_bagfile_information.relative_file_paths list (is this a rosbag2 metadata.yaml?)".into()
        ));
    };
    list.iter()
        .map(|item| {
            item.as_str()
                .map(str::to_owned)
                .ok_or_else(|| bad(format!("relative_file_paths: {item:?} is not a file name")))
        })
        .collect()
}

/// A channel of a recording, as its file declares it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// The storage file.
    pub file: PathBuf,
    /// Topic name.
    pub topic: String,
    /// Schema name (`pkg/msg/Type`), empty when the channel has no schema.
    pub type_name: String,
    /// Schema encoding (`ros2msg` for ROS 2).
    pub schema_encoding: String,
    /// Message encoding (`cdr` for ROS 2).
    pub message_encoding: String,
    /// Messages read on it.
    pub messages: u64,
}

/// Something wrong in a recording: where, and what.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// The storage file.
    pub file: PathBuf,
    /// Byte offset in the file where reading stopped or the record sits, when known.
    pub offset: Option<u64>,
    /// What is wrong and what was expected.
    pub what: String,
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.offset {
            Some(o) => write!(f, "{} (byte {o}): {}", self.file.display(), self.what),
            None => write!(f, "{}: {}", self.file.display(), self.what),
        }
    }
}

/// Everything readable in a recording, and what was wrong with it.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Recording {
    /// Messages in file order (only from channels that are valid ROS 2 channels).
    pub messages: Vec<RawMessage>,
    /// Channels declared, in declaration order.
    pub channels: Vec<ChannelInfo>,
    /// Problems found, in the order found. Empty for a healthy recording.
    pub problems: Vec<Problem>,
    /// Messages that could not be used (unknown channel, channel without a valid schema).
    pub unusable_messages: u64,
}

/// Reads a recording leniently and checks it as `mcap doctor` does: chunk CRCs (before any message of a
/// chunk is used), the data and summary section CRCs, every channel's schema present and `ros2msg`, every
/// channel `cdr`, every message on a declared channel. Reading a file stops at its first damaged record
/// (a truncated file, a bad CRC); everything before it is kept and the damage is listed in
/// [`Recording::problems`]. Only an unreadable path is an `Err`.
pub fn read_recording(path: &Path) -> Result<Recording> {
    let mut messages = Vec::new();
    let mut rec = read_recording_each(path, &mut |m| messages.push(m))?;
    rec.messages = messages;
    Ok(rec)
}

/// [`read_recording`] without holding the messages: each is handed to `on_message` as it is read, in file order,
/// so a reader that keeps only what it needs (one topic, or what it has not yet assembled) never holds the
/// recording. The returned [`Recording::messages`] is empty; channels, problems and counts are as
/// [`read_recording`] gives them.
pub fn read_recording_each(path: &Path, on_message: &mut dyn FnMut(RawMessage)) -> Result<Recording> {
    let mut rec = Recording::default();
    for file in storage_files(path)? {
        let opened = std::fs::File::open(&file)
            .map_err(|source| Error::Io(sstg_core::fsx::FileError { action: "reading", path: file.clone(), source }))?;
        let len = opened
            .metadata()
            .map_err(|source| Error::Io(sstg_core::fsx::FileError { action: "reading", path: file.clone(), source }))?
            .len();
        read_file(&file, std::io::BufReader::new(opened), len, &mut rec, on_message)?;
    }
    Ok(rec)
}

/// Reads one MCAP file held in memory as [`read_recording`] reads a file (`name` is only for messages).
pub fn read_mcap_bytes(name: &Path, bytes: &[u8]) -> Recording {
    let mut rec = Recording::default();
    let mut messages = Vec::new();
    // Reading from a slice cannot fail.
    let _ = read_file(name, bytes, bytes.len() as u64, &mut rec, &mut |m| messages.push(m));
    rec.messages = messages;
    rec
}

/// The most a chunk may hold once decompressed, whatever the file's size: a chunk is held whole to check its
/// CRC before any message of it is used, so its declared size is an allocation. It is what the largest view a
/// camera gives needs: ingest refuses images over 40 megapixels (`sstg_stages::ingest::MAX_IMAGE_PIXELS`),
/// whose 32FC1 depth is 160 MB. rosbag2 writes 768 KiB chunks and sstg about 4 MiB; an uncompressed 4K colour
/// image is 25 MB. A chunk that claims more (a few kilobytes of zstd can) is refused before it is decompressed.
pub const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// Streams one storage file through the sans-IO reader: at most one record (or one decompressed chunk) is held
/// at a time, and no record may claim more than the file holds (or, for a decompressed chunk, more than
/// [`MAX_CHUNK_BYTES`] or the file's size, whichever is larger).
fn read_file(
    file: &Path,
    mut source: impl std::io::Read,
    len: u64,
    rec: &mut Recording,
    on_message: &mut dyn FnMut(RawMessage),
) -> Result<()> {
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

    let limit = usize::try_from(len.max(MAX_CHUNK_BYTES)).unwrap_or(usize::MAX);
    let options = LinearReaderOptions::default()
        .with_prevalidate_chunk_crcs(true)
        .with_validate_data_section_crc(true)
        .with_validate_summary_section_crc(true)
        .with_record_length_limit(limit);
    let mut reader = LinearReader::new_with_options(options);
    let mut fed = 0u64;
    let mut records = Records { file, rec, on_message, schemas: BTreeMap::new(), channels: BTreeMap::new() };
    while let Some(event) = reader.next_event() {
        let event = match event {
            Ok(e) => e,
            Err(e) => {
                let what = match e {
                    mcap::McapError::UnexpectedEof => {
                        "the file ends inside a record: truncated (was the recording interrupted?)".to_owned()
                    }
                    mcap::McapError::RecordTooLarge { opcode, len: claimed } => format!(
                        "a record (opcode {opcode:#04x}) claims {claimed} bytes, more than a {len}-byte file \
                         can hold (a damaged length field)"
                    ),
                    mcap::McapError::ChunkTooLarge(claimed) | mcap::McapError::ChunkBufferTooLarge(claimed) => {
                        format!(
                            "a chunk claims {claimed} bytes decompressed, more than any camera view needs (at most \
                             {MAX_CHUNK_BYTES} bytes, or the {len}-byte file's size): a damaged size field, or \
                             not a camera recording"
                        )
                    }
                    other => other.to_string(),
                };
                records.problem(format!("{what}; reading stopped here"), Some(fed));
                break;
            }
        };
        match event {
            LinearReadEvent::ReadRequest(need) => {
                // Never ask the reader for more than the file has left: a length field cannot make us allocate.
                let left = usize::try_from(len.saturating_sub(fed)).unwrap_or(usize::MAX);
                let n = need.min(left);
                let buf = reader.insert(n);
                let got = read_full(&mut source, buf).map_err(|source| {
                    Error::Io(sstg_core::fsx::FileError { action: "reading", path: file.to_path_buf(), source })
                })?;
                reader.notify_read(got);
                fed += got as u64;
            }
            LinearReadEvent::Record { opcode, data } => match mcap::parse_record(opcode, data) {
                Ok(record) => records.take(record),
                Err(e) => records.problem(format!("unreadable record (opcode {opcode:#04x}): {e}"), None),
            },
        }
    }
    Ok(())
}

/// Reads until `buf` is full or the source ends; returns the bytes read.
fn read_full(source: &mut impl std::io::Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match source.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

/// The records of one file, as they are read: schemas and channels declared, messages kept on valid channels.
struct Records<'a> {
    file: &'a Path,
    rec: &'a mut Recording,
    on_message: &'a mut dyn FnMut(RawMessage),
    /// Schema id → (name, encoding).
    schemas: BTreeMap<u16, (String, String)>,
    /// Channel id → index in `rec.channels` (`None`: a channel whose messages cannot be used).
    channels: BTreeMap<u16, Option<usize>>,
}

impl Records<'_> {
    fn problem(&mut self, what: String, offset: Option<u64>) {
        self.rec.problems.push(Problem { file: self.file.to_path_buf(), offset, what });
    }

    fn take(&mut self, record: mcap::records::Record<'_>) {
        use mcap::records::Record;
        match record {
            Record::Schema { header, .. } => {
                if header.encoding != "ros2msg" {
                    self.problem(
                        format!("schema {} has encoding {:?}; expected ros2msg", header.name, header.encoding),
                        None,
                    );
                }
                self.schemas.insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(ch) => self.channel(&ch),
            Record::Message { header, data } => self.message(header.channel_id, header.log_time, data.into_owned()),
            _ => {}
        }
    }

    fn channel(&mut self, ch: &mcap::records::Channel) {
        if self.channels.contains_key(&ch.id) {
            return; // repeated in the summary section
        }
        let schema = self.schemas.get(&ch.schema_id).cloned();
        let valid = match &schema {
            None => {
                self.problem(
                    format!(
                        "channel {} names schema {} which the file does not define; expected a ros2msg schema \
                         before the channel",
                        ch.topic, ch.schema_id
                    ),
                    None,
                );
                false
            }
            Some((_, enc)) if enc != "ros2msg" => false,
            Some(_) if ch.message_encoding != "cdr" => {
                self.problem(
                    format!("channel {} has message encoding {:?}; expected cdr", ch.topic, ch.message_encoding),
                    None,
                );
                false
            }
            Some(_) => true,
        };
        let (name, enc) = schema.unwrap_or_default();
        self.rec.channels.push(ChannelInfo {
            file: self.file.to_path_buf(),
            topic: ch.topic.clone(),
            type_name: name,
            schema_encoding: enc,
            message_encoding: ch.message_encoding.clone(),
            messages: 0,
        });
        self.channels.insert(ch.id, valid.then_some(self.rec.channels.len() - 1));
    }

    fn message(&mut self, channel_id: u16, log_time_ns: u64, data: Vec<u8>) {
        match self.channels.get(&channel_id) {
            Some(Some(i)) => {
                let ch = &mut self.rec.channels[*i];
                ch.messages += 1;
                (self.on_message)(RawMessage {
                    topic: ch.topic.clone(),
                    type_name: ch.type_name.clone(),
                    log_time_ns,
                    data,
                });
            }
            Some(None) => self.rec.unusable_messages += 1,
            None => {
                self.rec.unusable_messages += 1;
                if self.rec.unusable_messages == 1 {
                    self.problem(format!("message on channel {channel_id} which the file never declared"), None);
                }
            }
        }
    }
}

/// Every message of a recording, in file order; any damage (bad CRC, truncation, a channel without a
/// valid schema) is an error naming the file. See [`read_recording`] for the lenient reader.
pub fn read_messages(path: &Path) -> Result<Vec<RawMessage>> {
    let rec = read_recording(path)?;
    if let Some(p) = rec.problems.first() {
        return Err(Error::Bag { path: p.file.clone(), problem: p.to_string() });
    }
    Ok(rec.messages)
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically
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
        // metadata.yaml is read as YAML: flow style names the same storage file; a file that lists none says so.
        let meta = out.join("metadata.yaml");
        std::fs::write(&meta, "{rosbag2_bagfile_information: {version: 8, relative_file_paths: ['b_0.mcap']}}\n")
            .unwrap();
        assert_eq!(read_messages(&out).unwrap(), msgs);
        std::fs::write(&meta, "rosbag2_bagfile_information:\n  version: 8\n").unwrap();
        let e = read_messages(&out).unwrap_err().to_string();
        assert!(e.contains("metadata.yaml") && e.contains("relative_file_paths"), "{e}");
        std::fs::write(
            &meta,
            "rosbag2_bagfile_information:\n  relative_file_paths:\n    - b_0.mcap\n    - ./b_0.mcap\n",
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let e = storage_files(&out).unwrap_err().to_string();
        assert!(e.contains("lists ./b_0.mcap twice"), "{e}");
        // A kilobyte of nested aliases would expand to gigabytes: refused at the first alias, by line.
        let nested: Vec<String> = (0..16)
            .map(|i| {
                let prev = if i == 0 { "*x".to_owned() } else { format!("*x{}", i - 1) };
                format!("x{i}: &x{i} [{}]", vec![prev; 8].join(","))
            })
            .collect();
        let bomb =
            format!("x: &x [b_0.mcap, b_0.mcap, b_0.mcap, b_0.mcap, b_0.mcap, b_0.mcap]\n{}\n", nested.join("\n"));
        std::fs::write(&meta, bomb).unwrap_or_else(|e| panic!("{e}"));
        let e = storage_files(&out).unwrap_err().to_string();
        assert!(e.contains("metadata.yaml") && e.contains("line 2") && e.contains("alias"), "{e}");
        std::fs::remove_file(out.join("metadata.yaml")).unwrap();
        assert_eq!(read_messages(&out).unwrap(), msgs);
    }

    #[test]
    fn a_chunk_that_claims_gigabytes_is_refused_before_it_is_decompressed() {
        let dir = tempfile::tempdir().unwrap();
        let file = bag(dir.path()).join("b_0.mcap");
        let mut bytes = std::fs::read(&file).unwrap();
        // The first chunk record (opcode 0x06) after the magic and the header record; its uncompressed size
        // follows the opcode, the record length and two times.
        let header_len = u64::from_le_bytes(bytes[9..17].try_into().unwrap()) as usize;
        let chunk = 8 + 9 + header_len;
        assert_eq!(bytes[chunk], 0x06, "a chunk follows the header");
        bytes[chunk + 25..chunk + 33].copy_from_slice(&3_200_000_000u64.to_le_bytes());
        let rec = read_mcap_bytes(&file, &bytes);
        let what = rec.problems.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n");
        assert!(what.contains("claims 3200000000 bytes decompressed, more than any camera view needs"), "{what}");
        assert!(rec.messages.is_empty());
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

    #[test]
    fn a_truncated_or_corrupted_file_keeps_what_is_readable_and_says_what_is_wrong() {
        let dir = tempfile::tempdir().unwrap();
        let out = bag(dir.path());
        let file = out.join("b_0.mcap");
        let good = std::fs::read(&file).unwrap();
        let healthy = read_recording(&out).unwrap();
        assert!(healthy.problems.is_empty(), "{:?}", healthy.problems);
        assert_eq!(healthy.channels.len(), 1);
        assert_eq!(healthy.channels[0].messages, 3);

        std::fs::write(&file, &good[..good.len() - 40]).unwrap();
        let cut = read_recording(&out).unwrap();
        assert_eq!(cut.messages.len(), 3, "the chunk is complete; only the summary is cut");
        assert!(cut.problems[0].what.contains("truncated"), "{:?}", cut.problems);

        // Flip a byte inside the chunk's compressed data: its CRC no longer matches, and no message of it is used.
        let mut bad = good.clone();
        let at = good.len() / 3;
        bad[at] ^= 0xff;
        std::fs::write(&file, &bad).unwrap();
        let damaged = read_recording(&out).unwrap();
        assert!(!damaged.problems.is_empty());
        assert!(damaged.messages.len() < 3 || damaged.messages == healthy.messages);
        assert!(read_messages(&out).is_err());
    }
}
