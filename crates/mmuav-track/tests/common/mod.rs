//! Shared helpers of the integration tests: seeded Gaussian noise and detection builders.
#![allow(dead_code)]

use mmuav_core::{Detection, Modality, Point, Timestamp};
use mmuav_track::Track;
use rand::Rng;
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

pub fn det(t_us: i64, p: Point, sensor: Modality) -> Detection {
    Detection {
        t: Timestamp::from_micros(t_us),
        position: p,
        sensor,
        score: 1.0,
        // A radar detection here is one noisy return (its noise is not a mean's).
        n_points: if sensor == Modality::Radar { 1 } else { 5 },
    }
}

pub fn secs(t: Timestamp) -> f64 {
    t.micros() as f64 / 1e6
}

/// Hit measurements of a track with their times.
pub fn hit_measurements(t: &Track) -> Vec<(Timestamp, Point)> {
    t.steps
        .iter()
        .filter_map(|s| match s.kind {
            mmuav_track::StepKind::Hit { measurement, .. } => Some((s.t, measurement)),
            mmuav_track::StepKind::Miss => None,
        })
        .collect()
}
