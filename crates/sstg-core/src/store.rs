//! The side caches kept beside the stage cache: values a stage computed that a later run may ask for again under
//! the same content (built navmeshes, goal distances, bootstrap intervals, the paper tables' query results,
//! detector, verifier and simulated answers). One store each, all laid out and keyed the same way:
//!
//! * a **content key**: the SHA-256 of the store's version salt and the parts the caller names, each part
//!   length-prefixed, so no two lists of parts share a key;
//! * **shards**: `DIR/<hh>/<the other 62 hex digits>.<ext>`, so no directory holds more than a 256th of the
//!   entries;
//! * a **version salt** in every key: bump it when the same content could give another value, and the old
//!   entries are simply never read again;
//! * **atomic writes** ([`crate::fsx::write_atomic`]): a reader sees a whole value or none.
//!
//! A value that does not read back (damaged, or written by another version) is the caller's to refuse; it is
//! then computed again and overwritten.

use std::io;
use std::path::{Path, PathBuf};

use crate::ids::Sha256;

/// The key of the content named by `parts` under `salt` (64 hex digits), for a caller that names a value before
/// it knows which store keeps it.
pub fn key<P: AsRef<[u8]>>(salt: &str, parts: &[P]) -> String {
    let mut h = Sha256::new();
    for part in std::iter::once(salt.as_bytes()).chain(parts.iter().map(AsRef::as_ref)) {
        h.update((part.len() as u64).to_le_bytes());
        h.update(part);
    }
    h.hex()
}

/// One side cache: a directory, the salt of its keys and the extension of its files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Store {
    dir: PathBuf,
    salt: String,
    ext: &'static str,
}

impl Store {
    /// The store `name` under `root` (`root/name`), its keys salted with `salt`, its files ending in `.ext`.
    pub fn new(root: &Path, name: &str, salt: impl Into<String>, ext: &'static str) -> Self {
        Self::at(&root.join(name), salt, ext)
    }

    /// A store in `dir` itself.
    pub fn at(dir: &Path, salt: impl Into<String>, ext: &'static str) -> Self {
        Self { dir: dir.to_path_buf(), salt: salt.into(), ext }
    }

    /// Its directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The key of the content named by `parts` (64 hex digits): [`key`] with this store's salt.
    pub fn key<P: AsRef<[u8]>>(&self, parts: &[P]) -> String {
        key(&self.salt, parts)
    }

    /// Where the value of `key` is kept: `DIR/<hh>/<rest>.<ext>`.
    pub fn path(&self, key: &str) -> PathBuf {
        let (shard, rest) = key.split_at(key.len().min(2));
        self.dir.join(shard).join(format!("{rest}.{}", self.ext))
    }

    /// The bytes kept under `key`, if any.
    pub fn get(&self, key: &str) -> Option<Vec<u8>> {
        std::fs::read(self.path(key)).ok()
    }

    /// Keeps `bytes` under `key` (atomically, creating its shard); returns the file written.
    ///
    /// # Errors
    /// When the shard cannot be created or the file written.
    pub fn put(&self, key: &str, bytes: &[u8]) -> io::Result<PathBuf> {
        let path = self.path(key);
        if let Some(shard) = path.parent() {
            std::fs::create_dir_all(shard)?;
        }
        crate::fsx::write_atomic(&path, bytes)?;
        Ok(path)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn keys_are_salted_and_length_prefixed_and_files_sharded() {
        let root = std::env::temp_dir().join(format!("sstg-store-{}", std::process::id()));
        let a = Store::new(&root, "answers", "v1", "json");
        let b = Store::new(&root, "answers", "v2", "json");
        assert_ne!(a.key(&["x"]), b.key(&["x"]), "another salt, another key");
        assert_ne!(a.key(&["ab", "c"]), a.key(&["a", "bc"]), "parts do not run into each other");
        assert_eq!(a.key(&["ab", "c"]), a.key(&[b"ab".as_slice(), b"c"]));
        let key = a.key(&["x"]);
        assert_eq!(key.len(), 64);
        let path = a.path(&key);
        assert_eq!(path, root.join("answers").join(&key[..2]).join(format!("{}.json", &key[2..])));
        assert_eq!(a.get(&key), None);
        assert_eq!(a.put(&key, b"1").unwrap(), path);
        assert_eq!(a.get(&key).as_deref(), Some(b"1".as_slice()));
        a.put(&key, b"22").unwrap();
        assert_eq!(a.get(&key).as_deref(), Some(b"22".as_slice()), "replaced whole");
        let left: Vec<_> = std::fs::read_dir(path.parent().unwrap()).unwrap().collect();
        assert_eq!(left.len(), 1, "no temporary file is left beside it");
        std::fs::remove_dir_all(&root).unwrap();
    }
}
