//! Faults: an interrupt (SIGINT) or a kill (SIGKILL) part-way through a command, a full disk
//! and a read-only output folder. Each leaves every output file either as it was before or
//! whole, with no partial or temporary file (a kill's temporaries are removed by the next run
//! into that folder), and a failure names the path.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

use std::collections::BTreeMap;
use std::fs;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

const BIN: &str = env!("CARGO_BIN_EXE_mmuav");
const MARK: &str = ".mmuav-tmp-";

/// Every file under `dir`, relative path -> bytes. While a command writes there, a
/// temporary file can be renamed away between the listing and the read: such a file is left
/// out (it is not there any more).
fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for e in fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
                continue;
            }
            match fs::read(&p) {
                Ok(bytes) => {
                    out.insert(p.strip_prefix(root).unwrap().to_path_buf(), bytes);
                }
                Err(e) if e.kind() == std::io::ErrorKind::NotFound && is_temp(&p) => {}
                Err(e) => panic!("{}: {e}", p.display()),
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

fn is_temp(p: &Path) -> bool {
    p.file_name().unwrap().to_string_lossy().contains(MARK)
}

fn simulate_args(out: &Path, seed: u32, sequences: u32) -> Vec<String> {
    [
        "simulate",
        "--train",
        "0",
        "--val",
        "0",
        "--seconds",
        "2",
        "--no-pad",
        "--no-images",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([
        "--test".into(),
        sequences.to_string(),
        "--seed".into(),
        seed.to_string(),
        "--out".into(),
        out.display().to_string(),
    ])
    .collect()
}

fn run_ok(args: &[String]) -> String {
    let out = Command::new(BIN).args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "mmuav {args:?}: {err}");
    err
}

fn spawn(args: &[String]) -> Child {
    Command::new(BIN)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until `dir` holds a file that `old` does not have, or has with other bytes (the
/// command has started writing), or the child has ended.
fn wait_for_new_output(child: &mut Child, dir: &Path, old: &BTreeMap<PathBuf, Vec<u8>>) {
    loop {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the command ended before it could be stopped"
        );
        let now = files(dir);
        if now
            .iter()
            .any(|(p, b)| !is_temp(p) && old.get(p).is_none_or(|o| o != b))
        {
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Checks that every file in `dir` is the old one or the new one, whole; returns the
/// temporaries.
fn assert_old_or_whole(
    dir: &Path,
    old: &BTreeMap<PathBuf, Vec<u8>>,
    new: &BTreeMap<PathBuf, Vec<u8>>,
) -> Vec<PathBuf> {
    let mut temps = Vec::new();
    let (mut kept, mut written) = (0, 0);
    for (p, bytes) in files(dir) {
        if is_temp(&p) {
            temps.push(p);
            continue;
        }
        if new.get(&p) == Some(&bytes) {
            written += 1;
        } else if old.get(&p) == Some(&bytes) {
            kept += 1;
        } else {
            panic!(
                "{} is neither its old content nor the new one whole",
                p.display()
            );
        }
    }
    assert!(
        written > 0 && kept > 0,
        "stopped part-way: {written} new, {kept} old"
    );
    temps
}

struct Splits {
    _dir: tempfile::TempDir,
    /// A first simulation (seed 1), and the same simulation with seed 2 run to its end.
    old: BTreeMap<PathBuf, Vec<u8>>,
    new: BTreeMap<PathBuf, Vec<u8>>,
    /// The first simulation's folder, for the command under test to write over.
    out: PathBuf,
}

const SEQUENCES: u32 = 40;

fn splits() -> Splits {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let reference = dir.path().join("reference");
    run_ok(&simulate_args(&out, 1, SEQUENCES));
    run_ok(&simulate_args(&reference, 2, SEQUENCES));
    Splits {
        old: files(&out),
        new: files(&reference),
        out,
        _dir: dir,
    }
}

#[test]
fn an_interrupted_simulate_removes_its_temporaries_and_keeps_every_file_whole() {
    let s = splits();
    let mut child = spawn(&simulate_args(&s.out, 2, SEQUENCES));
    wait_for_new_output(&mut child, &s.out, &s.old);
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("mmuav: interrupted;"), "{err}");
    let temps = assert_old_or_whole(&s.out, &s.old, &s.new);
    assert!(temps.is_empty(), "temporaries left: {temps:?}");
}

#[test]
fn a_killed_simulate_leaves_whole_files_and_the_next_run_removes_its_temporaries() {
    let s = splits();
    let mut child = spawn(&simulate_args(&s.out, 2, SEQUENCES));
    wait_for_new_output(&mut child, &s.out, &s.old);
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.signal(), Some(9));
    let mut temps = assert_old_or_whole(&s.out, &s.old, &s.new);
    // What a kill at the wrong moment leaves (it may or may not have left one itself): a
    // temporary of the dead process, beside a target and deeper down.
    for p in [
        format!(".test_truth.csv{MARK}{}-999", child.id()),
        format!("test/seq0001/lidar_360/.x.npy{MARK}{}-998", child.id()),
    ] {
        fs::write(s.out.join(&p), b"partial").unwrap();
        temps.push(PathBuf::from(p));
    }
    let err = run_ok(&simulate_args(&s.out, 2, SEQUENCES));
    assert!(
        err.contains(&format!(
            "removed {} temporary file(s) that a killed run left",
            temps.len()
        )),
        "{err}"
    );
    let after = files(&s.out);
    assert!(
        after.keys().all(|p| !is_temp(p)),
        "{:?}",
        after.keys().filter(|p| is_temp(p)).collect::<Vec<_>>()
    );
    for (p, bytes) in &s.new {
        assert_eq!(after.get(p), Some(bytes), "{}", p.display());
    }
}

#[test]
fn an_interrupted_run_keeps_the_previous_submission() {
    let s = splits();
    let csv = s.out.join("submission.csv");
    fs::write(&csv, b"the previous submission").unwrap();
    let args: Vec<String> = ["run", "--jobs", "1", "--data"]
        .iter()
        .map(|s| s.to_string())
        .chain([
            s.out.join("test").display().to_string(),
            "--out".into(),
            csv.display().to_string(),
        ])
        .collect();
    let mut child = spawn(&args);
    // The run takes seconds (40 sequences on one thread): interrupt it early.
    std::thread::sleep(Duration::from_millis(400));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the run ended before it could be stopped"
    );
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    assert_eq!(fs::read(&csv).unwrap(), b"the previous submission");
    let names: Vec<_> = fs::read_dir(&s.out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(MARK))
        .collect();
    assert!(names.is_empty(), "{names:?}");
}

/// A small tmpfs mounted for the test, unmounted when dropped; `None` (with the reason
/// printed) where this machine does not allow it.
struct Mount(PathBuf);

impl Mount {
    fn tmpfs(dir: &Path, options: &str) -> Option<Mount> {
        fs::create_dir_all(dir).unwrap();
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", options, "tmpfs"])
            .arg(dir)
            .output();
        match out {
            Ok(o) if o.status.success() => Some(Mount(dir.to_path_buf())),
            Ok(o) => {
                eprintln!(
                    "skipped: cannot mount a tmpfs here: {}",
                    String::from_utf8_lossy(&o.stderr)
                );
                None
            }
            Err(e) => {
                eprintln!("skipped: no mount command: {e}");
                None
            }
        }
    }
}

impl Drop for Mount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// A small split's test sequences and the submission it makes (more than 32 KiB).
fn small_split(root: &Path) -> PathBuf {
    let data = root.join("data");
    run_ok(&simulate_args(&data, 3, 25));
    data.join("test")
}

fn run_into(data: &Path, out: &Path) -> (bool, String) {
    let o = Command::new(BIN)
        .args(["run", "--data"])
        .arg(data)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn a_full_disk_is_a_named_error_and_the_old_submission_stays() {
    let dir = tempfile::tempdir().unwrap();
    let data = small_split(dir.path());
    let Some(m) = Mount::tmpfs(&dir.path().join("small"), "size=32k") else {
        return;
    };
    let csv = m.0.join("submission.csv");
    fs::write(&csv, b"old").unwrap();
    let (ok, err) = run_into(&data, &csv);
    assert!(!ok, "a 25-sequence submission cannot fit in 32 KiB");
    assert!(
        err.contains(&csv.display().to_string()),
        "names the file: {err}"
    );
    assert!(err.to_lowercase().contains("no space left"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(fs::read(&csv).unwrap(), b"old");
    assert_eq!(fs::read_dir(&m.0).unwrap().count(), 1, "no temporary left");
}

#[test]
fn a_read_only_output_folder_is_a_named_error_and_nothing_is_written() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let data = small_split(dir.path());
    let ro = dir.path().join("ro");
    fs::create_dir(&ro).unwrap();
    fs::write(ro.join("submission.csv"), b"old").unwrap();
    fs::set_permissions(&ro, fs::Permissions::from_mode(0o555)).unwrap();
    // Root writes through permission bits: then a read-only mount is the read-only folder.
    let _mount;
    let ro = if fs::write(ro.join("probe"), b"").is_err() {
        ro
    } else {
        let _ = fs::remove_file(ro.join("probe"));
        let Some(m) = Mount::tmpfs(&dir.path().join("romount"), "size=64k") else {
            eprintln!(
                "skipped: permission bits do not stop this user and no read-only mount can be made"
            );
            return;
        };
        fs::write(m.0.join("submission.csv"), b"old").unwrap();
        let remount = Command::new("mount")
            .args(["-o", "remount,ro"])
            .arg(&m.0)
            .status()
            .unwrap();
        assert!(remount.success());
        let p = m.0.clone();
        _mount = m;
        p
    };
    let csv = ro.join("submission.csv");
    let (ok, err) = run_into(&data, &csv);
    assert!(!ok);
    assert!(
        err.contains(&csv.display().to_string()),
        "names the file: {err}"
    );
    assert!(
        err.to_lowercase().contains("read-only")
            || err.to_lowercase().contains("permission denied"),
        "{err}"
    );
    assert_eq!(fs::read(&csv).unwrap(), b"old");
    assert_eq!(
        fs::read_dir(&ro).unwrap().count(),
        1,
        "nothing else written"
    );
    // simulate into it fails the same way, naming a path inside it.
    let o = Command::new(BIN)
        .args(simulate_args(&ro.join("sim"), 1, 1))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains(&ro.display().to_string()), "{err}");
    assert_eq!(
        fs::read_dir(&ro).unwrap().count(),
        1,
        "nothing else written"
    );
    let _ = fs::set_permissions(dir.path().join("ro"), fs::Permissions::from_mode(0o755));
}
