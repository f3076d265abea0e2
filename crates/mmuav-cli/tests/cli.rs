//! The `mmuav` binary as a user runs it: simulate, run, report, stats, and clear errors.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::path::{Path, PathBuf};

mod common;

use common::mmuav;

fn sample() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/mmaud-val-seq1")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every `src="…"` and `href="…"` of the page is a file in its folder or an in-page anchor.
fn assert_no_broken_references(dir: &Path) -> usize {
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    let mut files = 0;
    for attr in ["src=\"", "href=\""] {
        for part in html.split(attr).skip(1) {
            let target = part.split('"').next().unwrap();
            assert!(!target.starts_with("http"), "external reference {target}");
            if let Some(anchor) = target.strip_prefix('#') {
                let id = format!("id=\"{anchor}\"");
                assert!(html.contains(&id), "anchor {target} has no target");
                continue;
            }
            let p = dir.join(target);
            assert!(p.is_file(), "{} is referenced but missing", p.display());
            let text = std::fs::read_to_string(&p).unwrap();
            assert!(
                text.trim_end().ends_with("</svg>"),
                "{} is not a whole SVG",
                p.display()
            );
            files += 1;
        }
    }
    files
}

/// `mmuav simulate` into `out`, without images or padding: `train` and `test` sequences of
/// `seconds` each, from `seed`.
fn simulate_unpadded(out: &Path, train: u32, test: u32, seconds: u32, seed: u32) {
    let (train, test, seconds, seed) = (
        train.to_string(),
        test.to_string(),
        seconds.to_string(),
        seed.to_string(),
    );
    let (ok, _, err) = mmuav(&[
        "simulate",
        "--no-images",
        "--out",
        s(out),
        "--train",
        &train,
        "--val",
        "0",
        "--test",
        &test,
        "--seconds",
        &seconds,
        "--no-pad",
        "--seed",
        &seed,
    ]);
    assert!(ok, "{err}");
}

#[test]
fn report_of_the_real_sample_renders() {
    let d = tempfile::tempdir().unwrap();
    let (pred, trace, out) = (
        d.path().join("r.csv"),
        d.path().join("t.json"),
        d.path().join("report"),
    );
    let (ok, _, err) = mmuav(&[
        "run",
        "--data",
        s(&sample()),
        "--out",
        s(&pred),
        "--trace",
        s(&trace),
    ]);
    assert!(ok, "{err}");
    let (ok, stdout, err) = mmuav(&[
        "report",
        "--data",
        s(&sample()),
        "--pred",
        s(&pred),
        "--trace",
        s(&trace),
        "--out",
        s(&out),
    ]);
    assert!(ok, "{err}");
    assert!(stdout.contains("index.html"));
    assert!(
        assert_no_broken_references(&out) >= 3,
        "top view, altitude and detections at least"
    );
}

#[test]
fn report_of_a_simulated_split_renders_with_scores() {
    let d = tempfile::tempdir().unwrap();
    let sim = d.path().join("sim");
    simulate_unpadded(&sim, 0, 2, 4, 3);
    let pred = d.path().join("r.csv");
    let trace = d.path().join("t.json");
    let q = sim.join("test_timestamps.csv");
    let truth = sim.join("test_truth.csv");
    let (ok, _, err) = mmuav(&[
        "run",
        "--data",
        s(&sim.join("test")),
        "--timestamps",
        s(&q),
        "--out",
        s(&pred),
        "--trace",
        s(&trace),
    ]);
    assert!(ok, "{err}");
    let (ok, stdout, err) = mmuav(&["eval", "--pred", s(&pred), "--truth", s(&truth)]);
    assert!(ok, "{err}");
    assert!(
        stdout.contains("pose MSE") && stdout.contains("seq0002"),
        "{stdout}"
    );
    let ablation = d.path().join("ablation.json");
    let (ok, table, err) = mmuav(&["ablation", "--data", s(&sim), "--json", s(&ablation)]);
    assert!(ok, "{err}");
    let rows: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(&ablation).unwrap()).unwrap();
    // The header, then the public code, the report and the seven improvements, in the table
    // and the JSON.
    assert_eq!(rows.len(), 9, "{table}");
    assert_eq!(table.lines().count(), 1 + 9, "{table}");
    assert!(
        table.starts_with("stage") && table.contains("MSE m²"),
        "{table}"
    );
    assert_eq!(rows[0]["name"], "seed (the public code)");
    assert_eq!(rows[1]["name"], "report (formerly original)");
    assert_eq!(
        rows[8]["name"],
        "+ RTS smoother instead of the spline (full)"
    );
    for r in &rows {
        let name = r["name"].as_str().unwrap();
        assert!(table.contains(name), "{name} not in {table}");
        assert!(err.contains(&format!("{name}: MSE")), "{err}");
        let (mse, rmse) = (r["mse"].as_f64().unwrap(), r["rmse"].as_f64().unwrap());
        assert!((rmse * rmse - mse).abs() <= 1e-9 * mse.max(1.0), "{r}");
        for k in ["accuracy", "precision", "recall"] {
            assert!((0.0..=1.0).contains(&r[k].as_f64().unwrap()), "{k} of {r}");
        }
    }
    let out = d.path().join("report");
    let (ok, _, err) = mmuav(&[
        "report",
        "--data",
        s(&sim.join("test")),
        "--pred",
        s(&pred),
        "--truth",
        s(&truth),
        "--trace",
        s(&trace),
        "--ablation",
        s(&ablation),
        "--out",
        s(&out),
    ]);
    assert!(ok, "{err}");
    // Two sequences with truth: four plots each.
    assert!(assert_no_broken_references(&out) >= 8);
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("seq0001") && html.contains("seq0002"));
    assert!(
        html.contains("+ PointNet centre regression"),
        "ablation table"
    );
}

#[test]
fn help_says_where_the_type_comes_from_and_names_the_methods() {
    let (ok, stdout, err) = mmuav(&["--help"]);
    assert!(ok, "{err}");
    assert!(stdout.contains("lidar and radar"), "{stdout}");
    assert!(stdout.contains("fisheye camera images"), "{stdout}");
    assert!(!stdout.contains("not read yet"), "{stdout}");
    for m in ["seed", "report", "full"] {
        assert!(stdout.contains(m), "{m} in {stdout}");
    }
}

#[test]
fn stats_shows_real_and_simulated_side_by_side() {
    let d = tempfile::tempdir().unwrap();
    let sim = d.path().join("sim");
    let (ok, _, err) = mmuav(&[
        "simulate",
        "--no-images",
        "--out",
        s(&sim),
        "--train",
        "1",
        "--val",
        "0",
        "--test",
        "0",
        "--seconds",
        "2",
        "--flight",
        "easy",
    ]);
    assert!(ok, "{err}");
    let (ok, stdout, err) = mmuav(&["stats", s(&sample()), s(&sim.join("train"))]);
    assert!(ok, "{err}");
    let line = stdout
        .lines()
        .find(|l| l.trim_start().starts_with("rows stored"))
        .unwrap();
    assert_eq!(
        line.matches("..").count(),
        2 * 3 - 3,
        "one column per path in every section: {line}"
    );
    assert!(
        stdout.contains("3912/4190/4406"),
        "the real sample's Mid-360 points: {stdout}"
    );
}

#[test]
fn bad_input_gives_a_clear_error_not_a_panic() {
    let d = tempfile::tempdir().unwrap();
    let missing = d.path().join("nope");
    let (ok, _, err) = mmuav(&[
        "run",
        "--data",
        s(&missing),
        "--out",
        s(&d.path().join("r.csv")),
    ]);
    assert!(!ok);
    assert!(err.contains("nope") && !err.contains("panicked"), "{err}");
    let bad = d.path().join("bad.csv");
    std::fs::write(
        &bad,
        "Sequence,Timestamp,Position,Classification\nseq0001,abc,,\n",
    )
    .unwrap();
    let (ok, _, err) = mmuav(&["eval", "--pred", s(&bad), "--truth", s(&bad)]);
    assert!(!ok);
    assert!(err.contains("bad.csv") && err.contains("line 2"), "{err}");
}

/// The public code's method on the real sample: the built-in weights (the shipped ones) and
/// the `.pth` given by `--weights` write the same submission; `original` still names the
/// report's method; a foreign weights file is refused with its name.
#[test]
fn seed_method_runs_with_built_in_or_given_weights() {
    let d = tempfile::tempdir().unwrap();
    let reference = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/seed-reference/lstm_model.pth");
    // `mmuav run` on the real sample with `extra` arguments, into `out`.
    let run = |out: &str, extra: &[&str]| {
        let out = d.path().join(out);
        let data = sample();
        let mut args = vec!["run", "--data", s(&data), "--out", s(&out)];
        args.extend_from_slice(extra);
        let (ok, _, err) = mmuav(&args);
        (ok, err, std::fs::read_to_string(&out).unwrap_or_default())
    };
    let (ok, err, built_in) = run("built_in.csv", &["--method", "seed"]);
    assert!(ok, "{err}");
    let (ok, err, given) = run(
        "given.csv",
        &["--method", "seed", "--weights", s(&reference)],
    );
    assert!(ok, "{err}");
    assert_eq!(built_in, given);
    // 88 Mid-360 stems and the header; no fallback to the origin.
    assert_eq!(built_in.lines().count(), 89, "{built_in}");
    assert!(!err.contains("fallback"), "{err}");
    // The alias.
    let (ok, err, _) = run("report.csv", &["--method", "original"]);
    assert!(ok, "{err}");
    // Weights of another network.
    let junk = d.path().join("other.pth");
    std::fs::write(&junk, b"PK\x03\x04 not really").unwrap();
    let (ok, err, _) = run("x.csv", &["--method", "seed", "--weights", s(&junk)]);
    assert!(!ok);
    assert!(err.contains("other.pth"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// `train --method judge` refits the track judge alone: the models folder it writes holds the
/// built-in models' files unchanged, and a judge fitted on the new split; `--from` belongs to
/// that method only.
#[test]
fn train_method_judge_replaces_only_the_judge() {
    let d = tempfile::tempdir().unwrap();
    let sim = d.path().join("sim");
    simulate_unpadded(&sim, 4, 0, 5, 17);
    let models = d.path().join("m");
    let (ok, _, err) = mmuav(&[
        "train",
        "--method",
        "judge",
        "--data",
        s(&sim),
        "--models",
        s(&models),
    ]);
    assert!(ok, "{err}");
    assert!(
        err.contains("judge:") && err.contains("last-resort pass"),
        "{err}"
    );
    let shipped = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/default");
    for f in [
        "full/classifier.safetensors",
        "full/centre.safetensors",
        "uav_type.json",
    ] {
        assert_eq!(
            std::fs::read(models.join(f)).unwrap(),
            std::fs::read(shipped.join(f)).unwrap(),
            "{f}"
        );
    }
    let judge: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(models.join("full/judge.json")).unwrap())
            .unwrap();
    let shipped_judge: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(shipped.join("full/judge.json")).unwrap())
            .unwrap();
    assert_ne!(judge["weights"], shipped_judge["weights"]);
    assert!(judge["samples"].as_u64().unwrap() > 0);
    // The folder runs.
    let pred = d.path().join("r.csv");
    let (ok, _, err) = mmuav(&[
        "run",
        "--data",
        s(&sim.join("train")),
        "--models",
        s(&models),
        "--out",
        s(&pred),
    ]);
    assert!(ok, "{err}");
    let (ok, _, err) = mmuav(&[
        "train",
        "--data",
        s(&sim),
        "--models",
        s(&d.path().join("other")),
        "--from",
        s(&models),
    ]);
    assert!(!ok && err.contains("--from"), "{err}");
}
