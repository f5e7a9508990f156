//! The service's durable state: an append-only journal of checksummed records. A record is appended and synced to
//! disk before the request that made it is answered, so whatever a client was told survives a `kill -9` or a power
//! cut. Reopening replays every record. A record cut short by a crash is the one unanswered write; it is dropped
//! (and said). Damage anywhere else is refused with its offset, never skipped.
//!
//! The layout: the 8 bytes `SSTGJ01\n`, then records of `length: u32 LE`, `crc32(payload): u32 LE`, `payload`
//! (one JSON object).

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The first bytes of every journal.
pub const MAGIC: &[u8; 8] = b"SSTGJ01\n";
/// Larger records are refused (a request's record holds its goals; views are never journalled).
const MAX_RECORD: usize = 16 * 1024 * 1024;

/// An open journal.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    file: File,
    /// Records appended since it was opened.
    appended: u64,
}

/// One record as the journal holds it: length, checksum, payload.
pub fn record(payload: &[u8]) -> Vec<u8> {
    let mut record = Vec::with_capacity(8 + payload.len());
    record.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    record.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
    record.extend_from_slice(payload);
    record
}

/// Where the bytes after `at`, cut from a journal as a torn tail, are kept.
pub fn torn_path(path: &Path, at: usize) -> PathBuf {
    let mut name = path.file_name().map_or_else(|| "journal".into(), std::ffi::OsStr::to_os_string);
    name.push(format!(".torn-at-{at}"));
    path.with_file_name(name)
}

/// What reopening found.
#[derive(Debug, Default)]
pub struct Replay {
    /// Every whole record's payload, in order.
    pub records: Vec<Vec<u8>>,
    /// Bytes of a record cut short at the end (never acknowledged), cut off and kept in [`torn_path`].
    pub torn_bytes: u64,
    /// Where the whole records end.
    pub whole_bytes: usize,
}

fn damaged(path: &Path, offset: u64, what: &str) -> Error {
    Error::Journal(format!(
        "{}: {what} at byte {offset}; the journal is damaged before its end, so nothing after it can be trusted. \
         Move it aside to start empty, or restore it from a copy",
        path.display()
    ))
}

impl Journal {
    /// Opens `path`, creating it (and its directory) when missing, and replays it.
    pub fn open(path: &Path) -> Result<(Self, Replay)> {
        let io = |e: std::io::Error| Error::Journal(format!("{}: {e}", path.display()));
        if !path.exists() {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(io)?;
            }
            sstg_core::fsx::write_atomic(path, MAGIC).map_err(io)?;
        }
        let mut file = OpenOptions::new().read(true).write(true).open(path).map_err(io)?;
        // One writer: a second server on the same journal would interleave its records with this one's.
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(Error::Journal(format!(
                    "{} is in use by another sstg serve (its lock is held); stop that one, or give this one its own \
                     --journal",
                    path.display()
                )));
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
        }
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes).map_err(io)?;
        let (replay, at) = replay(path, &bytes)?;
        if replay.torn_bytes > 0 {
            // Kept beside the journal before it is cut: a torn record was never acknowledged, but a length field
            // damaged in the middle would look the same, and what follows it must not vanish unseen.
            sstg_core::fsx::write_atomic(&torn_path(path, at), &bytes[at..]).map_err(io)?;
            file.set_len(at as u64).map_err(io)?;
            file.sync_all().map_err(io)?;
        }
        file.seek(SeekFrom::End(0)).map_err(io)?;
        Ok((Self { path: path.to_owned(), file, appended: 0 }, replay))
    }

    /// Appends one record and syncs it to disk.
    pub fn append(&mut self, payload: &[u8]) -> Result<()> {
        if payload.len() > MAX_RECORD {
            return Err(Error::Journal(format!("a record of {} bytes; at most {MAX_RECORD}", payload.len())));
        }
        let record = record(payload);
        let io = |e: std::io::Error| Error::Journal(format!("appending to {}: {e}", self.path.display()));
        self.file.write_all(&record).map_err(io)?;
        self.file.sync_data().map_err(io)?;
        self.appended += 1;
        Ok(())
    }

    /// Records appended since it was opened.
    pub fn appended(&self) -> u64 {
        self.appended
    }

    /// Where it is.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// The records of a journal's bytes, and where the whole ones end (a torn tail after that is in `torn_bytes`).
///
/// # Errors
/// [`Error::Journal`] naming `path` when the bytes are not a journal or are damaged before their end.
pub fn replay(path: &Path, bytes: &[u8]) -> Result<(Replay, usize)> {
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(Error::Journal(format!(
            "{}: not an sstg serve journal (it does not start with {MAGIC:?})",
            path.display()
        )));
    }
    let mut replay = Replay::default();
    let mut at = MAGIC.len();
    while at < bytes.len() {
        let rest = &bytes[at..];
        if rest.len() < 8 {
            replay.torn_bytes = rest.len() as u64;
            break;
        }
        let len = u32::from_le_bytes([rest[0], rest[1], rest[2], rest[3]]) as usize;
        let crc = u32::from_le_bytes([rest[4], rest[5], rest[6], rest[7]]);
        if len > MAX_RECORD {
            return Err(damaged(path, at as u64, &format!("a record length of {len} bytes")));
        }
        if rest.len() < 8 + len {
            replay.torn_bytes = rest.len() as u64;
            break;
        }
        let payload = &rest[8..8 + len];
        if crc32fast::hash(payload) != crc {
            if rest.len() == 8 + len {
                // The last record, written in part before a crash: never acknowledged.
                replay.torn_bytes = rest.len() as u64;
                break;
            }
            return Err(damaged(path, at as u64, "a record whose checksum does not match"));
        }
        replay.records.push(payload.to_vec());
        at += 8 + len;
    }
    replay.whole_bytes = at;
    Ok((replay, at))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_survive_reopening_and_a_torn_tail_is_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state").join("journal");
        let (mut j, r) = Journal::open(&path).unwrap();
        assert!(r.records.is_empty());
        j.append(b"{\"a\":1}").unwrap();
        j.append(b"{\"b\":2}").unwrap();
        drop(j);
        let whole = std::fs::read(&path).unwrap();
        let (_, r) = Journal::open(&path).unwrap();
        assert_eq!(r.records, [b"{\"a\":1}".to_vec(), b"{\"b\":2}".to_vec()]);
        // Every cut inside the last record drops that record only.
        let last_start = whole.len() - 15;
        for cut in last_start + 1..whole.len() {
            #[allow(clippy::disallowed_methods)]
            std::fs::write(&path, &whole[..cut]).unwrap();
            let (mut j, r) = Journal::open(&path).unwrap();
            assert_eq!(r.records.len(), 1, "cut at {cut}");
            assert_eq!(r.torn_bytes as usize, cut - last_start);
            let kept = std::fs::read(torn_path(&path, last_start)).unwrap();
            assert_eq!(kept, whole[last_start..cut], "the cut bytes are kept beside the journal");
            j.append(b"{\"c\":3}").unwrap();
            drop(j);
            let (_, r) = Journal::open(&path).unwrap();
            assert_eq!(r.records.last().unwrap(), b"{\"c\":3}", "appending after a torn tail");
        }
    }

    #[test]
    fn a_second_writer_is_refused_while_the_first_holds_the_journal() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("journal");
        let (first, _) = Journal::open(&path).unwrap();
        assert!(Journal::open(&path).unwrap_err().to_string().contains("in use by another sstg serve"));
        drop(first);
        assert!(Journal::open(&path).is_ok(), "free again once the first is closed");
    }

    #[test]
    fn damage_before_the_end_is_refused_with_its_offset() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("journal");
        let (mut j, _) = Journal::open(&path).unwrap();
        j.append(b"{\"a\":1}").unwrap();
        j.append(b"{\"b\":2}").unwrap();
        drop(j);
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[MAGIC.len() + 9] ^= 0x20;
        #[allow(clippy::disallowed_methods)]
        std::fs::write(&path, &bytes).unwrap();
        let err = Journal::open(&path).unwrap_err().to_string();
        assert!(err.contains("checksum") && err.contains("at byte 8"), "{err}");
        #[allow(clippy::disallowed_methods)]
        std::fs::write(&path, b"hello").unwrap();
        assert!(Journal::open(&path).unwrap_err().to_string().contains("not an sstg serve journal"));
    }
}
