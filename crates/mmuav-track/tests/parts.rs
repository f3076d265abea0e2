//! The tracker is built from its parts: swapping one for a real alternative changes what the
//! tracker does and it still tracks.
#![allow(clippy::field_reassign_with_default)]
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

mod common;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use mmuav_core::{Detection, Sensor};
use mmuav_track::{
    retain_appended, Candidates, DataAssociator, GatingHypothesiser, GaussianState,
    GreedyAssociator, Hypothesis, Hypothesiser, HysteresisHypothesiser, SensorNoise, Track,
    TrackError, Tracker, TrackerConfig, Updater,
};

/// Delegates to an associator and counts its calls.
struct Counting<A> {
    inner: A,
    calls: Arc<AtomicUsize>,
}

impl<A: DataAssociator> DataAssociator for Counting<A> {
    fn associate(
        &mut self,
        n_tracks: usize,
        n_detections: usize,
        hypotheses: &[Hypothesis],
        miss_cost: f64,
        out: &mut Vec<Option<usize>>,
    ) -> Result<(), TrackError> {
        self.calls.fetch_add(1, Ordering::Relaxed);
        self.inner
            .associate(n_tracks, n_detections, hypotheses, miss_cost, out)
    }
}

fn lidar_config() -> TrackerConfig {
    let mut cfg = TrackerConfig::default();
    cfg.sensors.lidar360 = SensorNoise::isotropic(0.05);
    cfg
}

#[test]
fn greedy_association_keeps_crossing_identities() {
    let dets = common::crossing_detections(5);
    let calls = Arc::new(AtomicUsize::new(0));
    let mut tracker = Tracker::new(lidar_config())
        .unwrap()
        .with_associator(Box::new(Counting {
            inner: GreedyAssociator::new(),
            calls: Arc::clone(&calls),
        }));
    tracker.process(&dets).unwrap();
    // The swapped part ran once per scan (one scan per 10 Hz message).
    assert_eq!(calls.load(Ordering::Relaxed), 100);
    assert_eq!(tracker.stats().scans, 100);
    common::assert_crossing_identities(&tracker.into_tracks());
}

/// A hypothesiser for a tracker that must ignore one sensor: the gating hypothesiser on the
/// other sensors' detections only.
struct IgnoreSensor {
    inner: GatingHypothesiser,
    ignored: Sensor,
}

impl Hypothesiser for IgnoreSensor {
    fn hypothesise(
        &self,
        updater: &dyn Updater,
        track_index: usize,
        track: &Track,
        predicted: &GaussianState,
        candidates: &Candidates<'_>,
        out: &mut Vec<Hypothesis>,
    ) {
        let first = out.len();
        self.inner
            .hypothesise(updater, track_index, track, predicted, candidates, out);
        retain_appended(out, first, |h| {
            candidates.detections[h.detection].sensor != self.ignored
        });
    }
    fn miss_cost(&self) -> f64 {
        self.inner.miss_cost()
    }
    fn hit_score(&self, log_likelihood: f64, detection_score: f64, clutter_density: f64) -> f64 {
        self.inner
            .hit_score(log_likelihood, detection_score, clutter_density)
    }
    fn miss_score(&self) -> f64 {
        self.inner.miss_score()
    }
    fn birth_score(&self, detection_score: f64) -> f64 {
        self.inner.birth_score(detection_score)
    }
}

/// Target A seen by the Mid-360, target B by the Avia, at the same times.
fn two_sensor_detections() -> Vec<Detection> {
    common::crossing_detections(9)
        .into_iter()
        .map(|mut d| {
            let ts = d.t.micros() as f64 / 1e6;
            if (d.position - common::crossing_b(ts)).norm() < 0.5 && ts < 4.0 {
                d.sensor = Sensor::Avia;
            }
            d
        })
        .collect()
}

#[test]
fn a_swapped_hypothesiser_decides_which_detections_update_tracks() {
    let dets = two_sensor_detections();
    let mut cfg = lidar_config();
    cfg.sensors.avia = SensorNoise::isotropic(0.05);
    let gating = GatingHypothesiser::new(cfg.gate, cfg.score);
    let mut tracker = Tracker::new(cfg.clone())
        .unwrap()
        .with_hypothesiser(Box::new(IgnoreSensor {
            inner: gating,
            ignored: Sensor::Avia,
        }));
    tracker.process(&dets).unwrap();
    let tracks = tracker.into_tracks();
    // No confirmed track was ever updated by an Avia detection: each Avia detection either
    // started a track (its first step) or was left out.
    for t in tracks.iter().filter(|t| t.is_confirmed()) {
        let avia_updates = t.steps()[1..]
            .iter()
            .filter(|s| {
                matches!(
                    s.kind,
                    mmuav_track::StepKind::Hit {
                        sensor: Sensor::Avia,
                        ..
                    }
                )
            })
            .count();
        assert_eq!(avia_updates, 0, "track {:?} took Avia detections", t.id());
    }
    // With the default hypothesiser, B's Avia detections update one track.
    let plain = mmuav_track::track_detections(cfg, &dets).unwrap();
    assert!(plain.iter().any(|t| t
        .steps()
        .iter()
        .filter(|s| matches!(
            s.kind,
            mmuav_track::StepKind::Hit {
                sensor: Sensor::Avia,
                ..
            }
        ))
        .count()
        > 10));
}

#[test]
fn hysteresis_wraps_any_hypothesiser() {
    // Only detections scoring >= 0.5 may start or update a tentative track; all our
    // detections score 1.0, so the wrapped tracker tracks exactly as the plain one.
    let dets = common::crossing_detections(5);
    let cfg = lidar_config();
    let wrapped = HysteresisHypothesiser {
        inner: GatingHypothesiser::new(cfg.gate, cfg.score),
        birth_score: 0.5,
        continuation_score: 0.0,
    };
    let mut tracker = Tracker::new(cfg.clone())
        .unwrap()
        .with_hypothesiser(Box::new(wrapped));
    tracker.process(&dets).unwrap();
    let a = tracker.into_tracks();
    common::assert_crossing_identities(&a);
    let b = mmuav_track::track_detections(cfg, &dets).unwrap();
    assert_eq!(a, b);
}
