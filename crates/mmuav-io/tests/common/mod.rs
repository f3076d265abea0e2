//! Shared helpers of the bad-input tests: writing a file, checking that an error names it.
#![allow(dead_code)]

use std::fs;
use std::path::{Path, PathBuf};

use mmuav_io::IoError;

/// Writes `bytes` to `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    fs::write(&p, bytes).unwrap();
    p
}

/// `err` names `path` and says `needle` (case-insensitive).
pub fn assert_names(err: &IoError, path: &Path, needle: &str) {
    let msg = err.to_string();
    assert!(
        msg.contains(&path.display().to_string()),
        "{msg:?} does not name {}",
        path.display()
    );
    assert!(
        msg.to_lowercase().contains(needle),
        "{msg:?} does not say {needle:?}"
    );
}

/// A `mkfifo` FIFO at `path`, or `None` (with a note) where the tool is missing.
pub fn mkfifo(path: &Path) -> Option<()> {
    match std::process::Command::new("mkfifo").arg(path).status() {
        Ok(s) if s.success() => Some(()),
        other => {
            eprintln!("note: mkfifo unavailable ({other:?}); skipping the FIFO check");
            None
        }
    }
}
