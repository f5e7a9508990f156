//! What the CLI tests share: run the binary, read what it said.
#![allow(dead_code)] // each test file uses some of these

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
