//! Writing files and directories so that a reader never sees half of one: every file and directory `sstg`
//! writes goes through here (clippy's `disallowed-methods` refuses `std::fs::write`, `std::fs::rename` and
//! `File::create` elsewhere; see `clippy.toml`).
//!
//! - [`write_atomic`] and [`write_atomic_with`]: a file is written to a temporary name beside it
//!   (`.<name>.partial-<pid>-<n>`, unique per process and call, so two writers of one path never share a
//!   temporary file), flushed, then renamed over the destination (no fsync: a killed process never leaves
//!   half a file; power loss is not guarded against).
//! - [`replace_dir`]: a directory built elsewhere (a `.partial` sibling) replaces the destination; the old one
//!   is moved aside first, so the destination is always the old or the new, never a mix.
//! - [`Staging`]: a directory built beside its destination and swapped into place whole (files inside it are
//!   created with [`Staging::file`]); dropped unfinished, it leaves nothing. [`discard_dir`] removes a directory.
//! - [`copy_tree`] and [`link_tree`]: every file under a directory copied (or hard-linked, where the file
//!   system allows) to the same place under another.
//! - [`read_tree`]: the other way, every file under a directory with its bytes, to compare two outputs byte for
//!   byte (the determinism tests).

#![allow(clippy::disallowed_methods)]

use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A filesystem operation that failed: what was being done, on which path, and why. Every crate's error holds it
/// as its `Io` variant (`Io(#[from] FileError)`), so one `?` after [`io`] names the action and the path anywhere.
#[derive(Debug)]
pub struct FileError {
    /// What was being done (`reading`, `creating`, …).
    pub action: &'static str,
    /// The path.
    pub path: PathBuf,
    /// The underlying error.
    pub source: io::Error,
}

impl std::fmt::Display for FileError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {}: {}", self.action, self.path.display(), self.source)
    }
}

impl std::error::Error for FileError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.source)
    }
}

/// A closure for `map_err` that names the action and the path: `fs::read(p).map_err(io("reading", p))?`.
pub fn io(action: &'static str, path: &Path) -> impl FnOnce(io::Error) -> FileError {
    let path = path.to_path_buf();
    move |source| FileError { action, path, source }
}

/// A temporary name beside `path`, unique to this process and call.
pub fn partial_beside(path: &Path) -> PathBuf {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("file");
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.partial-{}-{n}", std::process::id()))
}

/// Writes `bytes` to `path` atomically.
///
/// # Errors
/// The I/O error; the temporary file is removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Writes `path` atomically with `fill`, which writes into a buffered temporary file.
///
/// # Errors
/// The I/O error of `fill`, the flush or the rename; the temporary file is removed.
pub fn write_atomic_with(path: &Path, fill: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>) -> io::Result<()> {
    let tmp = partial_beside(path);
    let result = (|| {
        let mut w = BufWriter::new(File::create(&tmp)?);
        fill(&mut w)?;
        // Flushed, not fsynced: atomic against a killed process (what the tests exercise), not against power
        // loss, which would cost an fsync per file on caches of thousands of small files.
        w.flush()?;
        drop(w);
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Copies file `from` to `to` atomically: into a temporary file beside `to`, handed to `finish` (to set its time
/// or its permissions), then renamed into place.
///
/// # Errors
/// The I/O error of the copy, `finish` or the rename; the temporary file is removed.
pub fn copy_atomic(from: &Path, to: &Path, finish: impl FnOnce(&Path) -> io::Result<()>) -> io::Result<()> {
    let tmp = partial_beside(to);
    let result = (|| {
        fs::copy(from, &tmp)?;
        finish(&tmp)?;
        fs::rename(&tmp, to)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Replaces directory `dest` with `built` (a directory on the same file system, normally a hidden sibling).
/// An existing `dest` is moved aside to `.<name>.old-<pid>-<n>` first and removed after.
///
/// # Errors
/// The I/O error; `dest` is then either the old directory or the new one.
pub fn replace_dir(built: &Path, dest: &Path) -> io::Result<()> {
    if !dest.exists() {
        return fs::rename(built, dest);
    }
    let name = dest.file_name().and_then(|n| n.to_str()).unwrap_or("dir");
    let old =
        dest.with_file_name(format!(".{name}.old-{}-{}", std::process::id(), COUNTER.fetch_add(1, Ordering::Relaxed)));
    fs::rename(dest, &old)?;
    fs::rename(built, dest)?;
    fs::remove_dir_all(&old)
}

/// A directory built beside its destination and swapped into place whole, so a reader sees the old directory
/// or the new one, never half of one, and a failure leaves nothing behind.
///
/// [`Staging::beside`] creates `.<name>.staging-<pid>-<n>` next to the destination (unique to the process and the
/// call, so two writers never share one) and first removes what processes no longer running left there: their
/// staging directories and the old copies [`replace_dir`] moves aside (`.<name>.old-<pid>-<n>`), as a SIGKILL
/// leaves them. Files are written inside with [`Staging::file`]; [`Staging::commit`] replaces the destination
/// ([`replace_dir`]), [`Staging::commit_new`] renames into a destination that must not exist yet (a cache entry
/// committed under its key). Dropped uncommitted, it removes the staging directory and what was written into it.
#[derive(Debug)]
#[must_use = "commit() it, or it is removed when dropped"]
pub struct Staging {
    dir: PathBuf,
    dest: PathBuf,
    done: bool,
}

impl Staging {
    /// A new, empty staging directory beside `dest` (whose parent is created if needed).
    ///
    /// # Errors
    /// When the directory cannot be created.
    pub fn beside(dest: &Path) -> io::Result<Self> {
        let name = dest.file_name().and_then(|n| n.to_str()).unwrap_or("dir");
        let parent = dest.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        fs::create_dir_all(parent)?;
        remove_leftovers(parent, name);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = parent.join(format!(".{name}.staging-{}-{n}", std::process::id()));
        fs::create_dir_all(&dir)?;
        Ok(Self { dir, dest: dest.to_path_buf(), done: false })
    }

    /// The staging directory.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Where it goes.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Creates file `path` for writing, `path` inside the staging directory (its parents are created).
    ///
    /// # Errors
    /// [`io::ErrorKind::InvalidInput`] for a path outside the staging directory; else the I/O error.
    pub fn file(&self, path: &Path) -> io::Result<File> {
        if !path.starts_with(&self.dir) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("{} is not inside the staging directory {}", path.display(), self.dir.display()),
            ));
        }
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent)?;
        }
        File::create(path)
    }

    /// Replaces the destination with the staging directory ([`replace_dir`]).
    ///
    /// # Errors
    /// The I/O error; the destination is then the old directory or the new one, and the staging directory is
    /// removed.
    pub fn commit(mut self) -> io::Result<()> {
        self.done = true;
        let result = replace_dir(&self.dir, &self.dest);
        if result.is_err() {
            let _ = fs::remove_dir_all(&self.dir);
        }
        result
    }

    /// Renames the staging directory to the destination, which must not exist (another writer's complete copy
    /// of the same content is kept, and this one removed).
    ///
    /// # Errors
    /// [`io::ErrorKind::AlreadyExists`] when the destination exists; else the I/O error. Either way the staging
    /// directory is removed.
    pub fn commit_new(mut self) -> io::Result<()> {
        self.done = true;
        let result = if self.dest.exists() {
            Err(io::Error::new(io::ErrorKind::AlreadyExists, format!("{} exists", self.dest.display())))
        } else {
            fs::rename(&self.dir, &self.dest)
        };
        if result.is_err() {
            let _ = fs::remove_dir_all(&self.dir);
        }
        result
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.done {
            let _ = fs::remove_dir_all(&self.dir);
        }
    }
}

/// Removes, in `parent`, the staging directories and old copies of `name` that processes no longer running left
/// (a process killed between building and swapping). Where processes cannot be looked up (no `/proc`), nothing.
fn remove_leftovers(parent: &Path, name: &str) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Ok(entries) = fs::read_dir(parent) else { return };
    let own = std::process::id();
    for e in entries.flatten() {
        let file = e.file_name();
        let Some(file) = file.to_str() else { continue };
        let Some(rest) = [".staging-", ".old-"].iter().find_map(|kind| file.strip_prefix(&format!(".{name}{kind}")))
        else {
            continue;
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else { continue };
        if pid != own && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = fs::remove_dir_all(e.path());
        }
    }
}

/// Removes directory `path` and everything in it, renaming it aside first (`.<name>.old-<pid>-<n>`) so a reader
/// never sees half of it; a directory that does not exist is no error.
///
/// # Errors
/// The I/O error of the rename or the removal.
pub fn discard_dir(path: &Path) -> io::Result<()> {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("dir");
    let aside =
        path.with_file_name(format!(".{name}.old-{}-{}", std::process::id(), COUNTER.fetch_add(1, Ordering::Relaxed)));
    match fs::rename(path, &aside) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
        Ok(()) => fs::remove_dir_all(&aside),
    }
}

/// A command's output directory, created if needed. Until [`OutputDir::keep`] is called, dropping it (a
/// command that failed) removes the directories this call created, with whatever was written into them, so a
/// failure leaves no empty or half-filled directory behind. A directory that already existed is never removed.
#[derive(Debug)]
#[must_use = "call keep() once the command has succeeded"]
pub struct OutputDir {
    created: Option<PathBuf>,
    kept: bool,
}

impl OutputDir {
    /// Creates `path` and any missing parents.
    pub fn create(path: &Path) -> io::Result<Self> {
        let mut top = None;
        let mut p = path;
        while !p.as_os_str().is_empty() && !p.exists() {
            top = Some(p.to_path_buf());
            match p.parent() {
                Some(parent) => p = parent,
                None => break,
            }
        }
        fs::create_dir_all(path)?;
        Ok(Self { created: top, kept: false })
    }

    /// The command succeeded: keep what it wrote.
    pub fn keep(mut self) {
        self.kept = true;
    }
}

impl Drop for OutputDir {
    fn drop(&mut self) {
        if !self.kept
            && let Some(top) = &self.created
        {
            let _ = fs::remove_dir_all(top);
        }
    }
}

/// Copies every file under `from` to the same place under `to` (`std::fs::copy`, which file systems with
/// reflinks turn into a copy-on-write clone). Returns the files done. Errors name the path.
///
/// # Errors
/// When a directory cannot be created or listed, or a file cannot be copied.
pub fn copy_tree(from: &Path, to: &Path) -> io::Result<usize> {
    tree(from, to, false)
}

/// Hard-links the file or directory tree `from` to `to`, copying where the file system cannot link: for outputs
/// that hold other outputs' files unchanged. Returns the files done. Errors name the path.
///
/// # Errors
/// When a directory cannot be created or listed, or a file can be neither linked nor copied.
pub fn link_tree(from: &Path, to: &Path) -> io::Result<usize> {
    tree(from, to, true)
}

fn tree(from: &Path, to: &Path, link: bool) -> io::Result<usize> {
    let named = |action: &str, path: &Path| {
        let path = path.display().to_string();
        let action = action.to_owned();
        move |e: io::Error| io::Error::new(e.kind(), format!("{action} {path}: {e}"))
    };
    if from.is_file() {
        if let Some(parent) = to.parent() {
            std::fs::create_dir_all(parent).map_err(named("creating", parent))?;
        }
        if !(link && std::fs::hard_link(from, to).is_ok()) {
            std::fs::copy(from, to).map_err(named("copying", from))?;
        }
        return Ok(1);
    }
    std::fs::create_dir_all(to).map_err(named("creating", to))?;
    let mut n = 0;
    for e in std::fs::read_dir(from).map_err(named("listing", from))? {
        let e = e.map_err(named("listing", from))?;
        n += tree(&e.path(), &to.join(e.file_name()), link)?;
    }
    Ok(n)
}

/// Every file under `dir` with its bytes, keyed by its path relative to `dir` (`/`-separated).
///
/// # Errors
/// When a directory cannot be listed or a file cannot be read.
pub fn read_tree(dir: &Path) -> io::Result<std::collections::BTreeMap<String, Vec<u8>>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d)? {
            let p = e?.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap_or(&p).to_string_lossy().replace('\\', "/");
                out.insert(rel, fs::read(&p)?);
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn a_staging_directory_replaces_its_destination_or_leaves_nothing() {
        let root = std::env::temp_dir().join(format!("sstg-staging-{}", std::process::id()));
        let _ = fs::remove_dir_all(&root);
        let dest = root.join("table");
        // Committed: the destination is the new directory, nothing else is left.
        let s = Staging::beside(&dest).unwrap();
        let mut f = s.file(&s.path().join("part/a.txt")).unwrap();
        f.write_all(b"one").unwrap();
        drop(f);
        assert!(s.file(&root.join("elsewhere.txt")).is_err(), "a file outside the staging directory is refused");
        s.commit().unwrap();
        assert_eq!(fs::read(dest.join("part/a.txt")).unwrap(), b"one");
        assert_eq!(names(&root), ["table"]);
        // Dropped uncommitted: the old destination stays, the staging directory goes.
        let s = Staging::beside(&dest).unwrap();
        fs::write(s.path().join("b.txt"), "half").unwrap();
        drop(s);
        assert_eq!(names(&root), ["table"]);
        assert!(dest.join("part/a.txt").exists());
        // commit_new refuses a destination that exists, and removes itself.
        let s = Staging::beside(&dest).unwrap();
        assert_eq!(s.commit_new().unwrap_err().kind(), io::ErrorKind::AlreadyExists);
        assert_eq!(names(&root), ["table"]);
        // What a killed process left (its staging directory, an old copy) goes with the next staging directory;
        // this process's own and other names stay.
        for leftover in [".table.staging-4000000000-3", ".table.old-4000000000-0", ".tablex.staging-4000000000-0"] {
            fs::create_dir_all(root.join(leftover)).unwrap();
        }
        let s = Staging::beside(&dest).unwrap();
        let own = s.path().file_name().unwrap().to_string_lossy().into_owned();
        let mut want = vec![".tablex.staging-4000000000-0".to_owned(), own, "table".to_owned()];
        want.sort();
        assert_eq!(names(&root), want);
        drop(s);
        discard_dir(&dest).unwrap();
        discard_dir(&dest).unwrap(); // gone already: no error
        assert_eq!(names(&root), [".tablex.staging-4000000000-0"]);
        fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let dir = std::env::temp_dir().join(format!("sstg-fsx-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let f = dir.join("a.txt");
        write_atomic(&f, b"old").unwrap();
        let e = write_atomic_with(&f, |w| {
            w.write_all(b"new, half")?;
            Err(io::Error::other("disk full"))
        });
        assert!(e.is_err());
        assert_eq!(fs::read(&f).unwrap(), b"old");
        let left: Vec<_> = fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left, ["a.txt"], "no temporary file is left");
        write_atomic(&f, b"new").unwrap();
        assert_eq!(fs::read(&f).unwrap(), b"new");
        let built = dir.join(".d.partial");
        fs::create_dir_all(&built).unwrap();
        write_atomic(&built.join("x"), b"1").unwrap();
        let d = dir.join("d");
        replace_dir(&built, &d).unwrap();
        fs::create_dir_all(&built).unwrap();
        write_atomic(&built.join("y"), b"2").unwrap();
        fs::create_dir_all(d.join("figures")).unwrap();
        replace_dir(&built, &d).unwrap();
        assert!(d.join("y").exists() && !d.join("figures").exists() && !d.join("x").exists(), "the new one, whole");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_output_dir_of_a_failed_command_is_removed_and_an_existing_one_kept() {
        let dir = std::env::temp_dir().join(format!("sstg-fsx-out-{}", std::process::id()));
        let out = dir.join("a/b");
        let failed = OutputDir::create(&out).unwrap();
        write_atomic(&out.join("half"), b"1").unwrap();
        drop(failed);
        assert!(!dir.exists(), "every level it created is gone");
        OutputDir::create(&out).unwrap().keep();
        write_atomic(&out.join("mine"), b"1").unwrap();
        drop(OutputDir::create(&out).unwrap());
        assert!(out.join("mine").exists(), "a directory that existed is left alone");
        fs::remove_dir_all(&dir).unwrap();
    }
}
