//! A synthetic report input shared by the integration tests: two sequences (one with truth,
//! one without) and detections from the rig's three sensors, with clutter the tracker rejected.

use mmuav_report::{
    AblationRow, ReportInput, Scores, SensorDetection, SequenceReport, SequenceScores, TimedPoint,
};

/// Deterministic pseudo-noise in [-1, 1].
fn wobble(i: i64, k: f64) -> f64 {
    ((i as f64) * k).sin() * ((i as f64) * k * 0.37 + 1.3).cos()
}

fn flight(t0: i64, n: i64, radius: f64, height: f64) -> Vec<TimedPoint> {
    (0..n)
        .map(|i| {
            let s = i as f64 / 10.0;
            let a = s * 0.12;
            TimedPoint::new(
                t0 + i * 100_000,
                radius * a.cos() + 8.0,
                radius * 0.6 * (2.0 * a).sin(),
                height + 6.0 * (s * 0.2).sin(),
            )
        })
        .collect()
}

fn detections(track: &[TimedPoint]) -> Vec<SensorDetection> {
    let mut out = Vec::new();
    for (i, p) in track.iter().enumerate() {
        let i = i as i64;
        let det = |sensor: &str, k: f64, s: f64, used: bool| SensorDetection {
            t_us: p.t_us + 3_000,
            x: p.x + s * wobble(i, k),
            y: p.y + s * wobble(i, k + 0.7),
            z: p.z + s * wobble(i, k + 1.9),
            sensor: sensor.to_string(),
            score: 0.9,
            used,
        };
        if i % 3 != 0 {
            out.push(det("mid360", 0.9, 0.4, true));
        }
        if p.z > 22.0 {
            out.push(det("avia", 1.3, 0.2, true));
        }
        if i % 2 == 0 {
            out.push(det("radar", 2.1, 1.2, i % 10 != 0));
        }
        if i % 17 == 0 {
            // Clutter: a bird or a tree the tracker rejected.
            out.push(SensorDetection {
                t_us: p.t_us,
                x: -20.0 + 3.0 * wobble(i, 0.3),
                y: 15.0 + 4.0 * wobble(i, 0.5),
                z: 4.0 + wobble(i, 0.1),
                sensor: "mid360".into(),
                score: 0.2,
                used: false,
            });
        }
    }
    out
}

pub fn synthetic_input() -> ReportInput {
    let t0 = 1_700_000_000_000_000;
    let truth = flight(t0, 300, 40.0, 20.0);
    let estimate: Vec<TimedPoint> = truth
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let i = i as i64;
            // A lost track from 14 s to 17 s drifting away, noise elsewhere.
            let drift = if (140..170).contains(&i) {
                0.25 * (i - 140) as f64
            } else {
                0.0
            };
            TimedPoint::new(
                p.t_us,
                p.x + 0.3 * wobble(i, 0.77) + drift,
                p.y + 0.3 * wobble(i, 1.17),
                p.z + 0.2 * wobble(i, 0.57) + 0.3 * drift,
            )
        })
        .collect();
    let seq_a = SequenceReport {
        name: "seq0001 <sim>".into(),
        detections: detections(&truth),
        estimate,
        truth,
        class_pred: Some("Mavic3".into()),
        class_truth: Some("Mavic3".into()),
        type_vote: None,
    };
    let real = flight(t0 + 500_000_000, 200, 25.0, 28.0);
    let seq_b = SequenceReport {
        name: "real_0042 (no truth)".into(),
        detections: detections(&real),
        estimate: real,
        truth: Vec::new(),
        class_pred: Some("Phantom4".into()),
        class_truth: None,
        type_vote: None,
    };
    ReportInput {
        title: "mmuav results: /data/sim/test".into(),
        sequences: vec![seq_a, seq_b],
        scores: Some(Scores {
            mse: 1.234,
            rmse: 1.111,
            accuracy: 1.0,
            rows: 300,
            missing: 0,
            per_sequence: vec![SequenceScores {
                sequence: "seq0001 <sim>".into(),
                rows: 300,
                missing: 0,
                mse: 1.234,
                rmse: 1.111,
                max_error: 8.1,
                accuracy: 1.0,
            }],
        }),
        ablation: vec![
            AblationRow {
                name: "full (lidar + radar + smoother)".into(),
                mse: 1.234,
                rmse: 1.111,
                precision: Some(0.97),
                recall: Some(0.93),
                ms_per_seq: Some(41.5),
            },
            AblationRow {
                name: "no radar".into(),
                mse: 2.5,
                rmse: 1.58,
                precision: Some(0.95),
                recall: Some(0.81),
                ms_per_seq: Some(33.0),
            },
            AblationRow {
                name: "no smoother".into(),
                mse: 3.9,
                rmse: 1.97,
                precision: None,
                recall: None,
                ms_per_seq: None,
            },
        ],
        notes: vec![
            "method: multi-sensor Kalman tracker + RTS smoother".into(),
            "models: classifier v3 (mmuav-learn)".into(),
            "timings: 41.5 ms per sequence on 2 cores".into(),
        ],
    }
}
