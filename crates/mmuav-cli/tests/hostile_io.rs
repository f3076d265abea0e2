//! `mmuav stats` and `mmuav run` on hostile sensor folders (issue 12): a zero-size cloud shape
//! and a FIFO frame give a prompt exit with a message naming the file, never a panic or a hang.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Runs mmuav, killing it after 20 s; (exit success, stdout + stderr, seconds taken).
fn mmuav(args: &[&str]) -> (bool, String, f64) {
    let start = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_mmuav"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run mmuav");
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(20) {
            child.kill().unwrap();
            panic!("mmuav {args:?} did not return within 20 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr),
        start.elapsed().as_secs_f64(),
    )
}

/// A sequence folder with one good lidar_360 frame and one hostile one written by `hostile`.
fn sequence_with(root: &Path, hostile: impl FnOnce(&Path)) -> std::path::PathBuf {
    let seq = root.join("seq0001");
    let lidar = seq.join("lidar_360");
    std::fs::create_dir_all(&lidar).unwrap();
    let data: Vec<u8> = [1.0f64, 2.0, 3.0]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    std::fs::write(lidar.join("1.000000.npy"), npy("(1, 3)", &data)).unwrap();
    hostile(&lidar.join("1.100000.npy"));
    seq
}

fn npy(shape: &str, data: &[u8]) -> Vec<u8> {
    mmuav_io::npy::raw_v1("<f8", false, shape, data)
}

fn assert_clean_failure(args: &[&str], names: &str, says: &str) {
    let (ok, err, secs) = mmuav(args);
    assert!(!ok, "mmuav {args:?} succeeded");
    assert!(!err.contains("panicked"), "mmuav {args:?} panicked: {err}");
    assert!(err.contains(names), "{err:?} does not name {names}");
    assert!(err.contains(says), "{err:?} does not say {says:?}");
    assert!(secs < 10.0, "mmuav {args:?} took {secs:.1} s");
}

#[test]
fn an_overflowing_shape_is_a_named_error_in_stats_and_run() {
    let d = tempfile::tempdir().unwrap();
    let seq = sequence_with(d.path(), |p| {
        std::fs::write(p, npy("(0, 2305843009213693952)", &[])).unwrap();
    });
    let bad = seq.join("lidar_360/1.100000.npy");
    let out = d.path().join("out.csv");
    let s = seq.to_str().unwrap();
    assert_clean_failure(&["stats", s], bad.to_str().unwrap(), "shape");
    assert_clean_failure(
        &["run", "--data", s, "--out", out.to_str().unwrap()],
        bad.to_str().unwrap(),
        "shape",
    );
}

#[test]
fn a_zero_by_zero_cloud_is_an_empty_frame() {
    let d = tempfile::tempdir().unwrap();
    let seq = sequence_with(d.path(), |p| std::fs::write(p, npy("(0, 0)", &[])).unwrap());
    let (ok, err, _) = mmuav(&["stats", seq.to_str().unwrap()]);
    assert!(ok, "{err}");
}

#[test]
fn a_fifo_frame_does_not_block_stats() {
    let d = tempfile::tempdir().unwrap();
    let mut made = true;
    let seq = sequence_with(d.path(), |p| {
        made = Command::new("mkfifo")
            .arg(p)
            .status()
            .is_ok_and(|s| s.success());
    });
    if !made {
        eprintln!("note: mkfifo unavailable; skipping the FIFO check");
        return;
    }
    // The FIFO is a counted skip of the index, so stats completes and counts it.
    let (ok, err, secs) = mmuav(&["stats", seq.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(secs < 10.0, "{secs}");
    let skipped = err
        .lines()
        .find(|l| l.starts_with("skipped files"))
        .unwrap();
    assert_eq!(skipped.split_whitespace().last(), Some("1"), "{err}");
}

#[test]
fn eval_names_a_header_only_truth_file_and_counts_rows_without_a_position() {
    let dir = tempfile::tempdir().unwrap();
    let header = "Sequence,Timestamp,Position,Classification\n";
    let empty = dir.path().join("empty_truth.csv");
    std::fs::write(&empty, header).unwrap();
    let pred = dir.path().join("pred.csv");
    std::fs::write(
        &pred,
        format!("{header}s,1.000000,\"[1.0, 2.0, 3.0]\",0\ns,2.000000,\"[1.0, 2.0, 3.0]\",0\n"),
    )
    .unwrap();
    let (p, e) = (pred.to_str().unwrap(), empty.to_str().unwrap());
    assert_clean_failure(
        &["eval", "--pred", p, "--truth", e],
        "empty_truth.csv",
        "no rows",
    );
    // One truth row without a position: scored on the other, and said.
    let partial = dir.path().join("partial_truth.csv");
    std::fs::write(
        &partial,
        format!("{header}s,1.000000,\"[1.0, 2.0, 4.0]\",0\ns,2.000000,,0\n"),
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mmuav"))
        .args(["eval", "--pred", p, "--truth", partial.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("partial_truth.csv") && stderr.contains("1 of 2 truth rows"),
        "{stderr}"
    );
}

/// A reader that closes the pipe early (`mmuav eval --json | head -1`): no panic, no
/// backtrace, the exit status of a tool stopped by SIGPIPE.
#[test]
fn a_closed_stdout_ends_the_run_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let header = "Sequence,Timestamp,Position,Classification\n";
    let mut rows = String::from(header);
    for k in 0..20_000 {
        rows += &format!("s,{}.000000,\"[1.0, 2.0, 3.0]\",0\n", 1000 + k);
    }
    let truth = dir.path().join("truth.csv");
    std::fs::write(&truth, rows).unwrap();
    // One row answered: the report lists the other 19 999 as missing (megabytes of JSON,
    // more than a pipe holds).
    let pred = dir.path().join("pred.csv");
    std::fs::write(
        &pred,
        format!("{header}s,1000.000000,\"[1.0, 2.0, 3.0]\",0\n"),
    )
    .unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_mmuav"))
        .args(["eval", "--json", "--pred"])
        .arg(&pred)
        .arg("--truth")
        .arg(&truth)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Read one byte, then close the pipe while the report is still being printed.
    let mut first = [0u8; 1];
    std::io::Read::read_exact(child.stdout.as_mut().unwrap(), &mut first).unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(141), "{stderr}");
}
