//! What the CLI tests share: running the built `mmuav` binary.

use std::process::Command;

/// Runs `mmuav` with `args`: whether it succeeded, its stdout and its stderr.
pub fn mmuav(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mmuav"))
        .args(args)
        .output()
        .expect("run mmuav");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
