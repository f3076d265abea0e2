//! Atomic file writes, the one implementation every crate uses: the content goes to a
//! temporary sibling of the target (same folder, so the rename is atomic), is flushed, and the
//! sibling is renamed over the target. A reader never sees half a file, and a process killed
//! at any point leaves the old target intact; a failure removes the sibling. Parent folders
//! are created. There is no `fsync`: the simulator writes thousands of small frames, and
//! surviving a power cut is not this helper's promise.
//!
//! The temporary sibling of `DIR/NAME` is `DIR/.NAME.mmuav-tmp-PID-N` ([`TEMP_MARK`]). What
//! becomes of one when the process stops before the rename:
//! - an error: the writer removes it;
//! - an interrupt (Ctrl-C): the program's signal handler calls [`abandon_in_flight`], which
//!   removes every temporary file being written and refuses new ones, then exits;
//! - a kill (SIGKILL, a crash): it stays; the next run calls [`sweep_stale`] on its output
//!   folder, which removes those of processes that no longer run.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};

/// What every temporary file's name holds, between the target's name and the writer's
/// process id.
pub const TEMP_MARK: &str = ".mmuav-tmp-";

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// The temporary files being written, and whether writing has been abandoned (an interrupt).
struct InFlight {
    paths: Vec<PathBuf>,
    abandoned: bool,
}

static IN_FLIGHT: Mutex<InFlight> = Mutex::new(InFlight {
    paths: Vec::new(),
    abandoned: false,
});

fn in_flight() -> MutexGuard<'static, InFlight> {
    // The registry holds plain paths: a panic elsewhere cannot leave it inconsistent.
    IN_FLIGHT.lock().unwrap_or_else(|p| p.into_inner())
}

/// A temporary sibling of `path`, unique within this process (threads included).
fn temp_sibling(path: &Path) -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".to_string());
    path.with_file_name(format!(".{name}{TEMP_MARK}{}-{n}", std::process::id()))
}

/// Registers `tmp` and creates it empty, under the registry's lock (so that
/// [`abandon_in_flight`] either sees and removes it, or it is never created). Fails once
/// writing has been abandoned.
fn begin(tmp: &Path) -> io::Result<fs::File> {
    let mut g = in_flight();
    if g.abandoned {
        return Err(io::Error::new(
            io::ErrorKind::Interrupted,
            "interrupted: no more files are written",
        ));
    }
    let file = fs::File::create(tmp)?;
    g.paths.push(tmp.to_path_buf());
    Ok(file)
}

fn end(tmp: &Path) {
    let mut g = in_flight();
    if let Some(i) = g.paths.iter().position(|p| p == tmp) {
        g.paths.swap_remove(i);
    }
}

/// Removes every temporary file this process is writing and makes every later write fail
/// (for a signal handler, before it exits). Returns how many files it removed.
pub fn abandon_in_flight() -> usize {
    let mut g = in_flight();
    g.abandoned = true;
    let paths = std::mem::take(&mut g.paths);
    paths.iter().filter(|p| fs::remove_file(p).is_ok()).count()
}

/// The process id in a temporary file's name (`.NAME.mmuav-tmp-PID-N`), if it is one.
pub fn temp_owner(file_name: &str) -> Option<u32> {
    let rest = &file_name[file_name.rfind(TEMP_MARK)? + TEMP_MARK.len()..];
    let (pid, n) = rest.split_once('-')?;
    if !file_name.starts_with('.') || n.is_empty() || !n.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

/// Whether process `pid` runs (on Linux, `/proc/PID` exists). `None` where this cannot be
/// told (no `/proc`).
fn process_runs(pid: u32) -> Option<bool> {
    let proc = Path::new("/proc");
    proc.join("self")
        .exists()
        .then(|| proc.join(pid.to_string()).exists())
}

/// Removes the temporary files that processes no longer running left in `dir` and its
/// subfolders (down to `depth` levels below it; links are not followed): the leftovers of a
/// killed run. Returns the files removed. A missing `dir` has none. Where it cannot be told
/// whether a process runs (no `/proc`), nothing is removed.
pub fn sweep_stale(dir: &Path, depth: usize) -> io::Result<Vec<PathBuf>> {
    let mut removed = Vec::new();
    sweep(dir, depth, &mut removed)?;
    removed.sort();
    Ok(removed)
}

fn sweep(dir: &Path, depth: usize, removed: &mut Vec<PathBuf>) -> io::Result<()> {
    let entries = match fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(()),
        Err(e) if e.kind() == io::ErrorKind::NotADirectory => return Ok(()),
        Err(e) => return Err(e),
    };
    let me = std::process::id();
    for entry in entries {
        let entry = entry?;
        let kind = entry.file_type()?;
        let path = entry.path();
        if kind.is_dir() {
            if depth > 0 {
                sweep(&path, depth - 1, removed)?;
            }
            continue;
        }
        if !kind.is_file() {
            continue;
        }
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(temp_owner) else {
            continue;
        };
        if pid != me && process_runs(pid) == Some(false) {
            match fs::remove_file(&path) {
                Ok(()) => removed.push(path),
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(e) => return Err(e),
            }
        }
    }
    Ok(())
}

/// Replaces the file at `path` with what `fill` writes to the temporary path it is given
/// (for writers that want a path, such as a safetensors saver). `io_error` turns the helper's
/// own I/O failures (folder creation, rename) into the caller's error type.
pub fn replace_with<E>(
    path: &Path,
    fill: impl FnOnce(&Path) -> Result<(), E>,
    io_error: impl Fn(io::Error) -> E,
) -> Result<(), E> {
    with_temp(path, |tmp, _| fill(tmp), io_error)
}

/// The one path underneath: the temporary file is created (and registered) first, handed to
/// `fill` both as a path and as an open file, and renamed over `path` when `fill` succeeds.
fn with_temp<E>(
    path: &Path,
    fill: impl FnOnce(&Path, fs::File) -> Result<(), E>,
    io_error: impl Fn(io::Error) -> E,
) -> Result<(), E> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        fs::create_dir_all(parent).map_err(&io_error)?;
    }
    let tmp = temp_sibling(path);
    let file = begin(&tmp).map_err(&io_error)?;
    let result = fill(&tmp, file).and_then(|()| fs::rename(&tmp, path).map_err(&io_error));
    if result.is_err() {
        // Best effort: the temporary file is useless now (it may not even exist).
        let _ = fs::remove_file(&tmp);
    }
    end(&tmp);
    result
}

/// Replaces the file at `path` with what `fill` writes through a buffered writer, flushed
/// before the rename.
pub fn write_with<F>(path: &Path, fill: F) -> io::Result<()>
where
    F: FnOnce(&mut BufWriter<fs::File>) -> io::Result<()>,
{
    with_temp(
        path,
        |_, file| {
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

    /// A writer that fails like a full disk after `left` bytes.
    struct FullAfter<W> {
        inner: W,
        left: usize,
    }

    impl<W: Write> Write for FullAfter<W> {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if self.left == 0 {
                return Err(io::Error::new(io::ErrorKind::StorageFull, "no space left"));
            }
            let n = buf.len().min(self.left);
            self.left -= n;
            self.inner.write(&buf[..n])
        }
        fn flush(&mut self) -> io::Result<()> {
            self.inner.flush()
        }
    }

    #[test]
    fn a_full_disk_half_way_keeps_the_old_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.csv");
        write_bytes(&p, b"old content").unwrap();
        let big = vec![b'x'; 200_000];
        for after in [0, 1, 65_536, 150_000] {
            let err = write_with(&p, |w| {
                FullAfter {
                    inner: w,
                    left: after,
                }
                .write_all(&big)
            })
            .unwrap_err();
            assert_eq!(err.kind(), io::ErrorKind::StorageFull, "after {after}");
            assert_eq!(fs::read(&p).unwrap(), b"old content", "after {after}");
            assert_eq!(names(dir.path()), vec!["out.csv".to_string()]);
        }
    }

    #[test]
    fn temporary_names_carry_their_writer() {
        let t = temp_sibling(Path::new("/x/out.csv"));
        let name = t.file_name().unwrap().to_str().unwrap();
        assert!(name.starts_with(".out.csv.mmuav-tmp-"), "{name}");
        assert_eq!(temp_owner(name), Some(std::process::id()));
        assert_eq!(temp_owner(".a.mmuav-tmp-12-0"), Some(12));
        assert_eq!(temp_owner("a.mmuav-tmp-12-0"), None, "not hidden");
        assert_eq!(temp_owner(".a.mmuav-tmp-12-"), None);
        assert_eq!(temp_owner(".a.mmuav-tmp-x-1"), None);
        assert_eq!(temp_owner(".out.csv"), None);
    }

    #[test]
    fn the_sweep_removes_what_dead_writers_left_and_nothing_else() {
        if !Path::new("/proc/self").exists() {
            eprintln!(
                "skipped: no /proc, so the sweep cannot tell a dead writer (it removes nothing)"
            );
            return;
        }
        // A process that ran and ended: its id names a dead writer.
        let mut child = std::process::Command::new("true").spawn().unwrap();
        child.wait().unwrap();
        let dead = child.id();
        let dir = tempfile::tempdir().unwrap();
        let sub = dir.path().join("a/b");
        fs::create_dir_all(&sub).unwrap();
        let stale = [
            dir.path().join(format!(".out.csv{TEMP_MARK}{dead}-0")),
            sub.join(format!(".f.npy{TEMP_MARK}{dead}-17")),
        ];
        let keep = [
            dir.path().join("out.csv"),
            dir.path()
                .join(format!(".mine{TEMP_MARK}{}-3", std::process::id())),
            dir.path().join(format!(".init{TEMP_MARK}1-0")),
            sub.join("f.npy"),
        ];
        for p in stale.iter().chain(&keep) {
            fs::write(p, b"x").unwrap();
        }
        // Too shallow: the one two levels down stays.
        assert_eq!(sweep_stale(dir.path(), 1).unwrap(), vec![stale[0].clone()]);
        assert!(stale[1].exists());
        assert_eq!(sweep_stale(dir.path(), 2).unwrap(), vec![stale[1].clone()]);
        for p in &keep {
            assert!(p.exists(), "{}", p.display());
        }
        assert_eq!(
            sweep_stale(&dir.path().join("missing"), 3).unwrap(),
            Vec::<PathBuf>::new()
        );
    }
}
