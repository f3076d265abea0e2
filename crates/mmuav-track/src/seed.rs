//! The public code's tracker loop: Stone Soup's tutorial tracker as the challenge winner's
//! `fusion_tracking.py` runs it (`../shared/docs/seed-method.md`, § 4), built from this
//! crate's parts.
//!
//! Per frame with detections:
//! 1. every live track is predicted to the frame ([`KalmanPredictor`], constant velocity,
//!    `q` 0.15); a detection closer than the missed distance (3 m, Euclidean, between the
//!    predicted position and the detection) is a hypothesis, and [`GreedyAssociator`] takes the
//!    closest free pair first (Stone Soup's `DistanceHypothesiser` + `NearestNeighbour`);
//! 2. a track with a detection is updated ([`KalmanUpdater`], `R` 0.001 I), one without gets
//!    its prediction appended;
//! 3. live tracks whose covariance trace (the full 6 × 6) exceeds 30 are deleted
//!    (`CovarianceBasedDeleter`);
//! 4. the initiator (`MultiMeasurementInitiator` around `SimpleMeasurementInitiator`): its
//!    holding tracks take the detections the live tracks left, in the same way; a holding
//!    track with at least `min_points` updates (1: its birth counts) becomes a live track; the
//!    other holding tracks pass the deleter; every detection still left starts a holding
//!    track at the detection's position, with the prior's velocity and velocity variance and
//!    the measurement noise as its position variance.
//!
//! So a track is born in one frame and joins the live tracks in the next frame with
//! detections, with its birth state. In the public code the tracks are a Python `set`, whose
//! order decides only exact ties of distance; here tracks keep their birth order and ties go
//! to the older track, then the lower detection index ([`GreedyAssociator`]).

use mmuav_core::{Point, Timestamp};

use crate::associator::{DataAssociator, GreedyAssociator};
use crate::error::TrackError;
use crate::hypothesiser::Hypothesis;
use crate::models::{GaussianState, MeasMatrix, MeasVector, StateMatrix, StateVector};
use crate::predictor::{KalmanPredictor, Predictor};
use crate::updater::{KalmanUpdater, Updater};

/// The public code's tracker settings (`fusion_tracking.py`'s defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeedTrackerConfig {
    /// White-noise acceleration density of the constant-velocity model, m²/s³.
    pub q: f64,
    /// Measurement noise variance on each axis, m².
    pub noise_variance: f64,
    /// A detection at least this far from a track's predicted position is no hypothesis for
    /// it (Stone Soup's `missed_distance`), metres.
    pub missed_distance: f64,
    /// A track whose state covariance trace exceeds this is deleted.
    pub max_covariance_trace: f64,
    /// Updates a holding track needs to become a live track (its birth counts as one).
    pub min_points: usize,
    /// The prior's velocity on each axis, m/s, given to every new track.
    pub prior_velocity: f64,
    /// The prior's velocity variance on each axis, (m/s)².
    pub prior_velocity_variance: f64,
}

impl Default for SeedTrackerConfig {
    fn default() -> Self {
        Self {
            q: 0.15,
            noise_variance: 0.001,
            missed_distance: 3.0,
            max_covariance_trace: 30.0,
            min_points: 1,
            prior_velocity: 0.001,
            prior_velocity_variance: 0.1,
        }
    }
}

/// One track of the public code's tracker: every state it went through, one per frame from
/// its birth (an update or a prediction).
#[derive(Debug, Clone, PartialEq)]
pub struct SeedTrack {
    /// Order of birth, from 0.
    pub id: u64,
    pub states: Vec<GaussianState>,
    /// How many of the states are updates (the birth included).
    pub updates: usize,
}

impl SeedTrack {
    fn last(&self) -> Option<&GaussianState> {
        self.states.last()
    }
}

/// The public code's tracker ([module docs](self)).
#[derive(Debug)]
pub struct SeedTracker {
    config: SeedTrackerConfig,
    predictor: KalmanPredictor,
    updater: KalmanUpdater,
    associator: GreedyAssociator,
    live: Vec<SeedTrack>,
    holding: Vec<SeedTrack>,
    next_id: u64,
    hypotheses: Vec<Hypothesis>,
    chosen: Vec<Option<usize>>,
}

impl SeedTracker {
    pub fn new(config: SeedTrackerConfig) -> Result<Self, TrackError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let valid = config.q.is_finite()
            && config.q >= 0.0
            && positive(config.noise_variance)
            && positive(config.missed_distance)
            && positive(config.max_covariance_trace)
            && config.prior_velocity.is_finite()
            && positive(config.prior_velocity_variance)
            && config.min_points > 0;
        if !valid {
            return Err(TrackError::InvalidConfig(format!(
                "seed tracker: every value must be finite, q >= 0, the rest > 0, min_points >= 1 \
                 ({config:?})"
            )));
        }
        Ok(Self {
            config,
            predictor: KalmanPredictor::new(config.q),
            updater: KalmanUpdater,
            associator: GreedyAssociator::new(),
            live: Vec::new(),
            holding: Vec::new(),
            next_id: 0,
            hypotheses: Vec::new(),
            chosen: Vec::new(),
        })
    }

    /// The tracks alive now (those the public code writes out at the end).
    pub fn live_tracks(&self) -> &[SeedTrack] {
        &self.live
    }

    /// The tracks alive now, by value.
    pub fn into_live_tracks(self) -> Vec<SeedTrack> {
        self.live
    }

    fn r(&self) -> MeasMatrix {
        MeasMatrix::identity() * self.config.noise_variance
    }

    fn trace_ok(&self, t: &SeedTrack) -> bool {
        t.last()
            .is_some_and(|s| s.covariance.trace() <= self.config.max_covariance_trace)
    }

    /// Associates `tracks` with the detections `free` marks, updates or predicts each track
    /// to `t`, and clears `free` for the detections taken.
    fn step_tracks(
        &mut self,
        tracks: &mut [SeedTrack],
        t: Timestamp,
        detections: &[Point],
        free: &mut [bool],
    ) -> Result<(), TrackError> {
        let mut predicted = Vec::with_capacity(tracks.len());
        self.hypotheses.clear();
        for (ti, track) in tracks.iter().enumerate() {
            let last = track
                .last()
                .ok_or(TrackError::BadHistory("a seed track without a state"))?;
            let p = self.predictor.predict(last, t);
            let at = p.position();
            for (di, d) in detections.iter().enumerate() {
                if !free[di] {
                    continue;
                }
                let distance = (d - at).norm();
                if distance < self.config.missed_distance {
                    self.hypotheses.push(Hypothesis {
                        track: ti,
                        detection: di,
                        cost: distance,
                        mahalanobis_sq: 0.0,
                        distance,
                    });
                }
            }
            predicted.push(p);
        }
        let mut chosen = std::mem::take(&mut self.chosen);
        self.associator.associate(
            tracks.len(),
            detections.len(),
            &self.hypotheses,
            self.config.missed_distance,
            &mut chosen,
        )?;
        let r = self.r();
        for ((track, p), pick) in tracks.iter_mut().zip(predicted).zip(&chosen) {
            match pick.and_then(|h| self.hypotheses.get(h)) {
                Some(h) => {
                    let d = detections[h.detection];
                    let z = MeasVector::new(d.x, d.y, d.z);
                    let (post, _) = self.updater.update(&p, &z, &r)?;
                    track.states.push(post);
                    track.updates += 1;
                    free[h.detection] = false;
                }
                None => track.states.push(p),
            }
        }
        self.chosen = chosen;
        Ok(())
    }

    /// One frame at time `t` with its detections (cluster centroids). A frame without
    /// detections changes nothing (the public code skips it).
    pub fn step(&mut self, t: Timestamp, detections: &[Point]) -> Result<(), TrackError> {
        if detections.is_empty() {
            return Ok(());
        }
        if detections.iter().any(|d| !d.iter().all(|v| v.is_finite())) {
            return Err(TrackError::BadHistory("a non-finite detection"));
        }
        let mut free = vec![true; detections.len()];
        let mut live = std::mem::take(&mut self.live);
        self.step_tracks(&mut live, t, detections, &mut free)?;
        live.retain(|tr| self.trace_ok(tr));

        let mut holding = std::mem::take(&mut self.holding);
        if !holding.is_empty() {
            self.step_tracks(&mut holding, t, detections, &mut free)?;
            let min_points = self.config.min_points;
            let (sure, rest): (Vec<_>, Vec<_>) =
                holding.into_iter().partition(|tr| tr.updates >= min_points);
            live.extend(sure);
            holding = rest.into_iter().filter(|tr| self.trace_ok(tr)).collect();
        }
        for (d, _) in detections.iter().zip(&free).filter(|(_, f)| **f) {
            holding.push(self.birth(t, d));
        }
        self.live = live;
        self.holding = holding;
        Ok(())
    }

    /// A new holding track at detection `d` (`SimpleMeasurementInitiator`).
    fn birth(&mut self, t: Timestamp, d: &Point) -> SeedTrack {
        let c = &self.config;
        let v = c.prior_velocity;
        let mean = StateVector::from_column_slice(&[d.x, d.y, d.z, v, v, v]);
        let (pv, vv) = (c.noise_variance, c.prior_velocity_variance);
        let cov =
            StateMatrix::from_diagonal(&StateVector::from_column_slice(&[pv, pv, pv, vv, vv, vv]));
        let id = self.next_id;
        self.next_id += 1;
        SeedTrack {
            id,
            states: vec![GaussianState::new(t, mean, cov)],
            updates: 1,
        }
    }
}
