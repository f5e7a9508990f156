//! What the CLI tests share: run the binary, read what it said.
#![allow(dead_code)] // each test file uses some of these

pub mod server;

use std::path::Path;
use std::process::{Command, Output};

/// Runs `sstg ARGS`.
pub fn sstg(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sstg")).args(args).output().unwrap()
}

/// Standard output and error, as one text.
pub fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// A path as an argument.
pub fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// Copies the directory tree `from` to `to`.
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap().path();
        let dest = to.join(e.file_name().unwrap());
        if e.is_dir() { copy_dir(&e, &dest) } else { std::fs::copy(&e, &dest).map(|_| ()).unwrap() }
    }
}
