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
//!
//! A whole folder is replaced the same way ([`replace_dir_with`]): it is built in a temporary
//! sibling folder `DIR/.NAME.mmuav-tmp-PID-N`, then swapped in with two renames (the old
//! folder aside to `DIR/.NAME.mmuav-old-PID-N` ([`ASIDE_MARK`]), the new one in), and the old
//! one removed. [`recover_dir`] repairs what a process that died part-way left.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};

/// What every temporary file's name holds, between the target's name and the writer's
/// process id.
pub const TEMP_MARK: &str = ".mmuav-tmp-";

/// What the name of a folder set aside during a swap holds (`.NAME.mmuav-old-PID-N`).
pub const ASIDE_MARK: &str = ".mmuav-old-";

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes completed by this process, and the count after which every writer stalls (0: never;
/// see [`stall_after_writes`]).
static WRITES: AtomicU64 = AtomicU64::new(0);
static STALL_AFTER: AtomicU64 = AtomicU64::new(0);

/// Fault injection for tests: once `n` files (`n` >= 1) have been written, every thread that
/// completes a write blocks for good, so that a test can stop the process at a known point
/// part-way through its output (the binary sets it from `MMUAV_FAULT_STALL_AFTER_WRITES`).
pub fn stall_after_writes(n: u64) {
    STALL_AFTER.store(n, Ordering::Relaxed);
}

fn written_one() {
    let done = WRITES.fetch_add(1, Ordering::Relaxed) + 1;
    let at = STALL_AFTER.load(Ordering::Relaxed);
    if at > 0 && done >= at {
        loop {
            std::thread::park();
        }
    }
}

/// The temporary files and folders being written, and whether writing has been abandoned
/// (an interrupt).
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
    marked_sibling(path, TEMP_MARK)
}

fn marked_sibling(path: &Path, mark: &str) -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(
        ".{}{mark}{}-{n}",
        name_of(path),
        std::process::id()
    ))
}

fn name_of(path: &Path) -> String {
    path.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".to_string())
}

fn interrupted() -> io::Error {
    io::Error::new(
        io::ErrorKind::Interrupted,
        "interrupted: no more files are written",
    )
}

/// Registers `tmp` and creates it empty, under the registry's lock (so that
/// [`abandon_in_flight`] either sees and removes it, or it is never created). Fails once
/// writing has been abandoned.
fn begin(tmp: &Path) -> io::Result<fs::File> {
    let mut g = in_flight();
    if g.abandoned {
        return Err(interrupted());
    }
    let file = fs::File::create(tmp)?;
    g.paths.push(tmp.to_path_buf());
    Ok(file)
}

fn unregister(g: &mut InFlight, tmp: &Path) {
    if let Some(i) = g.paths.iter().position(|p| p == tmp) {
        g.paths.swap_remove(i);
    }
}

fn end(tmp: &Path) {
    unregister(&mut in_flight(), tmp);
}

/// Removes a file, or a folder with everything in it (links are removed, not followed).
fn remove_any(path: &Path) -> io::Result<()> {
    if fs::symlink_metadata(path)?.is_dir() {
        fs::remove_dir_all(path)
    } else {
        fs::remove_file(path)
    }
}

/// Removes every temporary file and folder this process is writing (and a replaced folder
/// set aside) and makes every later write fail (for a signal handler, before it exits).
/// Returns how many it removed.
pub fn abandon_in_flight() -> usize {
    let mut g = in_flight();
    g.abandoned = true;
    let paths = std::mem::take(&mut g.paths);
    paths.iter().filter(|p| remove_any(p).is_ok()).count()
}

/// The process id in a temporary file's name (`.NAME.mmuav-tmp-PID-N`), if it is one.
pub fn temp_owner(file_name: &str) -> Option<u32> {
    marked_owner(file_name, TEMP_MARK)
}

fn marked_owner(file_name: &str, mark: &str) -> Option<u32> {
    let rest = &file_name[file_name.rfind(mark)? + mark.len()..];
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
    if result.is_ok() {
        written_one();
    }
    result
}

/// An I/O error that names its path and what was being done.
fn named(path: &Path, doing: &str, e: io::Error) -> io::Error {
    io::Error::new(e.kind(), format!("{}: {doing}: {e}", path.display()))
}

/// Replaces the folder `target` whole with what `fill` writes into the fresh, empty folder it
/// is given, a temporary sibling `.NAME.mmuav-tmp-PID-N` (registered like a temporary file:
/// an interrupt removes it). When `fill` succeeds, the swap: `target` (where it exists) is
/// renamed aside to `.NAME.mmuav-old-PID-N`, the new folder renamed to `target`, and the old
/// one removed. When `fill` fails, the new folder is removed and `target` is untouched.
/// `target` may be a link to a folder: the folder it points to is replaced. `io_error` turns
/// the helper's own I/O failures (folder creation, renames) into the caller's error type;
/// they name their path.
///
/// A process that dies part-way leaves:
/// - before the swap: `target` as it was, and the temporary folder;
/// - between the two renames (a window of two system calls): no `target`, the old folder set
///   aside, and the new one whole under its temporary name;
/// - after them: the new `target`, and perhaps what is left of the old folder set aside.
///
/// [`recover_dir`] (each command calls it before it writes there again) turns each of these
/// back into a plain `target`: the old folder is put back where `target` is missing (the
/// previous output, as if the swap had never started), and the rest is removed.
pub fn replace_dir_with<T, E>(
    target: &Path,
    fill: impl FnOnce(&Path) -> Result<T, E>,
    io_error: impl Fn(io::Error) -> E,
) -> Result<T, E> {
    let target = resolve_link(target).map_err(&io_error)?;
    if let Some(parent) = target.parent().filter(|p| !p.as_os_str().is_empty()) {
        fs::create_dir_all(parent)
            .map_err(|e| io_error(named(parent, "creating the folder", e)))?;
    }
    match fs::metadata(&target) {
        Ok(m) if !m.is_dir() => {
            return Err(io_error(io::Error::new(
                io::ErrorKind::AlreadyExists,
                format!("{}: exists and is not a folder", target.display()),
            )))
        }
        _ => {}
    }
    let tmp = temp_sibling(&target);
    {
        let mut g = in_flight();
        if g.abandoned {
            return Err(io_error(interrupted()));
        }
        fs::create_dir(&tmp)
            .map_err(|e| io_error(named(&tmp, "creating the temporary folder", e)))?;
        g.paths.push(tmp.clone());
    }
    let result = fill(&tmp).and_then(|v| swap_in(&tmp, &target).map(|()| v).map_err(&io_error));
    if result.is_err() {
        // Best effort: the new folder is useless now.
        let _ = fs::remove_dir_all(&tmp);
        end(&tmp);
    }
    result
}

/// If `path` is a link, what it points to (so that the folder, not the link, is replaced).
fn resolve_link(path: &Path) -> io::Result<PathBuf> {
    match fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => {
            fs::canonicalize(path).map_err(|e| named(path, "following the link", e))
        }
        _ => Ok(path.to_path_buf()),
    }
}

/// The two renames of [`replace_dir_with`], under the registry's lock (an interrupt waits for
/// them, or they do not start), then the old folder's removal.
fn swap_in(tmp: &Path, target: &Path) -> io::Result<()> {
    let aside = {
        let mut g = in_flight();
        if g.abandoned {
            return Err(interrupted());
        }
        let aside = match fs::symlink_metadata(target) {
            Ok(_) => {
                let aside = marked_sibling(target, ASIDE_MARK);
                fs::rename(target, &aside)
                    .map_err(|e| named(target, "moving the previous folder aside", e))?;
                Some(aside)
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => None,
            Err(e) => return Err(named(target, "reading", e)),
        };
        if let Err(e) = fs::rename(tmp, target) {
            if let Some(a) = &aside {
                // Put the previous folder back; if even that fails, recover_dir will.
                let _ = fs::rename(a, target);
            }
            return Err(named(target, "moving the new folder in", e));
        }
        unregister(&mut g, tmp);
        if let Some(a) = &aside {
            g.paths.push(a.clone());
        }
        aside
    };
    if let Some(a) = aside {
        // Best effort: what a failure leaves, recover_dir removes once this process is gone.
        let _ = fs::remove_dir_all(&a);
        end(&a);
    }
    Ok(())
}

/// What [`recover_dir`] did.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct Recovery {
    /// The folder set aside that was put back as the target (the target was missing).
    pub restored: Option<PathBuf>,
    /// Temporary and set-aside files and folders removed.
    pub removed: Vec<PathBuf>,
}

/// Repairs what processes that no longer run left beside the folder `target` while
/// replacing it ([`replace_dir_with`]) or a file of that name: where `target` is missing and
/// a folder set aside exists, it is put back; every other temporary or set-aside sibling of
/// `target` is removed. Those of running processes are left alone; where it cannot be told
/// whether a process runs (no `/proc`), nothing is done.
pub fn recover_dir(target: &Path) -> io::Result<Recovery> {
    let target = resolve_link(target)?;
    let parent = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let entries = match fs::read_dir(&parent) {
        Ok(e) => e,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Recovery::default()),
        Err(e) => return Err(named(&parent, "listing", e)),
    };
    let prefix = format!(".{}", name_of(&target));
    let me = std::process::id();
    let (mut temps, mut asides) = (Vec::new(), Vec::new());
    for entry in entries {
        let entry = entry.map_err(|e| named(&parent, "listing", e))?;
        let Some(name) = entry.file_name().to_str().map(str::to_string) else {
            continue;
        };
        let Some(rest) = name.strip_prefix(&prefix) else {
            continue;
        };
        let (list, mark) = if rest.starts_with(TEMP_MARK) {
            (&mut temps, TEMP_MARK)
        } else if rest.starts_with(ASIDE_MARK) {
            (&mut asides, ASIDE_MARK)
        } else {
            continue;
        };
        let Some(pid) = marked_owner(rest, mark).filter(|_| {
            // Exactly `.NAME` + mark + `PID-N`: not a sibling whose own name holds a mark.
            rest[mark.len()..]
                .bytes()
                .all(|b| b.is_ascii_digit() || b == b'-')
        }) else {
            continue;
        };
        if pid != me && process_runs(pid) == Some(false) {
            list.push(entry.path());
        }
    }
    asides.sort();
    let mut rec = Recovery::default();
    if fs::symlink_metadata(&target).is_err() {
        if let Some(a) = asides.pop() {
            fs::rename(&a, &target)
                .map_err(|e| named(&a, "putting the previous folder back", e))?;
            rec.restored = Some(a);
        }
    }
    for p in temps.into_iter().chain(asides) {
        match remove_any(&p) {
            Ok(()) => rec.removed.push(p),
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            Err(e) => return Err(named(&p, "removing", e)),
        }
    }
    rec.removed.sort();
    Ok(rec)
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

    /// A process id that names no running process (one that ran and ended).
    fn dead_pid() -> u32 {
        let mut child = std::process::Command::new("true").spawn().unwrap();
        child.wait().unwrap();
        child.id()
    }

    fn tree(dir: &Path) -> Vec<(String, Vec<u8>)> {
        let mut v: Vec<(String, Vec<u8>)> = Vec::new();
        for e in fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if p.is_dir() {
                v.extend(
                    tree(&p)
                        .into_iter()
                        .map(|(n, b)| (format!("{name}/{n}"), b)),
                );
            } else {
                v.push((name, fs::read(&p).unwrap()));
            }
        }
        v.sort();
        v
    }

    #[test]
    fn a_folder_is_replaced_whole_and_a_failed_fill_keeps_the_old_one() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("models");
        let fill = |files: &'static [(&'static str, &'static str)]| {
            move |tmp: &Path| -> io::Result<usize> {
                for (n, b) in files {
                    write_bytes(&tmp.join(n), b.as_bytes())?;
                }
                Ok(files.len())
            }
        };
        // Into a missing folder, then over it: no file of the first version survives.
        assert_eq!(
            replace_dir_with(&target, fill(&[("a", "1"), ("sub/b", "2")]), |e| e).unwrap(),
            2
        );
        replace_dir_with(&target, fill(&[("c", "3")]), |e| e).unwrap();
        assert_eq!(tree(&target), vec![("c".to_string(), b"3".to_vec())]);
        assert_eq!(names(dir.path()), vec!["models".to_string()]);
        // A fill that fails half-way: the old folder stays as it was, nothing beside it.
        let err = replace_dir_with(
            &target,
            |tmp| -> io::Result<()> {
                write_bytes(&tmp.join("d"), b"4")?;
                Err(io::Error::other("boom"))
            },
            |e| e,
        )
        .unwrap_err();
        assert_eq!(err.to_string(), "boom");
        assert_eq!(tree(&target), vec![("c".to_string(), b"3".to_vec())]);
        assert_eq!(names(dir.path()), vec!["models".to_string()]);
        // A file in the way is a named error.
        let file = dir.path().join("file");
        fs::write(&file, b"x").unwrap();
        let err = replace_dir_with(&file, fill(&[]), |e| e).unwrap_err();
        assert!(err.to_string().contains("is not a folder"), "{err}");
        assert!(
            err.to_string().contains(&file.display().to_string()),
            "{err}"
        );
    }

    #[test]
    fn a_linked_folder_is_replaced_behind_its_link() {
        let dir = tempfile::tempdir().unwrap();
        let real = dir.path().join("real");
        fs::create_dir(&real).unwrap();
        fs::write(real.join("old"), b"o").unwrap();
        let link = dir.path().join("link");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        replace_dir_with(&link, |tmp| write_bytes(&tmp.join("new"), b"n"), |e| e).unwrap();
        assert!(fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(tree(&real), vec![("new".to_string(), b"n".to_vec())]);
    }

    #[test]
    fn recovery_puts_the_old_folder_back_where_a_death_between_the_renames_left_none() {
        if !Path::new("/proc/self").exists() {
            eprintln!("skipped: no /proc, so recovery cannot tell a dead writer");
            return;
        }
        let dead = dead_pid();
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("data");
        // Died between the renames: the old folder aside, the new one under its temporary name.
        let aside = dir.path().join(format!(".data{ASIDE_MARK}{dead}-1"));
        let tmp = dir.path().join(format!(".data{TEMP_MARK}{dead}-0"));
        for (d, f) in [(&aside, "old"), (&tmp, "new")] {
            fs::create_dir_all(d.join("sub")).unwrap();
            fs::write(d.join("sub").join(f), f.as_bytes()).unwrap();
        }
        // Others' names and a running writer's folder stay.
        let mine = dir
            .path()
            .join(format!(".data{TEMP_MARK}{}-5", std::process::id()));
        let other = dir.path().join(format!(".data2{TEMP_MARK}{dead}-0"));
        fs::create_dir(&mine).unwrap();
        fs::create_dir(&other).unwrap();
        let rec = recover_dir(&target).unwrap();
        assert_eq!(rec.restored, Some(aside.clone()));
        assert_eq!(rec.removed, vec![tmp.clone()]);
        assert_eq!(
            tree(&target),
            vec![("sub/old".to_string(), b"old".to_vec())]
        );
        assert!(mine.exists() && other.exists());
        // Died after the renames: the new target, and what is left of the old one aside.
        fs::create_dir(&aside).unwrap();
        fs::write(aside.join("half"), b"h").unwrap();
        let stale_file = dir.path().join(format!(".data{TEMP_MARK}{dead}-9"));
        fs::write(&stale_file, b"partial").unwrap();
        let rec = recover_dir(&target).unwrap();
        assert_eq!(rec.restored, None);
        let mut want = vec![aside.clone(), stale_file];
        want.sort();
        assert_eq!(rec.removed, want);
        assert_eq!(
            tree(&target),
            vec![("sub/old".to_string(), b"old".to_vec())]
        );
        assert_eq!(recover_dir(&target).unwrap(), Recovery::default());
        assert_eq!(
            recover_dir(&dir.path().join("missing/x")).unwrap(),
            Recovery::default()
        );
    }

    #[test]
    fn an_abandoned_folder_write_is_removed_and_refused() {
        // The registry is process-wide: this test runs in its own child process.
        if std::env::var_os("MMUAV_ATOMIC_ABANDON_CHILD").is_none() {
            let exe = std::env::current_exe().unwrap();
            let out = std::process::Command::new(exe)
                .args([
                    "--exact",
                    "atomic::tests::an_abandoned_folder_write_is_removed_and_refused",
                    "--test-threads",
                    "1",
                ])
                .env("MMUAV_ATOMIC_ABANDON_CHILD", "1")
                .output()
                .unwrap();
            let stdout = String::from_utf8_lossy(&out.stdout);
            assert!(
                out.status.success() && stdout.contains("1 passed"),
                "{stdout}"
            );
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out");
        let err = replace_dir_with(
            &target,
            |tmp| -> io::Result<()> {
                write_bytes(&tmp.join("a"), b"1")?;
                // An interrupt arrives: the folder being built goes, later writes fail.
                assert_eq!(abandon_in_flight(), 1);
                assert!(!tmp.exists());
                write_bytes(&tmp.join("b"), b"2")
            },
            |e| e,
        )
        .unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::Interrupted);
        assert_eq!(names(dir.path()), Vec::<String>::new());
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
