//! Atomic file writes, the one implementation every crate uses: the content goes to a
//! temporary sibling of the target (same folder, so the rename is atomic), is flushed, and the
//! sibling is renamed over the target. A reader never sees half a file, and a process killed
//! at any point leaves the old target intact; a failure removes the sibling. Parent folders
//! are created. There is no `fsync`: the simulator writes thousands of small frames, and
//! surviving a power cut is not this helper's promise.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A temporary sibling of `path`, unique within this process (threads included).
fn temp_sibling(path: &Path) -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".to_string());
    path.with_file_name(format!(".{name}.tmp-{}-{n}", std::process::id()))
}

/// Replaces the file at `path` with what `fill` writes to the temporary path it is given
/// (for writers that want a path, such as a safetensors saver). `io_error` turns the helper's
/// own I/O failures (folder creation, rename) into the caller's error type.
pub fn replace_with<E>(
    path: &Path,
    fill: impl FnOnce(&Path) -> Result<(), E>,
    io_error: impl Fn(io::Error) -> E,
) -> Result<(), E> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        fs::create_dir_all(parent).map_err(&io_error)?;
    }
    let tmp = temp_sibling(path);
    let result = fill(&tmp).and_then(|()| fs::rename(&tmp, path).map_err(&io_error));
    if result.is_err() {
        // Best effort: the temporary file is useless now (it may not even exist).
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Replaces the file at `path` with what `fill` writes through a buffered writer, flushed
/// before the rename.
pub fn write_with<F>(path: &Path, fill: F) -> io::Result<()>
where
    F: FnOnce(&mut BufWriter<fs::File>) -> io::Result<()>,
{
    replace_with(
        path,
        |tmp| {
            let file = fs::File::create(tmp)?;
            let mut w = BufWriter::with_capacity(1 << 16, file);
            fill(&mut w)?;
            w.flush()
        },
        |e| e,
    )
}

/// Replaces the file at `path` with `bytes`.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_with(path, |w| w.write_all(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn replaces_the_whole_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub/out.txt");
        write_bytes(&p, b"first version, long").unwrap();
        write_bytes(&p, b"second").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"second");
        assert_eq!(names(&dir.path().join("sub")), vec!["out.txt".to_string()]);
    }

    #[test]
    fn a_failed_fill_keeps_the_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        write_bytes(&p, b"old").unwrap();
        // The writer fails half-way.
        let err = write_with(&p, |w| {
            w.write_all(b"partial")?;
            Err(io::Error::other("boom"))
        })
        .unwrap_err();
        assert_eq!(err.to_string(), "boom");
        assert_eq!(fs::read(&p).unwrap(), b"old");
        assert_eq!(names(dir.path()), vec!["out.txt".to_string()]);
        // A path-taking writer that fails after writing its temporary file.
        let r: Result<(), String> = replace_with(
            &p,
            |tmp| {
                fs::write(tmp, b"new").map_err(|e| e.to_string())?;
                Err("saver failed".to_string())
            },
            |e| e.to_string(),
        );
        assert_eq!(r, Err("saver failed".to_string()));
        assert_eq!(fs::read(&p).unwrap(), b"old");
        assert_eq!(names(dir.path()), vec!["out.txt".to_string()]);
    }

    #[test]
    fn a_folder_in_the_way_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("taken");
        fs::create_dir(&p).unwrap();
        assert!(write_bytes(&p, b"x").is_err());
        assert!(p.is_dir());
        assert_eq!(names(dir.path()), vec!["taken".to_string()]);
    }
}
