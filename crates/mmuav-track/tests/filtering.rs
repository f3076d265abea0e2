//! Long constant-velocity target with noisy measurements through the full tracker: the
//! filtered error is below the measurement error, the covariance converges, and RTS
//! smoothing lowers the error further.
// Test and tool code: a panic is the report.
#![allow(clippy::unwrap_used, clippy::expect_used)]
// Tests tweak one or two fields of a default config at a time.
#![allow(clippy::field_reassign_with_default)]

mod common;

use common::{det, normal, secs};
use mmuav_core::{Point, Sensor};
use mmuav_track::{PointKind, SensorNoise, SensorNoiseConfig, Smoother, Tracker, TrackerConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn truth(t: f64) -> Point {
    Point::new(5.0 + 3.0 * t, -2.0 - 1.0 * t, 20.0 + 0.5 * t)
}

#[test]
fn filter_beats_measurements_and_rts_beats_filter() {
    let sigma = 0.3;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut cfg = TrackerConfig::default();
    cfg.motion.q = 0.01;
    cfg.sensors = SensorNoiseConfig::uniform(SensorNoise::isotropic(sigma));
    let n = 400;
    let mut dets = Vec::new();
    for k in 0..n {
        let t_us = 1_000_000 + k * 100_000;
        let p = truth(t_us as f64 / 1e6);
        let z = Point::new(
            p.x + sigma * normal(&mut rng),
            p.y + sigma * normal(&mut rng),
            p.z + sigma * normal(&mut rng),
        );
        dets.push(det(t_us, z, Sensor::Avia));
    }
    let mut tracker = Tracker::new(cfg).unwrap();
    tracker.process(&dets).unwrap();
    let smoother = tracker.smoother();
    let tracks = tracker.into_tracks();
    assert_eq!(tracks.len(), 1, "one target, one track");
    let track = &tracks[0];
    assert_eq!(track.hits() as usize, dets.len());
    assert!(track.is_confirmed());

    // Errors after a burn-in of 5 s, and before the end for the smoother's sake.
    let smoothed = smoother.smooth(track.steps()).unwrap();
    let (mut raw, mut filt, mut smooth, mut count) = (0.0, 0.0, 0.0, 0.0);
    for (k, (step, s)) in track.steps().iter().zip(&smoothed).enumerate() {
        if !(50..n as usize - 50).contains(&k) {
            continue;
        }
        let p = truth(secs(step.t));
        raw += (dets[k].position - p).norm_squared();
        filt += (step.filtered.position() - p).norm_squared();
        smooth += (s.position() - p).norm_squared();
        count += 1.0;
    }
    let (raw, filt, smooth) = (
        (raw / count).sqrt(),
        (filt / count).sqrt(),
        (smooth / count).sqrt(),
    );
    assert!(filt < 0.5 * raw, "filtered {filt} vs raw {raw}");
    assert!(smooth < 0.8 * filt, "smoothed {smooth} vs filtered {filt}");

    // Covariance converges: the last two posteriors are nearly equal, and the steady-state
    // position variance is well below the measurement variance.
    let p1 = &track.steps()[n as usize - 1].filtered.covariance;
    let p0 = &track.steps()[n as usize - 2].filtered.covariance;
    assert!((p1 - p0).norm() < 1e-3 * p1.norm());
    assert!(p1[(0, 0)] < 0.25 * sigma * sigma);
    // Velocity converged to the truth (3, -1, 0.5).
    let v = track.steps()[n as usize - 1].filtered.velocity();
    assert!(
        (v - mmuav_core::Vec3::new(3.0, -1.0, 0.5)).norm() < 0.2,
        "{v}"
    );

    // Smoothed points keep the hit kinds.
    let pts = smoother.smooth_points(track.steps()).unwrap();
    assert_eq!(pts.len(), track.steps().len());
    assert!(pts.iter().all(|p| p.kind == PointKind::Hit(Sensor::Avia)));
}

/// The mean of n radar returns: the polar part of the noise divided by n, the floor kept.
#[test]
fn radar_noise_of_a_mean_of_returns() {
    use mmuav_track::MeasurementModel;
    let noise = mmuav_track::SensorNoise::radar_default();
    let floor = match &noise {
        mmuav_track::SensorNoise::Polar { floor_variance, .. } => *floor_variance,
        _ => unreachable!(),
    };
    let z = Point::new(-90.0, 50.0, 25.0);
    let one = noise.covariance(&z);
    let four = noise.covariance_of_mean(&z, 4);
    let id = mmuav_track::MeasMatrix::identity();
    let expect = (one - id * floor) / 4.0 + id * floor;
    assert!((four - expect).norm() < 1e-9 * one.norm());
    assert_eq!(noise.covariance_of_mean(&z, 0), one);

    // The tracker uses it for radar detections (n_points), not for the lidars'.
    let cfg = mmuav_track::SensorNoiseConfig::default();
    let mut d = det(0, z, Sensor::Radar);
    d.n_points = 4;
    assert!((cfg.noise(&d) - four).norm() < 1e-12);
    let mut l = det(0, z, Sensor::Avia);
    l.n_points = 40;
    assert_eq!(cfg.noise(&l), cfg.avia.covariance(&z));
}
