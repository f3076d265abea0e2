//! Faults: an interrupt (SIGINT) or a kill (SIGKILL) part-way through a command, a full disk
//! and a read-only output folder. An output file is either as it was before or whole; an
//! output folder (`simulate`, `train`, `report`) is byte for byte the previous one until a run
//! ends, then the new one whole. No partial or temporary file or folder stays (a kill's are
//! removed by the next run there), and a failure names the path. The commands are stopped at
//! a known point part-way with the binary's fault injection
//! (`MMUAV_FAULT_STALL_AFTER_WRITES`: every writer stalls after N files).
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

const ASIDE: &str = ".mmuav-old-";

/// What a command that replaces the folder `target` whole left beside it: its temporary and
/// set-aside siblings (`.NAME.mmuav-tmp-PID-N`, `.NAME.mmuav-old-PID-N`).
fn leftovers(target: &Path) -> Vec<PathBuf> {
    let prefix = format!(".{}", target.file_name().unwrap().to_string_lossy());
    let mut v: Vec<PathBuf> = fs::read_dir(target.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let n = p.file_name().unwrap().to_string_lossy();
            n.starts_with(&prefix) && (n.contains(MARK) || n.contains(ASIDE))
        })
        .collect();
    v.sort();
    v
}

/// Every file under `dir` whose name marks it as temporary.
fn temp_files(dir: &Path) -> Vec<PathBuf> {
    files(dir).into_keys().filter(|p| is_temp(p)).collect()
}

/// `mmuav --jobs 1 ARGS` with every writer stalled after `n` files (the binary's fault
/// injection): it stops for good at a known point part-way through its output.
fn spawn_stalled(args: &[String], n: u64) -> Child {
    Command::new(BIN)
        .args(["--jobs", "1"])
        .args(args)
        .env("MMUAV_FAULT_STALL_AFTER_WRITES", n.to_string())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until the folder the command builds beside `target` (its temporary sibling, named
/// with the child's process id) holds `n` finished files: it has stalled there, part-way. A guard of two minutes turns a command that never gets
/// there into a failure rather than a hung test.
fn wait_part_way(child: &mut Child, target: &Path, n: usize) {
    let guard = std::time::Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the command ended ({status}) before it could be stopped");
        }
        let mine = format!("{MARK}{}-", child.id());
        let done = leftovers(target)
            .iter()
            .filter(|p| p.to_string_lossy().contains(&mine))
            .map(|p| files(p).keys().filter(|f| !is_temp(f)).count())
            .max()
            .unwrap_or(0);
        if done >= n {
            return;
        }
        if guard.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("the command did not write {n} files into its new folder");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[derive(Clone, Copy, Debug)]
enum Stop {
    Interrupt,
    Kill,
}

/// Runs `args` (which write the folder `target`), stops it with `stop` part-way (after
/// `n` of its files), and checks that `target` is byte for byte as before, with no temporary
/// file in it; an interrupt leaves nothing beside it either, a kill its temporary folder.
/// Returns the stopped process's id.
fn stop_part_way(args: &[String], target: &Path, n: u64, stop: Stop) -> u32 {
    let old = files(target);
    let mut child = spawn_stalled(args, n);
    wait_part_way(&mut child, target, n as usize);
    let pid = child.id();
    match stop {
        Stop::Interrupt => {
            assert!(Command::new("kill")
                .args(["-INT", &pid.to_string()])
                .status()
                .unwrap()
                .success());
        }
        Stop::Kill => child.kill().unwrap(),
    }
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    match stop {
        Stop::Interrupt => {
            assert_eq!(out.status.code(), Some(130), "{err}");
            assert!(err.contains("mmuav: interrupted;"), "{err}");
            assert_eq!(leftovers(target), Vec::<PathBuf>::new(), "{err}");
        }
        Stop::Kill => {
            assert_eq!(out.status.signal(), Some(9));
            let left = leftovers(target);
            assert_eq!(left.len(), 1, "{left:?}");
            assert!(is_temp(&left[0]) && left[0].is_dir(), "{left:?}");
        }
    }
    assert!(
        files(target) == old,
        "{stop:?}: {} changed",
        target.display()
    );
    assert_eq!(temp_files(target), Vec::<PathBuf>::new());
    pid
}

/// Reruns `args` to its end and checks that `target` is now exactly `new` (no file of
/// the old folder left) with nothing beside it; returns the run's stderr.
fn rerun_replaces_whole(
    args: &[String],
    target: &Path,
    new: &BTreeMap<PathBuf, Vec<u8>>,
) -> String {
    let err = run_ok(args);
    let now = files(target);
    assert_eq!(
        now.keys().collect::<Vec<_>>(),
        new.keys().collect::<Vec<_>>(),
        "{}: other files than a whole run writes",
        target.display()
    );
    assert!(now == *new, "{}: not the new output", target.display());
    assert_eq!(leftovers(target), Vec::<PathBuf>::new());
    err
}

const KILLED_LEFT: &str = "removed 1 temporary file(s) or folder(s) that a killed run left beside";

/// Stops `args` after `n` written files with `stop` (the previous `target` must survive it:
/// [`stop_part_way`]), then reruns it to its end ([`rerun_replaces_whole`]); the rerun reports
/// removing a killed run's leftover exactly when the stop was a kill.
fn stop_then_rerun(
    args: &[String],
    target: &Path,
    n: u64,
    stop: Stop,
    new: &BTreeMap<PathBuf, Vec<u8>>,
) {
    stop_part_way(args, target, n, stop);
    let err = rerun_replaces_whole(args, target, new);
    assert_eq!(
        err.contains(KILLED_LEFT),
        matches!(stop, Stop::Kill),
        "{err}"
    );
}

struct Splits {
    _dir: tempfile::TempDir,
    /// The first simulation's folder (seed 1), for the command under test to write over.
    out: PathBuf,
    /// The same simulation with seed 2, run to its end elsewhere.
    new: BTreeMap<PathBuf, Vec<u8>>,
}

const SEQUENCES: u32 = 6;

fn splits() -> Splits {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let reference = dir.path().join("reference");
    run_ok(&simulate_args(&out, 1, SEQUENCES));
    run_ok(&simulate_args(&reference, 2, SEQUENCES));
    // A file of the first simulation that the second does not write: gone after a whole run.
    fs::write(
        out.join("test/seq0005/stale.txt"),
        b"from an earlier simulation",
    )
    .unwrap();
    Splits {
        new: files(&reference),
        out,
        _dir: dir,
    }
}

#[test]
fn an_interrupted_simulate_leaves_the_previous_dataset_and_nothing_beside_it() {
    let s = splits();
    let args = simulate_args(&s.out, 2, SEQUENCES);
    stop_part_way(&args, &s.out, 5, Stop::Interrupt);
    let err = rerun_replaces_whole(&args, &s.out, &s.new);
    assert!(!err.contains("removed"), "{err}");
}

#[test]
fn a_killed_simulate_leaves_the_previous_dataset_and_the_next_run_repairs_and_replaces_it() {
    let s = splits();
    let args = simulate_args(&s.out, 2, SEQUENCES);
    let old = files(&s.out);
    let dead = stop_part_way(&args, &s.out, 5, Stop::Kill);
    // What a kill between the swap's two renames leaves: the old folder set aside, none in
    // its place (and the new one under its temporary name).
    let aside = s.out.with_file_name(format!(".out{ASIDE}{dead}-7"));
    fs::rename(&s.out, &aside).unwrap();
    // The next run puts the old folder back first: killed again part-way, it leaves that.
    let mut child = spawn_stalled(&args, 5);
    wait_part_way(&mut child, &s.out, 5);
    child.kill().unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("put back the previous dataset folder"),
        "{err}"
    );
    assert!(err.contains(KILLED_LEFT), "{err}");
    assert!(
        files(&s.out) == old,
        "the old dataset was not put back as it was"
    );
    let err = rerun_replaces_whole(&args, &s.out, &s.new);
    assert!(err.contains(KILLED_LEFT), "{err}");
}

fn strings(args: &[&str]) -> Vec<String> {
    args.iter().map(|s| s.to_string()).collect()
}

fn train_args(data: &Path, models: &Path, seed: u32) -> Vec<String> {
    let mut v = strings(&[
        "train",
        "--no-images",
        "--no-original",
        "--epochs",
        "1",
        "--seed",
    ]);
    v.push(seed.to_string());
    v.extend(["--data".into(), data.display().to_string()]);
    v.extend(["--models".into(), models.display().to_string()]);
    v
}

/// A models folder trained with seed 1 (plus a file of an earlier training that a training
/// now does not write), and what training with seed 2 writes.
fn models_setup(root: &Path) -> (PathBuf, PathBuf, BTreeMap<PathBuf, Vec<u8>>) {
    let data = root.join("data");
    run_ok(
        &[
            strings(&[
                "simulate",
                "--train",
                "2",
                "--val",
                "0",
                "--test",
                "0",
                "--seconds",
                "2",
            ]),
            strings(&["--no-pad", "--no-images", "--seed", "5", "--out"]),
            vec![data.display().to_string()],
        ]
        .concat(),
    );
    let train = data.join("train");
    let models = root.join("models");
    let reference = root.join("reference");
    run_ok(&train_args(&train, &models, 1));
    fs::create_dir(models.join("vision")).unwrap();
    fs::write(models.join("vision/stale.json"), b"an earlier type stage").unwrap();
    run_ok(&train_args(&train, &reference, 2));
    (train, models, files(&reference))
}

#[test]
fn a_stopped_train_leaves_the_previous_models_folder_and_a_rerun_replaces_it_whole() {
    for stop in [Stop::Interrupt, Stop::Kill] {
        let dir = tempfile::tempdir().unwrap();
        let (train, models, new) = models_setup(dir.path());
        let args = train_args(&train, &models, 2);
        stop_then_rerun(&args, &models, 3, stop, &new);
    }
}

fn report_args(split: &Path, pred: &Path, truth: &Path, out: &Path) -> Vec<String> {
    let mut v = strings(&["report"]);
    for (flag, p) in [
        ("--data", split),
        ("--pred", pred),
        ("--truth", truth),
        ("--out", out),
    ] {
        v.extend([flag.to_string(), p.display().to_string()]);
    }
    v
}

#[test]
fn a_stopped_report_leaves_the_previous_report_and_a_rerun_replaces_it_whole() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    run_ok(&simulate_args(&data, 4, 3));
    let (split, truth) = (data.join("test"), data.join("test_truth.csv"));
    let pred = dir.path().join("results.csv");
    run_ok(&strings(&[
        "run",
        "--data",
        split.to_str().unwrap(),
        "--out",
        pred.to_str().unwrap(),
    ]));
    let reference = dir.path().join("reference");
    run_ok(&report_args(&split, &pred, &truth, &reference));
    let new = files(&reference);
    for stop in [Stop::Interrupt, Stop::Kill] {
        // The previous report: the truth as the prediction.
        let out = dir.path().join(format!("report-{stop:?}"));
        run_ok(&report_args(&split, &truth, &truth, &out));
        fs::write(out.join("plots/999-stale-top.svg"), b"<svg/>").unwrap();
        let args = report_args(&split, &pred, &truth, &out);
        stop_then_rerun(&args, &out, 2, stop, &new);
    }
}

#[test]
fn a_folder_holding_other_things_is_refused_and_left_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    let (train, models, _) = models_setup(dir.path());
    let data = dir.path().join("data");
    let truth = data.join("train/seq0000/ground_truth");
    let report = dir.path().join("report");
    fs::create_dir(&report).unwrap();
    let cases = [
        (simulate_args(&data, 5, 1), data.clone(), "dataset folder"),
        (
            train_args(&train, &models, 2),
            models.clone(),
            "models folder",
        ),
        (
            report_args(&train, &truth, &truth, &report),
            report.clone(),
            "report folder",
        ),
    ];
    for (args, target, what) in cases {
        fs::write(target.join("notes.txt"), b"mine").unwrap();
        let before = files(&target);
        let o = Command::new(BIN).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?}");
        assert!(
            err.contains(&format!(
                "{}: this {what} is replaced whole",
                target.display()
            )) && err.contains("notes.txt"),
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        assert!(files(&target) == before, "{} changed", target.display());
        assert_eq!(leftovers(&target), Vec::<PathBuf>::new());
    }
}

#[test]
fn an_interrupted_run_keeps_the_previous_submission() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("out");
    run_ok(&simulate_args(&data, 1, 40));
    let csv = data.join("submission.csv");
    fs::write(&csv, b"the previous submission").unwrap();
    let args: Vec<String> = ["run", "--jobs", "1", "--data"]
        .iter()
        .map(|s| s.to_string())
        .chain([
            data.join("test").display().to_string(),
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
    let names: Vec<_> = fs::read_dir(&data)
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
