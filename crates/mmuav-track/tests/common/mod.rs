//! Shared helpers of the integration tests: seeded Gaussian noise and detection builders.
#![allow(dead_code)]

use mmuav_core::{Detection, Point, Sensor, Timestamp};
use mmuav_track::{Track, Tracker, TrackerConfig, TrajectoryPicker};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Standard normal sample (Box–Muller).
pub fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

pub fn noisy(rng: &mut ChaCha8Rng, p: Point, sigma: f64) -> Point {
    Point::new(
        p.x + sigma * normal(rng),
        p.y + sigma * normal(rng),
        p.z + sigma * normal(rng),
    )
}

pub fn det(t_us: i64, p: Point, sensor: Sensor) -> Detection {
    Detection {
        t: Timestamp::from_micros(t_us),
        position: p,
        sensor,
        score: 1.0,
        // A radar detection here is one noisy return (its noise is not a mean's).
        n_points: if sensor == Sensor::Radar { 1 } else { 5 },
    }
}

pub fn secs(t: Timestamp) -> f64 {
    t.micros() as f64 / 1e6
}

/// Hit measurements of a track with their times.
pub fn hit_measurements(t: &Track) -> Vec<(Timestamp, Point)> {
    t.steps()
        .iter()
        .filter_map(|s| match s.kind {
            mmuav_track::StepKind::Hit { measurement, .. } => Some((s.t, measurement)),
            mmuav_track::StepKind::Miss => None,
        })
        .collect()
}

/// The trajectory picker of a tracker with `cfg` (its predictor, selection and stitching).
pub fn picker(cfg: &TrackerConfig) -> TrajectoryPicker {
    Tracker::new(cfg.clone()).unwrap().picker()
}

/// Crossing target A (along +x): both targets are at (0, 0, 30) at t = 5 s.
pub fn crossing_a(t: f64) -> Point {
    Point::new(-20.0 + 4.0 * t, 0.0, 30.0)
}

/// Crossing target B (along +y).
pub fn crossing_b(t: f64) -> Point {
    Point::new(0.0, -20.0 + 4.0 * t, 30.0)
}

/// 10 s of both crossing targets at 10 Hz, 5 cm lidar noise.
pub fn crossing_detections(seed: u64) -> Vec<Detection> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut dets = Vec::new();
    for k in 0..100 {
        let t = k * 100_000;
        let ts = t as f64 / 1e6;
        // Order within the scan alternates so that index order cannot carry identity.
        let (first, second) = if k % 2 == 0 {
            (crossing_a(ts), crossing_b(ts))
        } else {
            (crossing_b(ts), crossing_a(ts))
        };
        dets.push(det(t, noisy(&mut rng, first, 0.05), Sensor::Lidar360));
        dets.push(det(t, noisy(&mut rng, second, 0.05), Sensor::Lidar360));
    }
    dets
}

/// Exactly two confirmed tracks, each with every detection of one target.
pub fn assert_crossing_identities(tracks: &[Track]) {
    let confirmed: Vec<&Track> = tracks.iter().filter(|t| t.is_confirmed()).collect();
    assert_eq!(confirmed.len(), 2, "exactly two tracks");
    for tr in confirmed {
        assert_eq!(tr.hits(), 100, "track {:?} lost detections", tr.id());
        let hits = hit_measurements(tr);
        let (t0, p0) = hits[0];
        let is_a = (p0 - crossing_a(secs(t0))).norm() < 0.5;
        for (t, p) in hits {
            let truth = if is_a {
                crossing_a(secs(t))
            } else {
                crossing_b(secs(t))
            };
            assert!(
                (p - truth).norm() < 0.5,
                "track {:?} swapped at {t}: {p} vs {truth}",
                tr.id()
            );
        }
    }
}
