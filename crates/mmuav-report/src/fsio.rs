//! File output of the report: atomic writes through [`mmuav_core::atomic`] (a reader never
//! sees half a file), folders, errors that name the path.

use std::fs;
use std::path::Path;

use crate::ReportError;

/// Writes `bytes` to `path` atomically (temporary sibling + rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    mmuav_core::atomic::write_bytes(path, bytes).map_err(|source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Creates `dir` and its parents.
pub fn create_dir(dir: &Path) -> Result<(), ReportError> {
    fs::create_dir_all(dir).map_err(|source| ReportError::Io {
        path: dir.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_and_replaces() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"two");
        let names: Vec<_> = fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 1, "no temporary file left behind");
    }

    #[test]
    fn names_the_file_it_cannot_write() {
        let dir = tempfile::tempdir().unwrap();
        // Missing folders are created; a file where a folder should be is an error.
        write_atomic(&dir.path().join("new/dir/a.txt"), b"x").unwrap();
        fs::write(dir.path().join("file"), b"").unwrap();
        let p = dir.path().join("file/a.txt");
        let err = write_atomic(&p, b"x").unwrap_err();
        assert!(
            matches!(&err, ReportError::Io { path, .. } if path == &p),
            "{err}"
        );
    }
}
