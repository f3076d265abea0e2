//! Trajectory assembly: resample, complete, smooth, extrapolate, evaluate.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_core::{Point, Stamped, Timestamp};
use mmuav_smooth::assemble::{
    interpolate_linear, smooth_trajectory, CompletionMethod, LinearEnds, SmoothConfig, SmoothError,
    SmoothedTrajectory, SmoothingFactor,
};
use mmuav_smooth::extrapolate::Extrapolation;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const T0: i64 = 1_706_255_621_600_227;

fn ts(secs: f64) -> Timestamp {
    Timestamp::from_micros(T0 + (secs * 1e6).round() as i64)
}

/// A UAV circling and climbing: radius 8 m, 0.3 rad/s, climbing 0.4 m/s.
fn truth(t: f64) -> Point {
    Point::new(
        8.0 * (0.3 * t).cos() + 2.0,
        8.0 * (0.3 * t).sin() - 1.0,
        10.0 + 0.4 * t,
    )
}

/// Samples at ~10 Hz with jitter, σ = 0.1 m noise, and two gaps (3.0-4.5 s and 9-10 s).
fn gappy_track(seed: u64) -> Vec<Stamped<Point>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 0.1).unwrap();
    let mut out = Vec::new();
    for i in 0..150 {
        let t = i as f64 * 0.1 + rng.random_range(-0.02..0.02);
        if (3.0..4.5).contains(&t) || (9.0..10.0).contains(&t) {
            continue;
        }
        let p = truth(t);
        let n = Point::new(
            noise.sample(&mut rng),
            noise.sample(&mut rng),
            noise.sample(&mut rng),
        );
        out.push(Stamped::new(ts(t), Point::from(p.coords + n.coords)));
    }
    out
}

fn configs() -> Vec<(&'static str, SmoothConfig)> {
    let linear_fill = SmoothConfig {
        completion: CompletionMethod::Linear,
        ..SmoothConfig::default()
    };
    let ar_ends = SmoothConfig {
        extrapolation: Extrapolation::Ar,
        ..SmoothConfig::default()
    };
    let hold = SmoothConfig {
        extrapolation: Extrapolation::Hold,
        ..SmoothConfig::default()
    };
    vec![
        ("default", SmoothConfig::default()),
        ("original", SmoothConfig::original()),
        ("linear_fill", linear_fill),
        ("ar_ends", ar_ends),
        ("hold", hold),
    ]
}

#[test]
fn every_query_gets_a_finite_position() {
    let track = gappy_track(1);
    let first = track[0].t;
    let mut queries: Vec<Timestamp> = (-30..180).map(|i| ts(i as f64 * 0.1 - 0.05)).collect();
    queries.push(first);
    queries.push(track[track.len() - 1].t);
    queries.reverse(); // any order
    for (name, cfg) in configs() {
        let out = smooth_trajectory(&track, &queries, &cfg).unwrap();
        assert_eq!(out.len(), queries.len());
        assert!(
            out.iter().all(|p| p.coords.iter().all(|v| v.is_finite())),
            "{name}: non-finite output"
        );
    }
}

#[test]
fn inside_queries_are_within_the_noise() {
    let track = gappy_track(2);
    // Query times in observed stretches (between samples).
    let queries: Vec<Timestamp> = (5..140)
        .map(|i| i as f64 * 0.1 + 0.037)
        .filter(|t| !(2.9..4.6).contains(t) && !(8.9..10.1).contains(t))
        .map(ts)
        .collect();
    for (name, cfg) in configs() {
        let out = smooth_trajectory(&track, &queries, &cfg).unwrap();
        let mut sq = 0.0;
        let mut worst: f64 = 0.0;
        for (q, p) in queries.iter().zip(&out) {
            let e = (p - truth(q.secs_since(ts(0.0)))).norm();
            sq += e * e;
            worst = worst.max(e);
        }
        let rmse = (sq / out.len() as f64).sqrt();
        println!("{name}: inside rmse {rmse:.4} m, worst {worst:.4} m");
        // 3-D noise has rms sqrt(3) * 0.1 = 0.17 m; the smoother must not exceed it.
        assert!(rmse < 0.17, "{name}: rmse {rmse}");
        assert!(worst < 0.5, "{name}: worst {worst}");
    }
    // The improved smoother actually removes noise.
    let out = smooth_trajectory(&track, &queries, &SmoothConfig::default()).unwrap();
    let rmse = (queries
        .iter()
        .zip(&out)
        .map(|(q, p)| (p - truth(q.secs_since(ts(0.0)))).norm_squared())
        .sum::<f64>()
        / out.len() as f64)
        .sqrt();
    assert!(rmse < 0.1, "default rmse {rmse}");
}

#[test]
fn gaps_are_completed_close_to_the_truth() {
    let track = gappy_track(3);
    let fit = SmoothedTrajectory::fit(&track, &SmoothConfig::default()).unwrap();
    let grid = fit.grid();
    assert!(
        grid.observed.iter().any(|o| !o),
        "the gaps leave nodes to complete"
    );
    for i in 0..15 {
        let t = 3.1 + i as f64 * 0.09;
        let e = (fit.position(ts(t)) - truth(t)).norm();
        assert!(e < 0.6, "gap t = {t}: error {e}");
    }
}

#[test]
fn deterministic() {
    let track = gappy_track(4);
    let queries: Vec<Timestamp> = (-20..170).map(|i| ts(i as f64 * 0.1)).collect();
    for (_, cfg) in configs() {
        let a = smooth_trajectory(&track, &queries, &cfg).unwrap();
        let b = smooth_trajectory(&track, &queries, &cfg).unwrap();
        assert_eq!(a, b);
    }
}

#[test]
fn improved_ends_beat_the_original_on_a_stopping_uav() {
    // 6 m/s along x, decelerating from t = 6 s to a hover at t = 9 s; last seen at t = 8 s.
    let x = |t: f64| {
        if t <= 6.0 {
            6.0 * t
        } else if t <= 9.0 {
            let u = t - 6.0;
            36.0 + 6.0 * u - u * u
        } else {
            45.0
        }
    };
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let noise = Normal::new(0.0, 0.1).unwrap();
    let track: Vec<Stamped<Point>> = (0..=80)
        .map(|i| {
            let t = i as f64 * 0.1;
            Stamped::new(
                ts(t),
                Point::new(
                    x(t) + noise.sample(&mut rng),
                    5.0 + noise.sample(&mut rng),
                    15.0,
                ),
            )
        })
        .collect();
    let q = [ts(13.0)];
    let want = Point::new(45.0, 5.0, 15.0);
    let e_new = (smooth_trajectory(&track, &q, &SmoothConfig::default()).unwrap()[0] - want).norm();
    let e_old =
        (smooth_trajectory(&track, &q, &SmoothConfig::original()).unwrap()[0] - want).norm();
    println!(
        "stopping UAV, 5 s after the last detection: improved {e_new:.3} m, original {e_old:.3} m"
    );
    assert!(e_new < e_old, "improved {e_new} vs original {e_old}");
    assert!(e_new < 3.0, "improved error {e_new}");
}

#[test]
fn degenerate_inputs() {
    let cfg = SmoothConfig::default();
    let q = [ts(0.0), ts(1.0), ts(-1.0)];
    assert_eq!(smooth_trajectory(&[], &q, &cfg), Err(SmoothError::Empty));
    let one = [Stamped::new(ts(0.5), Point::new(1.0, 2.0, 3.0))];
    let out = smooth_trajectory(&one, &q, &cfg).unwrap();
    assert!(out.iter().all(|p| *p == Point::new(1.0, 2.0, 3.0)));
    // Two samples: a straight line inside, finite outside.
    let two = [
        Stamped::new(ts(0.0), Point::new(0.0, 0.0, 0.0)),
        Stamped::new(ts(2.0), Point::new(2.0, 4.0, 0.0)),
    ];
    let out = smooth_trajectory(&two, &[ts(1.0), ts(5.0), ts(-5.0)], &cfg).unwrap();
    assert!(
        (out[0] - Point::new(1.0, 2.0, 0.0)).norm() < 1e-9,
        "{:?}",
        out[0]
    );
    assert!(out.iter().all(|p| p.coords.iter().all(|v| v.is_finite())));
    // Duplicate timestamps are averaged.
    let dup = [
        Stamped::new(ts(0.0), Point::new(0.0, 0.0, 0.0)),
        Stamped::new(ts(0.0), Point::new(2.0, 0.0, 0.0)),
        Stamped::new(ts(1.0), Point::new(1.0, 0.0, 0.0)),
    ];
    let out = smooth_trajectory(&dup, &[ts(0.0)], &cfg).unwrap();
    assert!((out[0].x - 1.0).abs() < 1e-9);
    // Descending times and NaN are errors.
    let desc = [two[1].clone(), two[0].clone()];
    assert_eq!(
        smooth_trajectory(&desc, &q, &cfg),
        Err(SmoothError::NotAscending(1))
    );
    let nan = [Stamped::new(ts(0.0), Point::new(f64::NAN, 0.0, 0.0))];
    assert_eq!(
        smooth_trajectory(&nan, &q, &cfg),
        Err(SmoothError::NonFinite(0))
    );
    // Bad configuration.
    let bad = SmoothConfig {
        grid_hz: 0.0,
        ..SmoothConfig::default()
    };
    assert!(matches!(
        smooth_trajectory(&two, &q, &bad),
        Err(SmoothError::BadConfig(_))
    ));
    // No queries.
    assert!(smooth_trajectory(&two, &[], &cfg).unwrap().is_empty());
}

#[test]
fn original_settings_and_serde() {
    let o = SmoothConfig::original();
    assert_eq!(o.smoothing.factor, SmoothingFactor::Absolute(0.5));
    assert_eq!(o.extrapolation, Extrapolation::Linear);
    assert_eq!(o.completion, CompletionMethod::Ar3);
    for cfg in [SmoothConfig::default(), o] {
        let text = serde_json::to_string(&cfg).unwrap();
        let back: SmoothConfig = serde_json::from_str(&text).unwrap();
        assert_eq!(back, cfg);
    }
    // Missing fields take the defaults.
    let partial: SmoothConfig = serde_json::from_str(r#"{"grid_hz": 20.0}"#).unwrap();
    assert_eq!(partial.grid_hz, 20.0);
    assert_eq!(partial.extrapolation, SmoothConfig::default().extrapolation);
}

#[test]
fn linear_interpolation_utility() {
    let track = [
        Stamped::new(ts(0.0), Point::new(0.0, 0.0, 0.0)),
        Stamped::new(ts(1.0), Point::new(1.0, 2.0, 0.0)),
        Stamped::new(ts(3.0), Point::new(3.0, 2.0, 4.0)),
    ];
    let queries = [ts(0.5), ts(2.0), ts(-1.0), ts(9.0), ts(1.0)];
    let out = interpolate_linear(&track, &queries, LinearEnds::Hold).unwrap();
    assert!((out[0] - Point::new(0.5, 1.0, 0.0)).norm() < 1e-12);
    assert!((out[1] - Point::new(2.0, 2.0, 2.0)).norm() < 1e-12);
    assert_eq!(out[2], track[0].value);
    assert_eq!(out[3], track[2].value);
    assert_eq!(out[4], track[1].value);
    assert_eq!(
        interpolate_linear(&[], &[ts(0.0)], LinearEnds::Hold),
        Err(SmoothError::Empty)
    );
    // Extended ends follow the first and last segments; inside, the same answer.
    let ext = interpolate_linear(&track, &queries, LinearEnds::Extend).unwrap();
    assert_eq!(ext[0], out[0]);
    assert_eq!(ext[1], out[1]);
    assert!((ext[2] - Point::new(-1.0, -2.0, 0.0)).norm() < 1e-12);
    assert!((ext[3] - Point::new(9.0, 2.0, 16.0)).norm() < 1e-12);
    // One sample: held either way.
    let one = interpolate_linear(&track[..1], &[ts(5.0)], LinearEnds::Extend).unwrap();
    assert_eq!(one[0], track[0].value);
}
