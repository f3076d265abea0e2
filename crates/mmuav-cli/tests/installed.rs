//! `mmuav` as `cargo install` leaves it: the binary alone, in a folder of its own, run from
//! somewhere else, with no `--models`. The default models are built into it, so it must not need
//! the source tree, and it must answer exactly as with `--models models/default` from disk.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn sample() -> PathBuf {
    repo()
        .join("../shared/data/mmaud-val-seq1")
        .canonicalize()
        .expect("the real sample ../shared/data/mmaud-val-seq1")
}

/// Runs `bin` in `cwd`; panics with its stderr unless it succeeds.
fn run(bin: &Path, cwd: &Path, args: &[&str]) {
    let out = Command::new(bin)
        .args(args)
        .current_dir(cwd)
        .env_remove("CARGO_MANIFEST_DIR")
        .output()
        .expect("start mmuav");
    assert!(
        out.status.success(),
        "mmuav {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn an_installed_binary_runs_on_its_built_in_models() {
    let install = tempfile::tempdir().unwrap();
    let elsewhere = tempfile::tempdir().unwrap();
    let bin = install.path().join("mmuav");
    std::fs::copy(env!("CARGO_BIN_EXE_mmuav"), &bin).unwrap();
    let data = sample();
    let data = data.to_str().unwrap();
    let models = repo().join("models/default").canonicalize().unwrap();
    for method in ["full", "original"] {
        let built_in = elsewhere.path().join(format!("{method}-built-in.csv"));
        let on_disk = elsewhere.path().join(format!("{method}-on-disk.csv"));
        let args = ["run", "--data", data, "--method", method, "--out"];
        run(
            &bin,
            elsewhere.path(),
            &[&args[..], &["built-in.csv"]].concat(),
        );
        std::fs::rename(elsewhere.path().join("built-in.csv"), &built_in).unwrap();
        let disk_args = [
            on_disk.to_str().unwrap(),
            "--models",
            models.to_str().unwrap(),
        ];
        run(&bin, elsewhere.path(), &[&args[..], &disk_args].concat());
        let (a, b) = (
            std::fs::read_to_string(&built_in).unwrap(),
            std::fs::read_to_string(&on_disk).unwrap(),
        );
        assert!(a.lines().count() > 10, "{method}: only {a:?}");
        assert!(a.starts_with("Sequence,Timestamp,Position,Classification"));
        assert_eq!(
            a, b,
            "{method}: built-in and on-disk default models disagree"
        );
    }
}
