//! Tracks and their history: one `TrackStep` per scan the track took part in (predicted and
//! filtered state, hit or miss, which sensor), counters, confirmation and deletion status, the
//! track score, and the `TrackPoint` output form.

use mmuav_core::{Point, Sensor, Timestamp, Vec3};
use serde::{Deserialize, Serialize};

use crate::error::TrackError;
use crate::models::{GaussianState, SensorSet, StateMatrix};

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
        sensor: Sensor,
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

/// One track. Its counters and lifecycle change only through the tracker's calls of
/// [`Track::record_hit`], [`Track::record_miss`], [`Track::confirm`] and [`Track::delete`],
/// so that they always agree with the history.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Track {
    id: TrackId,
    /// History, in time order; never empty.
    steps: Vec<TrackStep>,
    /// Steps with a detection (the birth included).
    hits: u32,
    /// Counted scans without a detection.
    misses: u32,
    /// Misses since the last hit.
    consecutive_misses: u32,
    /// Counted scans since birth, the birth scan included (the N of M-of-N).
    scans: u32,
    /// Whether the track was ever confirmed (stays true after deletion).
    confirmed: bool,
    confirmed_at: Option<Timestamp>,
    deleted: Option<Deletion>,
    /// Track score: cumulative log-likelihood ratio (see `ScoreConfig`).
    score: f64,
    /// Sensors that have hit this track.
    sensors: SensorSet,
    /// Sensors that have hit this track with a detection that could have started a track.
    trusted: SensorSet,
    /// Time of the last hit.
    last_hit: Timestamp,
}

/// A hit to record: the detection's sensor, position and score, the prediction it updated,
/// the posterior and the innovation's squared Mahalanobis distance.
#[derive(Debug, Clone, PartialEq)]
pub struct Hit {
    pub sensor: Sensor,
    pub measurement: Point,
    pub detection_score: f64,
    pub mahalanobis_sq: f64,
    pub predicted: GaussianState,
    pub filtered: GaussianState,
    /// Whether the sensor's detector vouches for the object with this detection (it could
    /// have started a track).
    pub trusted: bool,
}

impl Track {
    /// A new tentative track born from one detection.
    pub(crate) fn born(
        id: TrackId,
        state: GaussianState,
        sensor: Sensor,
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

    /// A track rebuilt from a stored history (a trace, a test): every step counts as a scan,
    /// the counters, sensors and last hit follow from the steps, every hitting sensor is
    /// trusted. Errors on an empty history, one out of time order, or one without a hit.
    pub fn from_history(
        id: TrackId,
        steps: Vec<TrackStep>,
        score: f64,
        confirmed_at: Option<Timestamp>,
        deleted: Option<Deletion>,
    ) -> Result<Self, TrackError> {
        if steps.windows(2).any(|w| w[1].t < w[0].t) {
            return Err(TrackError::BadHistory("steps out of time order"));
        }
        let mut sensors = SensorSet::EMPTY;
        let (mut hits, mut consecutive_misses) = (0u32, 0u32);
        for s in &steps {
            match s.kind {
                StepKind::Hit { sensor, .. } => {
                    sensors.insert(sensor);
                    hits += 1;
                    consecutive_misses = 0;
                }
                StepKind::Miss => consecutive_misses += 1,
            }
        }
        let last_hit = steps
            .iter()
            .rev()
            .find(|s| s.is_hit())
            .map(|s| s.t)
            .ok_or(TrackError::BadHistory("history without a hit"))?;
        let scans =
            u32::try_from(steps.len()).map_err(|_| TrackError::BadHistory("history too long"))?;
        Ok(Self {
            id,
            steps,
            hits,
            misses: scans - hits,
            consecutive_misses,
            scans,
            confirmed: confirmed_at.is_some(),
            confirmed_at,
            deleted,
            score,
            sensors,
            trusted: sensors,
            last_hit,
        })
    }

    /// Records a hit at the hit's time: one more counted scan, the score raised by
    /// `score_increment`.
    pub(crate) fn record_hit(&mut self, hit: Hit, score_increment: f64) {
        let t = hit.filtered.t;
        self.steps.push(TrackStep {
            t,
            kind: StepKind::Hit {
                sensor: hit.sensor,
                measurement: hit.measurement,
                detection_score: hit.detection_score,
                mahalanobis_sq: hit.mahalanobis_sq,
            },
            predicted: Some(hit.predicted),
            filtered: hit.filtered,
        });
        self.hits += 1;
        self.scans += 1;
        self.consecutive_misses = 0;
        self.last_hit = t;
        self.sensors.insert(hit.sensor);
        if hit.trusted {
            self.trusted.insert(hit.sensor);
        }
        self.score += score_increment;
    }

    /// Records a counted scan without detection: the state is the prediction.
    pub(crate) fn record_miss(&mut self, predicted: &GaussianState, score_increment: f64) {
        self.steps.push(TrackStep {
            t: predicted.t,
            kind: StepKind::Miss,
            predicted: Some(predicted.clone()),
            filtered: predicted.clone(),
        });
        self.misses += 1;
        self.scans += 1;
        self.consecutive_misses += 1;
        self.score += score_increment;
    }

    /// Confirms the track at `t` (a confirmed track stays confirmed).
    pub(crate) fn confirm(&mut self, t: Timestamp) {
        if !self.confirmed {
            self.confirmed = true;
            self.confirmed_at = Some(t);
        }
    }

    /// Ends the track at `t`; a track already deleted keeps its first deletion.
    pub(crate) fn delete(&mut self, t: Timestamp, reason: DeleteReason) {
        if self.deleted.is_none() {
            self.deleted = Some(Deletion { t, reason });
        }
    }

    pub fn id(&self) -> TrackId {
        self.id
    }

    /// History, in time order; never empty.
    pub fn steps(&self) -> &[TrackStep] {
        &self.steps
    }

    /// Steps with a detection (the birth included).
    pub fn hits(&self) -> u32 {
        self.hits
    }

    /// Counted scans without a detection.
    pub fn misses(&self) -> u32 {
        self.misses
    }

    /// Misses since the last hit.
    pub fn consecutive_misses(&self) -> u32 {
        self.consecutive_misses
    }

    /// Counted scans since birth, the birth scan included (the N of M-of-N).
    pub fn scans(&self) -> u32 {
        self.scans
    }

    /// Whether the track was ever confirmed (stays true after deletion).
    pub fn is_confirmed(&self) -> bool {
        self.confirmed
    }

    pub fn confirmed_at(&self) -> Option<Timestamp> {
        self.confirmed_at
    }

    /// When and why the track ended, if it did.
    pub fn deletion(&self) -> Option<Deletion> {
        self.deleted
    }

    /// Track score: cumulative log-likelihood ratio (see `ScoreConfig`).
    pub fn score(&self) -> f64 {
        self.score
    }

    /// Sensors that have hit this track.
    pub fn sensors(&self) -> SensorSet {
        self.sensors
    }

    /// Sensors that have hit this track with a detection that could have started a track
    /// (scoring at least the initiation threshold): the sensors whose own detector vouches
    /// for the object. Only they may extend it with doubtful detections (see
    /// `TrackerConfig::continuation_min_score`).
    pub fn trusted(&self) -> SensorSet {
        self.trusted
    }

    /// Time of the last hit.
    pub fn last_hit(&self) -> Timestamp {
        self.last_hit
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

    /// Seconds from the track's first step to its last hit (0 without steps).
    pub fn hit_span_s(&self) -> f64 {
        self.start_time()
            .map_or(0.0, |s| self.last_hit().secs_since(s).max(0.0))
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

    /// The mean of the hits' filtered positions (`None` without hits).
    pub fn mean_hit_position(&self) -> Option<Point> {
        let (n, sum) = self
            .steps
            .iter()
            .filter(|s| s.is_hit())
            .fold((0usize, Vec3::zeros()), |(n, a), s| {
                (n + 1, a + s.filtered.position().coords)
            });
        (n > 0).then(|| Point::from(sum / n as f64))
    }

    /// The hits' filtered positions: their mean distance from the rig and their RMS distance
    /// from their own mean, metres (`None` without hits).
    pub fn range_and_spread(&self) -> Option<(f64, f64)> {
        self.range_and_spread_of(|_| true)
    }

    /// [`Track::range_and_spread`] over the hits whose step passes `keep` (`None` without
    /// any).
    pub fn range_and_spread_of(&self, keep: impl Fn(&TrackStep) -> bool) -> Option<(f64, f64)> {
        let hits: Vec<Point> = self
            .steps
            .iter()
            .filter(|s| s.is_hit() && keep(s))
            .map(|s| s.filtered.position())
            .collect();
        if hits.is_empty() {
            return None;
        }
        let n = hits.len() as f64;
        let range = hits.iter().map(|p| p.coords.norm()).sum::<f64>() / n;
        let mean = hits.iter().fold(Vec3::zeros(), |a, p| a + p.coords) / n;
        let spread = (hits
            .iter()
            .map(|p| (p.coords - mean).norm_squared())
            .sum::<f64>()
            / n)
            .sqrt();
        Some((range, spread))
    }

    /// The trend of the measured range over the hits: a least-squares line through (time,
    /// distance from the rig) of the hits' measurements. `None` with fewer than four hits or
    /// hits all at one time. A fixed object's range does not change, while the radar measures
    /// range far more precisely than angle (0.3 m against 1.5 degrees, several metres across
    /// at 100 m): a slow drift along the line of sight shows in the range long before the
    /// spread of the positions grows past the angle noise.
    pub fn range_trend(&self) -> Option<RangeTrend> {
        let hits: Vec<(f64, f64)> = self
            .steps
            .iter()
            .filter_map(|s| match &s.kind {
                StepKind::Hit { measurement, .. } => Some((s.t, measurement.coords.norm())),
                StepKind::Miss => None,
            })
            .map(|(t, r)| (t.secs_since(self.steps[0].t), r))
            .collect();
        RangeTrend::fit(&hits)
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
}

/// A least-squares line through (seconds, metres) samples: see [`Track::range_trend`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeTrend {
    /// Slope, metres per second.
    pub slope_mps: f64,
    /// The slope over its standard error (from the residuals about the line, so it does not
    /// need the sensor's noise); infinite when the samples lie exactly on a sloped line.
    pub t_stat: f64,
    /// How far the line moves over the samples' time span, metres.
    pub change_m: f64,
}

impl RangeTrend {
    /// The line through `samples` (time, value); `None` with fewer than four samples, a zero
    /// time spread or a non-finite value.
    pub fn fit(samples: &[(f64, f64)]) -> Option<Self> {
        if samples.len() < 4 {
            return None;
        }
        let n = samples.len() as f64;
        let mt = samples.iter().map(|s| s.0).sum::<f64>() / n;
        let mr = samples.iter().map(|s| s.1).sum::<f64>() / n;
        let sxx: f64 = samples.iter().map(|s| (s.0 - mt).powi(2)).sum();
        let sxy: f64 = samples.iter().map(|s| (s.0 - mt) * (s.1 - mr)).sum();
        if sxx.is_nan() || sxx <= 0.0 || !sxy.is_finite() {
            return None;
        }
        let slope = sxy / sxx;
        let rss: f64 = samples
            .iter()
            .map(|s| (s.1 - mr - slope * (s.0 - mt)).powi(2))
            .sum();
        let se = (rss / (n - 2.0) / sxx).sqrt();
        let t_stat = if se > 0.0 {
            slope / se
        } else if slope == 0.0 {
            0.0
        } else {
            slope.signum() * f64::INFINITY
        };
        let (lo, hi) = samples
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| {
                (a.min(s.0), b.max(s.0))
            });
        Some(Self {
            slope_mps: slope,
            t_stat,
            change_m: (slope * (hi - lo)).abs(),
        })
    }
}

/// Whether an output point came from a detection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PointKind {
    Hit(Sensor),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_trend_fits_a_line_and_its_significance() {
        // An exact line: slope 0.5 m/s over 3 s, infinitely significant.
        let exact: Vec<(f64, f64)> = (0..7)
            .map(|k| (0.5 * f64::from(k), 10.0 + 0.25 * f64::from(k)))
            .collect();
        let t = RangeTrend::fit(&exact).unwrap();
        assert!((t.slope_mps - 0.5).abs() < 1e-12);
        assert!((t.change_m - 1.5).abs() < 1e-12);
        assert_eq!(t.t_stat, f64::INFINITY);
        // A constant: no slope, no significance.
        let flat: Vec<(f64, f64)> = (0..7).map(|k| (f64::from(k), 4.0)).collect();
        let t = RangeTrend::fit(&flat).unwrap();
        assert_eq!((t.slope_mps, t.t_stat, t.change_m), (0.0, 0.0, 0.0));
        // Noise of +-1 alternating on a slope of 0.1 over 4 samples: slope and SE by hand.
        let noisy = [(0.0, 1.0), (1.0, -0.9), (2.0, 1.2), (3.0, -0.7)];
        let t = RangeTrend::fit(&noisy).unwrap();
        // sxx = 5, sxy = -1.5 -> slope -0.3; residuals give rss = 3.96 + ... computed below.
        let slope = -0.3;
        let mr = 0.15;
        let rss: f64 = noisy
            .iter()
            .map(|&(x, y)| (y - mr - slope * (x - 1.5)).powi(2))
            .sum();
        assert!((t.slope_mps - slope).abs() < 1e-12);
        assert!((t.t_stat - slope / (rss / 2.0 / 5.0).sqrt()).abs() < 1e-9);
        // Too few samples, or all at one time.
        assert!(RangeTrend::fit(&noisy[..3]).is_none());
        assert!(RangeTrend::fit(&[(1.0, 1.0), (1.0, 2.0), (1.0, 3.0), (1.0, 4.0)]).is_none());
        assert!(RangeTrend::fit(&[(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0), (3.0, 4.0)]).is_none());
    }
}
