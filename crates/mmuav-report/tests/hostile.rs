//! Hostile values must not hang or break the report: positions near `f64::MAX` (finite) once
//! made a plot's axis computation loop forever. Each report runs in a thread with a deadline.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::sync::mpsc;
use std::time::Duration;

use mmuav_report::{write_report, ReportInput, SensorDetection, SequenceReport, TimedPoint};

const T0: i64 = 1_700_000_000_000_000;

/// A short straight flight, 10 points 0.1 s apart.
fn flight(dx: f64) -> Vec<TimedPoint> {
    (0..10)
        .map(|i| TimedPoint::new(T0 + i * 100_000, 10.0 + dx + i as f64, 5.0, 20.0))
        .collect()
}

fn det(t_us: i64, x: f64, y: f64, z: f64) -> SensorDetection {
    SensorDetection {
        t_us,
        x,
        y,
        z,
        sensor: "radar".into(),
        score: 1.0,
        used: true,
    }
}

/// Writes the report in a thread; fails unless it returns within a few seconds. Returns the
/// page and the summary's warnings.
fn report_within_deadline(seq: SequenceReport) -> (String, Vec<String>, Vec<String>) {
    let input = ReportInput {
        title: "hostile".into(),
        sequences: vec![seq],
        ..Default::default()
    };
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let dir = tempfile::tempdir().unwrap();
        let s = write_report(&input, dir.path()).unwrap();
        let page = std::fs::read_to_string(&s.index).unwrap();
        let svgs = s
            .plots
            .iter()
            .map(|p| std::fs::read_to_string(p).unwrap())
            .collect();
        let _ = tx.send((page, s.warnings, svgs));
    });
    rx.recv_timeout(Duration::from_secs(10))
        .expect("the report did not finish within 10 s")
}

fn check(seq: SequenceReport, left_out: usize) {
    let (page, warnings, svgs) = report_within_deadline(seq);
    let what = if left_out == 1 { "point" } else { "points" };
    let note = format!("{left_out} {what} beyond ±1000000 m left out");
    assert_eq!(page.matches(&note).count(), 1, "{note:?} not on the page");
    assert!(warnings.iter().any(|w| w.contains(&note)), "{warnings:?}");
    let caption = format!("{left_out} implausible {what} left out");
    assert!(!svgs.is_empty());
    for svg in &svgs {
        assert!(svg.trim_end().ends_with("</svg>"));
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
        assert!(svg.contains(&caption), "plot caption lacks {caption:?}");
    }
}

#[test]
fn a_huge_estimate_point_does_not_hang_the_report() {
    let mut estimate = flight(0.3);
    estimate[4].x = 1.79e308;
    check(
        SequenceReport {
            name: "huge-estimate".into(),
            estimate,
            truth: flight(0.0),
            ..Default::default()
        },
        1,
    );
}

#[test]
fn a_huge_true_position_does_not_hang_the_report() {
    let mut truth = flight(0.0);
    truth[2].y = -1.7e308;
    truth[7].z = 1e300;
    check(
        SequenceReport {
            name: "huge-truth".into(),
            estimate: flight(0.3),
            truth,
            ..Default::default()
        },
        2,
    );
}

/// Estimate and truth both far, but finite: an error near f64::MAX once set the error plot's
/// range; and huge detections without a trajectory set the top view's.
#[test]
fn huge_errors_altitudes_and_detections_do_not_hang_the_report() {
    let far = |v: f64| {
        (0..5)
            .map(|i| TimedPoint::new(T0 + i * 100_000, 0.0, 0.0, v))
            .collect::<Vec<_>>()
    };
    check(
        SequenceReport {
            name: "far".into(),
            estimate: far(1e308),
            truth: far(-1e308),
            detections: vec![det(T0, 1.7e308, 0.0, 1.0), det(T0 + 1, 3.0, 4.0, 5.0)],
            ..Default::default()
        },
        11,
    );
    check(
        SequenceReport {
            name: "far-detections".into(),
            detections: vec![
                det(T0, f64::MAX, f64::MAX, f64::MAX),
                det(T0 + 1, -f64::MAX, 2e6, 0.0),
                det(T0 + 2, 3.0, 4.0, 5.0),
            ],
            ..Default::default()
        },
        2,
    );
}

/// Points just inside the bound stay; just outside are left out. Times at the ends of `i64`.
#[test]
fn the_bound_is_inclusive_and_extreme_times_are_fine() {
    let mut truth = flight(0.0);
    truth[0].x = 1e6;
    truth[1].x = -1e6;
    truth[2].x = 1.000_001e6;
    truth[3].t_us = i64::MIN;
    truth[4].t_us = i64::MAX;
    let (page, _, svgs) = report_within_deadline(SequenceReport {
        name: "edge".into(),
        estimate: flight(0.3),
        truth,
        ..Default::default()
    });
    assert!(page.contains("9 truth points"), "{page}");
    assert!(page.contains("1 point beyond ±1000000 m left out"));
    assert!(svgs.iter().all(|s| s.trim_end().ends_with("</svg>")));
}
