//! The content-addressed stage cache.
//!
//! A stage's **key** is the SHA-256 of canonical JSON of its name, version, parameters and the digests of its
//! inputs; never a path or a clock (as in DVC and Bazel). Its outputs live in `CACHE/<stage>/<key>/` with a
//! `manifest.json` that lists every output with its digest and row count.
//!
//! **Atomicity.** An entry is built in `CACHE/<stage>/.tmp-<key>-<pid>/` and renamed into place once its
//! manifest is written, so an entry either exists whole or not at all: a run killed mid-stage leaves only a
//! temporary directory, which no run trusts and the next builder of that key removes.
//!
//! **Concurrency.** Building a key takes an exclusive lock on `CACHE/.locks/<stage>-<key>.lock` (an OS file
//! lock, released when the process dies), so two runs that need the same entry build it once: the second waits,
//! then finds it.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::Read;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::error::{Error, Result, io};

/// The manifest file of an entry.
pub const MANIFEST: &str = "manifest.json";

/// One output of an entry.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Artifact {
    /// SHA-256 of the output's files (relative paths and bytes, in path order).
    pub digest: String,
    /// Rows, for a table.
    pub rows: Option<u64>,
}

/// What an entry holds and how it was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Stage name.
    pub stage: String,
    /// Stage version.
    pub version: u32,
    /// The key.
    pub key: String,
    /// Canonical parameters.
    pub params: Value,
    /// Input name → digest.
    pub inputs: BTreeMap<String, String>,
    /// Output name (a table, or a directory such as `world`) → artifact.
    pub outputs: BTreeMap<String, Artifact>,
    /// What the stage reported: counts by status, dropped rows, notes.
    pub report: BTreeMap<String, Value>,
    /// Seconds the stage took when it was built.
    pub seconds: f64,
    /// The process's peak resident memory while the stage was built, bytes ([`crate::memory`]; absent where
    /// it cannot be measured, and in entries written before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peak_rss_bytes: Option<u64>,
    /// Every file of the entry (relative path → size and CRC-32), checked on every hit.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub files: BTreeMap<String, FileCheck>,
}

/// What a hit checks of one file: its size and CRC-32 (the SHA-256 digests in [`Artifact`] are what keys are
/// made of). A file whose size and modification time are those recorded is taken as unchanged without being
/// read, as `git status` does: entries are never written after they are committed (runs hold copies or links to
/// a copy), so any
/// write to a file changes its time, and only then is the CRC computed. A change that also restores the time
/// (`touch -d`, `cp -p` over it) is not noticed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileCheck {
    /// Bytes.
    pub bytes: u64,
    /// CRC-32 (IEEE) of the bytes.
    pub crc32: u32,
    /// Modification time, nanoseconds since the Unix epoch, when it was committed (absent in older entries,
    /// which are always read).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mtime_ns: Option<i128>,
}

fn mtime_ns(path: &Path) -> Option<i128> {
    let t = fs::metadata(path).ok()?.modified().ok()?;
    let d = t.duration_since(std::time::UNIX_EPOCH).ok()?;
    i128::try_from(d.as_nanos()).ok()
}

/// Size and CRC-32 of every file under `dir` except the manifest (hidden temporary files skipped).
pub fn file_checks(dir: &Path) -> Result<BTreeMap<String, FileCheck>> {
    let mut out = BTreeMap::new();
    let mut buf = vec![0u8; 1 << 20];
    for (rel, abs) in entry_files(dir)? {
        let (bytes, crc32) = crc_of(&abs, &mut buf)?;
        out.insert(rel, FileCheck { bytes, crc32, mtime_ns: mtime_ns(&abs) });
    }
    Ok(out)
}

/// Every file of an entry but its manifest (hidden temporary files skipped): relative path → path.
fn entry_files(dir: &Path) -> Result<BTreeMap<String, PathBuf>> {
    let mut files = Vec::new();
    collect(dir, dir, &mut files)?;
    Ok(files
        .into_iter()
        .map(|(rel, abs)| (rel.to_string_lossy().replace('\\', "/"), abs))
        .filter(|(rel, _)| rel != MANIFEST)
        .collect())
}

/// Whether the file at `path` has the length and CRC-32 of `check` (false when it cannot be read).
/// A file whose length matches and whose modification time is the one recorded is taken as unchanged without
/// reading it (as [`Cache::lookup`] trusts an entry's own files); run directories' copies carry their entry's
/// time ([`stamp_like`]).
pub fn holds(path: &Path, check: &FileCheck) -> bool {
    if fs::metadata(path).map(|m| m.len()).ok() != Some(check.bytes) {
        return false;
    }
    if check.mtime_ns.is_some() && mtime_ns(path) == check.mtime_ns {
        return true;
    }
    let mut buf = vec![0u8; 1 << 20];
    crc_of(path, &mut buf).is_ok_and(|(bytes, crc32)| bytes == check.bytes && crc32 == check.crc32)
}

/// Gives the file at `path` (a copy of an entry's file) the modification time `check` recorded for the entry's,
/// so [`holds`] can later tell it unchanged without reading it. Best effort: a file system that keeps no such
/// times only makes [`holds`] read the file.
pub fn stamp_like(path: &Path, check: &FileCheck) {
    let Some(ns) = check.mtime_ns.and_then(|ns| u64::try_from(ns).ok()) else { return };
    let time = std::time::UNIX_EPOCH + std::time::Duration::from_nanos(ns);
    if let Ok(f) = File::options().write(true).open(path) {
        let _ = f.set_modified(time);
    }
}

/// Length and CRC-32 of a file, read through `buf`.
fn crc_of(path: &Path, buf: &mut [u8]) -> Result<(u64, u32)> {
    let mut h = crc32fast::Hasher::new();
    let bytes = stream(path, buf, |b| h.update(b))?;
    Ok((bytes, h.finalize()))
}

/// What is wrong with an entry's files, if anything: each file must have the size and CRC its manifest
/// records, and no file may be missing or added. Entries written before manifests listed their files are
/// checked against their outputs' SHA-256 digests instead.
fn damage(dir: &Path, m: &Manifest) -> Result<Option<String>> {
    if m.files.is_empty() {
        for (name, art) in &m.outputs {
            let path = dir.join(name);
            let is_table = sstg_tables::lookup(name).is_some();
            if !path.exists() && !is_table {
                return Ok(Some(format!("output {name} is missing")));
            }
            if path.exists() && digest_path(&path)? != art.digest {
                return Ok(Some(format!("output {name} does not match its digest")));
            }
        }
        return Ok(None);
    }
    let found = entry_files(dir)?;
    let mut buf = Vec::new();
    for (rel, want) in &m.files {
        let Some(abs) = found.get(rel) else { return Ok(Some(format!("{rel} is missing"))) };
        let bytes = fs::metadata(abs).map_err(io("reading", abs))?.len();
        if bytes != want.bytes {
            return Ok(Some(format!("{rel} is {bytes} bytes, {} when it was written", want.bytes)));
        }
        if want.mtime_ns.is_some() && mtime_ns(abs) == want.mtime_ns {
            continue;
        }
        if buf.is_empty() {
            buf = vec![0u8; 1 << 20];
        }
        if crc_of(abs, &mut buf)?.1 != want.crc32 {
            return Ok(Some(format!("{rel} has changed since it was written (its CRC-32 differs)")));
        }
    }
    if let Some(extra) = found.keys().find(|k| !m.files.contains_key(*k)) {
        return Ok(Some(format!("{extra} was added after the entry was written")));
    }
    Ok(None)
}

/// What identifies a stage's work: hashed into its key.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KeyInputs<'a> {
    /// Stage name.
    pub stage: &'a str,
    /// Stage version.
    pub version: u32,
    /// Canonical parameters.
    pub params: &'a Value,
    /// Input name → digest.
    pub inputs: &'a BTreeMap<String, String>,
    /// The declared outputs, each table with its schema version: a stage that gains an output, or whose table
    /// changes schema, gets new keys without anyone bumping a version.
    #[serde(skip)]
    pub outputs: &'a [sstg_stage_api::Port],
}

impl KeyInputs<'_> {
    /// The key: 32 hex digits of SHA-256 over the canonical JSON (object keys sorted).
    pub fn key(&self) -> String {
        let outputs: Vec<Value> = self
            .outputs
            .iter()
            .map(|o| match o {
                sstg_stage_api::Port::Table { name, schema_version } => {
                    serde_json::json!({ "table": name, "schema_version": schema_version })
                }
                sstg_stage_api::Port::Path(name) => serde_json::json!({ "path": name }),
                sstg_stage_api::Port::Family(pattern) => serde_json::json!({ "family": pattern }),
            })
            .collect();
        let canonical = canonical(&serde_json::json!({
            "stage": self.stage, "version": self.version, "params": self.params, "inputs": self.inputs,
            "outputs": outputs,
        }));
        sstg_core::ids::sha256_hex(canonical.as_bytes())[..32].to_owned()
    }
}

/// JSON text with object keys sorted at every level, whatever the map type serde_json was built with.
pub fn canonical(v: &Value) -> String {
    fn sort(v: &Value) -> Value {
        match v {
            Value::Object(m) => {
                let sorted: BTreeMap<&String, Value> = m.iter().map(|(k, v)| (k, sort(v))).collect();
                Value::Object(sorted.into_iter().map(|(k, v)| (k.clone(), v)).collect())
            }
            Value::Array(a) => Value::Array(a.iter().map(sort).collect()),
            other => other.clone(),
        }
    }
    sort(v).to_string()
}

pub use sstg_core::ids::hex;

/// SHA-256 of a file or of every file under a directory (relative path, length and bytes, in path order;
/// hidden temporary files are skipped).
pub fn digest_path(path: &Path) -> Result<String> {
    let mut files = Vec::new();
    if path.is_dir() {
        collect(path, path, &mut files)?;
    } else if path.is_file() {
        files.push((PathBuf::new(), path.to_path_buf()));
    } else {
        return Err(Error::Corrupt { path: path.to_path_buf(), problem: "expected a file or a directory".into() });
    }
    files.sort();
    let mut h = sstg_core::ids::Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    for (rel, abs) in files {
        let meta = fs::metadata(&abs).map_err(io("reading", &abs))?;
        h.update(rel.to_string_lossy().as_bytes());
        h.update([0]);
        h.update(meta.len().to_le_bytes());
        stream(&abs, &mut buf, |b| {
            h.update(b);
        })?;
    }
    Ok(h.hex())
}

/// Feeds the bytes of `path` to `take` through `buf`; returns how many there were.
fn stream(path: &Path, buf: &mut [u8], mut take: impl FnMut(&[u8])) -> Result<u64> {
    let mut f = File::open(path).map_err(io("reading", path))?;
    let mut total = 0u64;
    loop {
        let n = f.read(buf).map_err(io("reading", path))?;
        if n == 0 {
            return Ok(total);
        }
        take(&buf[..n]);
        total += n as u64;
    }
}

fn collect(root: &Path, dir: &Path, out: &mut Vec<(PathBuf, PathBuf)>) -> Result<()> {
    for e in fs::read_dir(dir).map_err(io("listing", dir))? {
        let e = e.map_err(io("listing", dir))?;
        let p = e.path();
        if e.file_name().to_string_lossy().starts_with('.') {
            continue;
        }
        if p.is_dir() {
            collect(root, &p, out)?;
        } else {
            let rel = p.strip_prefix(root).unwrap_or(&p).to_path_buf();
            out.push((rel, p));
        }
    }
    Ok(())
}

/// The cache directory.
#[derive(Debug, Clone)]
pub struct Cache {
    root: PathBuf,
}

/// An entry being built: write outputs into [`Building::dir`], then [`Building::commit`].
#[derive(Debug)]
pub struct Building {
    /// The entry being built, beside its final place (`.<key>.staging-<pid>-<n>`).
    staging: sstg_core::fsx::Staging,
    _lock: File,
}

impl Cache {
    /// The cache at `root` (created when first written).
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    /// Its directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The directory of entry `key` of `stage`.
    pub fn entry_dir(&self, stage: &str, key: &str) -> PathBuf {
        self.root.join(stage).join(key)
    }

    /// The manifest of a complete entry, if there is one.
    pub fn lookup(&self, stage: &str, key: &str) -> Result<Option<Manifest>> {
        let path = self.entry_dir(stage, key).join(MANIFEST);
        if !path.is_file() {
            return Ok(None);
        }
        let text = fs::read_to_string(&path).map_err(io("reading", &path))?;
        let m: Manifest = serde_json::from_str(&text)
            .map_err(|e| Error::Corrupt { path: path.clone(), problem: format!("not a cache manifest: {e}") })?;
        if m.key != key || m.stage != stage {
            return Err(Error::Corrupt {
                path,
                problem: format!("manifest is for {} {}, not {stage} {key}", m.stage, m.key),
            });
        }
        let dir = self.entry_dir(stage, key);
        if let Some(problem) = damage(&dir, &m)? {
            // Never serve it: set it aside (a rename, so a reader holding it open is not disturbed) and rebuild.
            eprintln!(
                "warning: cache entry {} is damaged ({problem}); it is removed and the stage runs again",
                dir.display()
            );
            sstg_core::fsx::discard_dir(&dir).map_err(io("removing", &dir))?;
            return Ok(None);
        }
        Ok(Some(m))
    }

    /// Removes entry `key` of `stage` (set aside by a rename first, so a reader holding it open is not
    /// disturbed), so the stage runs again.
    pub fn discard(&self, stage: &str, key: &str) -> Result<()> {
        let dir = self.entry_dir(stage, key);
        sstg_core::fsx::discard_dir(&dir).map_err(io("removing", &dir))
    }

    /// Takes the build lock of `key` (waiting for another process that holds it). Returns `Ok(None)` when the
    /// entry appeared meanwhile.
    pub fn begin(&self, stage: &str, key: &str) -> Result<Option<Building>> {
        let locks = self.root.join(".locks");
        fs::create_dir_all(&locks).map_err(io("creating", &locks))?;
        let lock_path = locks.join(format!("{stage}-{key}.lock"));
        let lock = File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&lock_path)
            .map_err(io("opening lock", &lock_path))?;
        lock.lock().map_err(io("locking", &lock_path))?;
        if self.lookup(stage, key)?.is_some() {
            return Ok(None);
        }
        // A run killed while building this key left its staging directory; `beside` removes it (we hold the lock,
        // so nobody is writing it).
        let final_dir = self.entry_dir(stage, key);
        let staging = sstg_core::fsx::Staging::beside(&final_dir).map_err(io("creating", &final_dir))?;
        Ok(Some(Building { staging, _lock: lock }))
    }
}

impl Building {
    /// The directory the stage writes into.
    pub fn dir(&self) -> &Path {
        self.staging.path()
    }

    /// Records every file's size and CRC-32 in the manifest, writes it and renames the entry into place.
    pub fn commit(self, mut manifest: Manifest) -> Result<Manifest> {
        manifest.files = file_checks(self.dir())?;
        let text = serde_json::to_string_pretty(&manifest).map_err(|e| Error::Spec(e.to_string()))?;
        let path = self.dir().join(MANIFEST);
        sstg_core::fsx::write_atomic(&path, format!("{text}\n").as_bytes()).map_err(io("writing", &path))?;
        let dest = self.staging.dest().to_path_buf();
        self.staging.commit_new().map_err(io("renaming into place", &dest))?;
        Ok(manifest)
    }

    /// Removes the entry being built (a failed stage).
    pub fn abandon(self) {
        drop(self.staging);
    }
}

/// Writes `bytes` to `path` through a temporary file and a rename (`sstg_stages::write_atomic`).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    sstg_core::fsx::write_atomic(path, bytes).map_err(io("writing", path))
}

/// Copies every file under `from` to the same place under `to`.
///
/// Run directories never hard-link the cache's own files: a file changed in a run (by `sstg sql --writable`, a
/// notebook, an editor) must not change what the cache serves, and file modes cannot prevent it (root ignores
/// them). Tables are linked to an entry's shared run copy instead (`run::Parts`); what is copied here (the
/// world, the rendered tables and figures) is a few megabytes. `std::fs::copy` uses `copy_file_range`, which
/// file systems with reflinks (btrfs, XFS, APFS through clonefile) turn into a copy-on-write clone.
pub fn copy_tree(from: &Path, to: &Path) -> Result<()> {
    sstg_core::fsx::copy_tree(from, to).map(|_| ()).map_err(io("copying", from))
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically
mod tests {
    use super::*;
    use sstg_stage_api::Port;

    #[test]
    fn keys_ignore_map_order_and_change_with_any_part() {
        let p1 = serde_json::json!({"a": 1, "b": [1, 2]});
        let p2: Value = serde_json::from_str(r#"{"b": [1, 2], "a": 1}"#).unwrap();
        let inputs = BTreeMap::from([("candidates".to_owned(), "abc".to_owned())]);
        let outputs = [Port::Table { name: "clusters", schema_version: 1 }];
        let k = |stage, version, params| KeyInputs { stage, version, params, inputs: &inputs, outputs: &outputs }.key();
        assert_eq!(k("fuse", 1, &p1), k("fuse", 1, &p2));
        assert_ne!(k("fuse", 1, &p1), k("fuse", 2, &p1));
        assert_ne!(k("fuse", 1, &p1), k("ground", 1, &p1));
        let other = BTreeMap::from([("candidates".to_owned(), "abd".to_owned())]);
        let key = |inputs, outputs| KeyInputs { stage: "fuse", version: 1, params: &p1, inputs, outputs }.key();
        assert_ne!(k("fuse", 1, &p1), key(&other, &outputs));
        let newer = [Port::Table { name: "clusters", schema_version: 2 }];
        assert_ne!(k("fuse", 1, &p1), key(&inputs, &newer), "a table's schema version is in the key");
        let more = [outputs[0], Port::Path("geodesics")];
        assert_ne!(k("fuse", 1, &p1), key(&inputs, &more), "so is every declared output");
    }

    /// A fuse manifest with nothing in it but its key (commit fills in the files).
    fn empty_manifest(key: &str) -> Manifest {
        Manifest {
            stage: "fuse".into(),
            version: 1,
            key: key.into(),
            params: Value::Null,
            inputs: BTreeMap::new(),
            outputs: BTreeMap::new(),
            report: BTreeMap::new(),
            seconds: 0.0,
            peak_rss_bytes: None,
            files: BTreeMap::new(),
        }
    }

    /// Files are committed with their times, and a same-size rewrite (its time changed) is still found by its
    /// CRC.
    #[test]
    fn a_same_size_rewrite_is_found_and_an_untouched_entry_is_not_read() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::new(dir.path());
        let b = cache.begin("fuse", "k2").unwrap().unwrap();
        fs::create_dir_all(b.dir().join("clusters")).unwrap();
        fs::write(b.dir().join("clusters").join("part-0.parquet"), b"abcdef").unwrap();
        let m = b.commit(empty_manifest("k2")).unwrap();
        assert!(m.files.values().all(|f| f.mtime_ns.is_some()), "{:?}", m.files);
        let file = cache.entry_dir("fuse", "k2").join("clusters").join("part-0.parquet");
        assert_eq!(cache.lookup("fuse", "k2").unwrap(), Some(m));
        std::thread::sleep(std::time::Duration::from_millis(20));
        fs::write(&file, b"abcdeF").unwrap();
        assert!(cache.lookup("fuse", "k2").unwrap().is_none(), "a same-size rewrite is damage");
    }

    #[test]
    fn an_entry_exists_whole_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::new(dir.path());
        let b = cache.begin("fuse", "k1").unwrap().unwrap();
        fs::write(b.dir().join("x"), "half").unwrap();
        assert!(cache.lookup("fuse", "k1").unwrap().is_none(), "a building entry is not trusted");
        drop(b); // failed: the guard removes what it wrote, and the lock is released
        assert_eq!(fs::read_dir(dir.path().join("fuse")).unwrap().count(), 0, "a failed build leaves nothing");
        // A process killed while building leaves its staging directory (no guard ran); the next build removes it.
        let killed = dir.path().join("fuse").join(".k1.staging-4000000000-0");
        fs::create_dir_all(killed.join("clusters")).unwrap();
        let b = cache.begin("fuse", "k1").unwrap().unwrap();
        assert!(!killed.exists(), "a dead process's staging directory was removed");
        let leftovers = fs::read_dir(dir.path().join("fuse")).unwrap().count();
        assert_eq!(leftovers, 1, "only this build's staging directory");
        let m = b.commit(empty_manifest("k1")).unwrap();
        assert_eq!(cache.lookup("fuse", "k1").unwrap(), Some(m));
        assert!(cache.begin("fuse", "k1").unwrap().is_none(), "a complete entry is not rebuilt");
    }

    #[test]
    fn digests_cover_names_and_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a");
        fs::create_dir_all(a.join("s")).unwrap();
        fs::write(a.join("s/x"), "1").unwrap();
        let d1 = digest_path(&a).unwrap();
        fs::write(a.join(".hidden"), "ignored").unwrap();
        assert_eq!(digest_path(&a).unwrap(), d1);
        fs::write(a.join("s/x"), "2").unwrap();
        assert_ne!(digest_path(&a).unwrap(), d1);
    }
}
