//! Opens the synthetic report in headless Chromium: takes a screenshot (must be a real PNG of
//! some size) and dumps the DOM with verbose logging on: no resource may fail to load, and
//! where the log names the files the browser opened (`FileURLLoader::Start: file://...`),
//! each must exist and every plot must be among them. Skipped with a note when Chromium is not
//! installed, except under `CI=true`, where it must be.
//!
//! Set `MMUAV_REPORT_SHOT_DIR` to keep the report and the screenshot in that folder.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

mod common;

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::thread::sleep;
use std::time::{Duration, Instant};

/// How long Chromium may take before it is killed.
const LIMIT: Duration = Duration::from_secs(60);

fn find_chromium() -> Option<PathBuf> {
    let fixed = PathBuf::from("/usr/bin/chromium");
    if fixed.is_file() {
        return Some(fixed);
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|d| ["chromium", "chromium-browser"].map(|n| d.join(n)))
        .find(|p| p.is_file())
}

/// Runs Chromium with `args` on `page`, stdout and stderr into files; kills it after [`LIMIT`].
fn run_chromium(
    exe: &Path,
    work: &Path,
    tag: &str,
    args: &[&str],
    page: &Path,
) -> (ExitStatus, String, String) {
    let profile = work.join(format!("profile-{tag}"));
    std::fs::create_dir_all(&profile).unwrap();
    let out_path = work.join(format!("{tag}.stdout"));
    let err_path = work.join(format!("{tag}.stderr"));
    let mut child = Command::new(exe)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-dev-shm-usage",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(format!("file://{}", page.display()))
        .stdin(Stdio::null())
        .stdout(File::create(&out_path).unwrap())
        .stderr(File::create(&err_path).unwrap())
        .spawn()
        .expect("start chromium");
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if start.elapsed() > LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "chromium ({tag}) did not finish within {LIMIT:?}; stderr:\n{}",
                std::fs::read_to_string(&err_path).unwrap_or_default()
            );
        }
        sleep(Duration::from_millis(100));
    };
    let stdout = String::from_utf8_lossy(&std::fs::read(&out_path).unwrap()).into_owned();
    let stderr = String::from_utf8_lossy(&std::fs::read(&err_path).unwrap()).into_owned();
    (status, stdout, stderr)
}

/// Decodes `%XX` escapes of a file URL path.
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            if let Ok(v) = u8::from_str_radix(&s[i + 1..i + 3], 16) {
                out.push(v);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// The local files Chromium's verbose log says it opened.
fn opened_files(log: &str) -> Vec<PathBuf> {
    const MARK: &str = "FileURLLoader::Start: file://";
    let mut out: Vec<PathBuf> = log
        .lines()
        .filter_map(|l| l.split_once(MARK).map(|(_, url)| url.trim()))
        .map(|url| PathBuf::from(percent_decode(url.split(['?', '#']).next().unwrap_or(url))))
        .collect();
    out.sort();
    out.dedup();
    out
}

#[test]
fn report_renders_in_headless_chromium() {
    let Some(exe) = find_chromium() else {
        if std::env::var("CI").as_deref() == Ok("true") {
            panic!("chromium is not installed, but CI=true requires the browser test to run");
        }
        eprintln!("note: chromium not found; skipping the browser test (install it: apt-get install chromium)");
        return;
    };
    let work = tempfile::tempdir().unwrap();
    let report_dir = work.path().join("report");
    mmuav_report::write_report(&common::synthetic_input(), &report_dir).unwrap();
    let page = report_dir.join("index.html").canonicalize().unwrap();

    // Screenshot.
    let shot = work.path().join("shot.png");
    let (status, _, stderr) = run_chromium(
        &exe,
        work.path(),
        "shot",
        &[
            &format!("--screenshot={}", shot.display()),
            "--window-size=1280,2000",
            "--hide-scrollbars",
        ],
        &page,
    );
    assert!(
        status.success(),
        "chromium screenshot failed: {status}\n{stderr}"
    );
    let png = std::fs::read(&shot).expect("no screenshot written");
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
    assert!(
        png.len() > 10 * 1024,
        "screenshot is only {} bytes",
        png.len()
    );

    // DOM dump with logging: the page loads every resource.
    let (status, dom, stderr) = run_chromium(
        &exe,
        work.path(),
        "dom",
        &["--enable-logging=stderr", "--v=1", "--dump-dom"],
        &page,
    );
    assert!(
        status.success(),
        "chromium --dump-dom failed: {status}\n{stderr}"
    );
    for bad in [
        "Failed to load resource",
        "ERR_FILE_NOT_FOUND",
        "ERR_ACCESS_DENIED",
        "Uncaught",
    ] {
        let hits: Vec<&str> = stderr.lines().filter(|l| l.contains(bad)).collect();
        assert!(
            hits.is_empty(),
            "page load reported {bad:?}:\n{}",
            hits.join("\n")
        );
    }
    assert!(
        dom.contains("mmuav results: /data/sim/test"),
        "DOM lacks the title"
    );
    assert!(
        dom.contains("seq0001 &lt;sim&gt;"),
        "DOM lacks the sequence"
    );
    assert!(dom.matches("<img ").count() >= 7, "DOM lacks the plots");

    let opened = opened_files(&stderr);
    if opened.is_empty() {
        eprintln!("note: this chromium logs no FileURLLoader lines; skipping the per-file check");
    } else {
        assert!(
            opened.contains(&page),
            "log does not show the page opened: {opened:?}"
        );
        for f in &opened {
            assert!(
                f.is_file(),
                "the browser asked for a missing file {}",
                f.display()
            );
        }
        for e in std::fs::read_dir(report_dir.join("plots")).unwrap() {
            let p = e.unwrap().path().canonicalize().unwrap();
            assert!(
                opened.contains(&p),
                "the browser did not load {}",
                p.display()
            );
        }
    }

    if let Some(keep) = std::env::var_os("MMUAV_REPORT_SHOT_DIR") {
        let keep = PathBuf::from(keep);
        std::fs::create_dir_all(keep.join("report/plots")).unwrap();
        std::fs::copy(&shot, keep.join("shot.png")).unwrap();
        std::fs::copy(&page, keep.join("report/index.html")).unwrap();
        for e in std::fs::read_dir(report_dir.join("plots")).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, keep.join("report/plots").join(p.file_name().unwrap())).unwrap();
        }
    }
}
