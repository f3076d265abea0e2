//! Tracks and their history: one `TrackStep` per scan the track took part in (predicted and
//! filtered state, hit or miss, which sensor), counters, confirmation and deletion status, the
//! track score, and the `TrackPoint` output form.

use mmuav_core::{Modality, Point, Timestamp, Vec3};
use serde::{Deserialize, Serialize};

use crate::error::TrackError;
use crate::models::{GaussianState, SensorSet, StateMatrix};
use crate::smoother::Smoother;

/// Track identity: unique within one tracker, increasing in order of birth.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
pub struct TrackId(pub u64);

/// What happened to a track in one step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum StepKind {
    /// Updated with (or, for the first step, started from) a detection.
    Hit {
        sensor: Modality,
        /// The measured position.
        measurement: Point,
        /// The detection's score (detector confidence).
        detection_score: f64,
        /// Squared Mahalanobis distance of the innovation (0 at birth).
        mahalanobis_sq: f64,
    },
    /// No detection associated: the state is the prediction.
    Miss,
}

/// One step of a track's history.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackStep {
    pub t: Timestamp,
    pub kind: StepKind,
    /// Prediction from the previous step to `t`; `None` for the first step.
    pub predicted: Option<GaussianState>,
    /// Posterior at `t` (equal to the prediction for a miss).
    pub filtered: GaussianState,
}

impl TrackStep {
    pub fn is_hit(&self) -> bool {
        matches!(self.kind, StepKind::Hit { .. })
    }
}

/// Why a track was deleted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DeleteReason {
    /// Covariance trace above the threshold.
    CovarianceTrace,
    /// Too many consecutive misses.
    ConsecutiveMisses,
    /// No hit for longer than the coast time.
    CoastTime,
    /// A tentative track that can no longer reach M hits in its first N scans.
    NotConfirmed,
    /// A duplicate of track `into` (track coalescence, see [`crate::merger`]).
    Merged { into: TrackId },
}

/// When and why a track ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Deletion {
    pub t: Timestamp,
    pub reason: DeleteReason,
}

/// Lifecycle status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TrackStatus {
    Tentative,
    Confirmed,
    Deleted,
}

/// One track.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Track {
    pub id: TrackId,
    /// History, in time order; never empty.
    pub steps: Vec<TrackStep>,
    /// Steps with a detection (the birth included).
    pub hits: u32,
    /// Counted scans without a detection.
    pub misses: u32,
    /// Misses since the last hit.
    pub consecutive_misses: u32,
    /// Counted scans since birth, the birth scan included (the N of M-of-N).
    pub scans: u32,
    /// Whether the track was ever confirmed (stays true after deletion).
    pub confirmed: bool,
    pub confirmed_at: Option<Timestamp>,
    pub deleted: Option<Deletion>,
    /// Track score: cumulative log-likelihood ratio (see `ScoreConfig`).
    pub score: f64,
    /// Sensors that have hit this track.
    pub sensors: SensorSet,
    /// Sensors that have hit this track with a detection that could have started a track
    /// (scoring at least the initiation threshold): the sensors whose own detector vouches
    /// for the object. Only they may extend it with doubtful detections (see
    /// `TrackerConfig::continuation_min_score`).
    pub trusted: SensorSet,
    /// Time of the last hit.
    pub last_hit: Timestamp,
}

impl Track {
    /// A new tentative track born from one detection.
    pub(crate) fn born(
        id: TrackId,
        state: GaussianState,
        sensor: Modality,
        measurement: Point,
        detection_score: f64,
        score: f64,
    ) -> Self {
        let t = state.t;
        let mut sensors = SensorSet::EMPTY;
        sensors.insert(sensor);
        let mut steps = Vec::with_capacity(4);
        steps.push(TrackStep {
            t,
            kind: StepKind::Hit {
                sensor,
                measurement,
                detection_score,
                mahalanobis_sq: 0.0,
            },
            predicted: None,
            filtered: state,
        });
        Self {
            id,
            steps,
            hits: 1,
            misses: 0,
            consecutive_misses: 0,
            scans: 1,
            confirmed: false,
            confirmed_at: None,
            deleted: None,
            score,
            sensors,
            trusted: sensors,
            last_hit: t,
        }
    }

    /// The latest state estimate.
    pub fn state(&self) -> Option<&GaussianState> {
        self.steps.last().map(|s| &s.filtered)
    }

    pub fn status(&self) -> TrackStatus {
        if self.deleted.is_some() {
            TrackStatus::Deleted
        } else if self.confirmed {
            TrackStatus::Confirmed
        } else {
            TrackStatus::Tentative
        }
    }

    pub fn is_alive(&self) -> bool {
        self.deleted.is_none()
    }

    /// The track this one was merged into as a duplicate, if so.
    pub fn merged_into(&self) -> Option<TrackId> {
        match self.deleted?.reason {
            DeleteReason::Merged { into } => Some(into),
            _ => None,
        }
    }

    pub fn is_merged(&self) -> bool {
        self.merged_into().is_some()
    }

    pub fn start_time(&self) -> Option<Timestamp> {
        self.steps.first().map(|s| s.t)
    }

    pub fn end_time(&self) -> Option<Timestamp> {
        self.steps.last().map(|s| s.t)
    }

    /// Index of the last hit step.
    pub fn last_hit_index(&self) -> Option<usize> {
        self.steps.iter().rposition(TrackStep::is_hit)
    }

    /// The steps up to and including the last hit (trailing coasted predictions dropped).
    pub fn steps_until_last_hit(&self) -> &[TrackStep] {
        match self.last_hit_index() {
            Some(i) => &self.steps[..=i],
            None => &[],
        }
    }

    /// Diagonal of the bounding box of the filtered positions at hits, metres: a static
    /// object's track has a small extent.
    pub fn extent(&self) -> f64 {
        let mut lo = Point::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut hi = Point::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        let mut any = false;
        for s in self.steps.iter().filter(|s| s.is_hit()) {
            let p = s.filtered.position();
            lo = lo.inf(&p);
            hi = hi.sup(&p);
            any = true;
        }
        if any {
            (hi - lo).norm()
        } else {
            0.0
        }
    }

    /// Every step as a [`TrackPoint`] (filtered states).
    pub fn points(&self) -> Vec<TrackPoint> {
        self.steps.iter().map(TrackPoint::from_step).collect()
    }

    /// The steps up to the last hit as [`TrackPoint`]s.
    pub fn points_until_last_hit(&self) -> Vec<TrackPoint> {
        self.steps_until_last_hit()
            .iter()
            .map(TrackPoint::from_step)
            .collect()
    }

    /// Every step, smoothed by `smoother` (e.g. RTS), as [`TrackPoint`]s.
    pub fn smoothed_points(&self, smoother: &dyn Smoother) -> Result<Vec<TrackPoint>, TrackError> {
        let smoothed = smoother.smooth(&self.steps)?;
        Ok(self
            .steps
            .iter()
            .zip(smoothed)
            .map(|(s, g)| TrackPoint::from_state(&g, PointKind::of(&s.kind)))
            .collect())
    }
}

/// Whether an output point came from a detection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PointKind {
    Hit(Modality),
    Miss,
}

impl PointKind {
    pub fn of(kind: &StepKind) -> Self {
        match kind {
            StepKind::Hit { sensor, .. } => PointKind::Hit(*sensor),
            StepKind::Miss => PointKind::Miss,
        }
    }
}

/// One output sample of a trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackPoint {
    pub t: Timestamp,
    pub position: Point,
    pub velocity: Vec3,
    pub covariance: StateMatrix,
    pub kind: PointKind,
}

impl TrackPoint {
    pub fn from_state(state: &GaussianState, kind: PointKind) -> Self {
        Self {
            t: state.t,
            position: state.position(),
            velocity: state.velocity(),
            covariance: state.covariance,
            kind,
        }
    }

    pub fn from_step(step: &TrackStep) -> Self {
        Self::from_state(&step.filtered, PointKind::of(&step.kind))
    }
}
