//! `TrackerConfig`: every knob of the tracker, serde-(de)serialisable, with a `Default` tuned
//! for cluttered multi-sensor data and `TrackerConfig::original()` reproducing the settings of
//! the UG2+ 2024 winner's tracker.

use mmuav_core::Modality;
use serde::{Deserialize, Serialize};

use crate::deleter::{CompositeDeleter, TracePart};
use crate::error::TrackError;
use crate::hypothesiser::Gate;
use crate::initiator::MOfNInitiator;
use crate::merger::MergeConfig;
use crate::models::{SensorNoise, SensorNoiseConfig, SensorSet};

/// How time-sorted detections are cut into scans.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ScanPolicy {
    /// One scan per sensor message: a run of consecutive detections with the same time and
    /// the same sensor. Detections of different sensors at the same time are separate scans
    /// (processed one after the other), so every sensor can update a track.
    PerMessage,
    /// All detections within `micros` of the scan's first detection, whatever the sensor.
    /// Each detection is compared with the track predicted to its own time; a track takes at
    /// most one detection per scan.
    Window { micros: i64 },
}

/// Track initiation and M-of-N confirmation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InitiationConfig {
    /// M: hits needed for confirmation.
    pub confirm_hits: u32,
    /// N: within this many counted scans from birth.
    pub confirm_window: u32,
    /// Prior velocity standard deviation of a new track, m/s.
    pub initial_velocity_sigma: f64,
    /// Detections scoring below this start no track.
    pub min_detection_score: f64,
    /// Unassociated detections inside the gate of an existing track start no track (they are
    /// taken as split or duplicate returns of that track, not as a new object).
    pub suppress_in_gates: bool,
}

impl Default for InitiationConfig {
    fn default() -> Self {
        Self {
            confirm_hits: 3,
            confirm_window: 5,
            initial_velocity_sigma: 10.0,
            min_detection_score: 0.0,
            suppress_in_gates: true,
        }
    }
}

impl InitiationConfig {
    pub fn initiator(&self) -> MOfNInitiator {
        MOfNInitiator {
            m: self.confirm_hits,
            n: self.confirm_window,
            velocity_sigma: self.initial_velocity_sigma,
            min_score: self.min_detection_score,
        }
    }
}

/// Track deletion; `None` disables a rule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeletionConfig {
    pub max_covariance_trace: Option<f64>,
    pub trace_part: TracePart,
    pub max_consecutive_misses: Option<u32>,
    pub max_coast_s: Option<f64>,
}

impl Default for DeletionConfig {
    fn default() -> Self {
        Self {
            max_covariance_trace: Some(50.0),
            trace_part: TracePart::Position,
            max_consecutive_misses: None,
            max_coast_s: Some(1.5),
        }
    }
}

impl DeletionConfig {
    pub fn deleter(&self) -> CompositeDeleter {
        CompositeDeleter {
            max_covariance_trace: self.max_covariance_trace,
            trace_part: self.trace_part,
            max_consecutive_misses: self.max_consecutive_misses,
            max_coast_s: self.max_coast_s,
        }
    }
}

/// The track score: a cumulative log-likelihood ratio (target vs clutter), after Blackman's
/// sequential track score, plus the detector's confidence.
///
/// * hit: `ln(P_D / lambda) + ln N(z; Hx, S)` (so a close hit of a precise sensor scores
///   high, a hit at the gate edge or of a vague sensor less), plus
///   `w * logit(score)` with `logit(s) = ln((s + 0.05) / (1 - s + 0.05))`;
/// * birth: `w * logit(score)` only;
/// * counted miss: `ln(1 - P_D)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScoreConfig {
    /// P_D, probability that a sensor which sees the track detects it in a scan.
    pub detection_probability: f64,
    /// lambda, clutter detections per cubic metre per scan.
    pub clutter_density: f64,
    /// w, weight of the detector's confidence.
    pub detection_score_weight: f64,
}

impl Default for ScoreConfig {
    fn default() -> Self {
        Self {
            detection_probability: 0.8,
            clutter_density: 1e-4,
            detection_score_weight: 1.0,
        }
    }
}

impl ScoreConfig {
    pub(crate) fn logit(score: f64) -> f64 {
        let s = if score.is_finite() {
            score.clamp(0.0, 1.0)
        } else {
            0.0
        };
        ((s + 0.05) / (1.05 - s)).ln()
    }

    /// Score of the birth detection.
    pub fn birth(&self, detection_score: f64) -> f64 {
        self.detection_score_weight * Self::logit(detection_score)
    }

    /// Score increment of a hit with innovation log-likelihood `log_likelihood`.
    pub fn hit(&self, log_likelihood: f64, detection_score: f64) -> f64 {
        (self.detection_probability / self.clutter_density).ln()
            + log_likelihood
            + self.detection_score_weight * Self::logit(detection_score)
    }

    /// Score increment of a counted miss.
    pub fn miss(&self) -> f64 {
        (1.0 - self.detection_probability).ln()
    }
}

/// How the output track (the UAV) is picked among all tracks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SelectionConfig {
    /// Fewer hits than this disqualify a track.
    pub min_hits: u32,
    /// Tracks whose hit positions span less than this (bounding-box diagonal, metres) are
    /// taken as static clutter and only chosen when no other track qualifies.
    pub min_extent_m: f64,
}

impl Default for SelectionConfig {
    fn default() -> Self {
        Self {
            min_hits: 3,
            min_extent_m: 2.0,
        }
    }
}

/// When two track fragments are joined into one trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StitchConfig {
    /// Chi-square gate (3 dof) on the position difference between the earlier fragment's
    /// last hit predicted to the later fragment's first step and that step.
    pub gate: f64,
    /// Largest time gap between fragments, seconds.
    pub max_gap_s: f64,
    /// Sensors whose hits *support* a fragment: its supported span runs from its first to
    /// its last hit by one of them (the whole fragment if it has none). Fragments that
    /// overlap in time may still be joined when only their unsupported parts overlap (a
    /// radar-only head of the later one, a radar-only tail of the earlier one); the
    /// overlapping unsupported parts are then dropped. Empty: fragments never overlap.
    #[serde(default = "default_anchor_sensors")]
    pub anchor_sensors: SensorSet,
}

fn default_anchor_sensors() -> SensorSet {
    SensorSet::of(&[Modality::Lidar360, Modality::Avia])
}

impl Default for StitchConfig {
    fn default() -> Self {
        Self {
            gate: 16.27,
            max_gap_s: 5.0,
            anchor_sensors: default_anchor_sensors(),
        }
    }
}

/// Everything the tracker needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrackerConfig {
    /// White-noise acceleration spectral density q, m^2/s^3.
    pub process_noise_q: f64,
    /// Measurement noise per sensor.
    pub sensors: SensorNoiseConfig,
    /// Only detections of these sensors are used (the sensor filter).
    pub use_sensors: Vec<Modality>,
    pub scans: ScanPolicy,
    pub gate: Gate,
    pub initiation: InitiationConfig,
    pub deletion: DeletionConfig,
    pub score: ScoreConfig,
    /// A scan counts for a track's M-of-N, miss count and score only if one of its sensors has
    /// already hit the track: a sensor that never saw a track is presumably blind to it (out
    /// of its field of view) and its scans say nothing about it.
    pub count_only_seeing_sensors: bool,
    /// Keep deleted tracks that were never confirmed (off: they are mostly clutter, and there
    /// can be very many of them).
    pub keep_unconfirmed: bool,
    pub selection: SelectionConfig,
    pub stitching: StitchConfig,
    /// Track coalescence: duplicate tracks on one object are merged.
    pub merging: MergeConfig,
    /// Hysteresis on the detection score. `None`: every detection may update every track.
    /// `Some(s)`: a tentative track takes only detections that could start a track (score at
    /// least `initiation.min_detection_score`), a confirmed one any detection scoring at least
    /// `s`. A confirmed UAV track then lives through a stretch the classifier doubts (a sparse
    /// UAV far overhead that starts to move looks like a bird for a while), while doubtful
    /// detections alone never make a track. A doubted hit never raises the track score (it
    /// adds `min(0, increment)`): the score ranks tracks by the evidence that vouched for them.
    #[serde(default)]
    pub continuation_min_score: Option<f64>,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            process_noise_q: 2.0,
            sensors: SensorNoiseConfig::default(),
            use_sensors: Modality::POINT_SENSORS.to_vec(),
            scans: ScanPolicy::PerMessage,
            gate: Gate::ChiSquare { threshold: 16.27 },
            initiation: InitiationConfig::default(),
            deletion: DeletionConfig::default(),
            score: ScoreConfig::default(),
            count_only_seeing_sensors: true,
            keep_unconfirmed: false,
            selection: SelectionConfig::default(),
            stitching: StitchConfig::default(),
            merging: MergeConfig::default(),
            continuation_min_score: None,
        }
    }
}

impl TrackerConfig {
    /// The original code's tracker: CV Kalman with q = 0.15, R = 0.001 I for every sensor,
    /// a 3 m Euclidean gate, deletion when the (full 6x6) covariance trace exceeds 30, a track
    /// from every unassociated detection, confirmed at once (no M-of-N), lidar only, no track
    /// merging.
    ///
    /// The original's prior velocity uncertainty is not documented; 1 m/s per axis is
    /// assumed here.
    pub fn original() -> Self {
        Self {
            process_noise_q: 0.15,
            sensors: SensorNoiseConfig::uniform(SensorNoise::isotropic_variance(0.001)),
            use_sensors: vec![Modality::Lidar360, Modality::Avia],
            scans: ScanPolicy::PerMessage,
            gate: Gate::Euclidean { radius: 3.0 },
            initiation: InitiationConfig {
                confirm_hits: 1,
                confirm_window: 1,
                initial_velocity_sigma: 1.0,
                min_detection_score: 0.0,
                suppress_in_gates: false,
            },
            deletion: DeletionConfig {
                max_covariance_trace: Some(30.0),
                trace_part: TracePart::Full,
                max_consecutive_misses: None,
                max_coast_s: None,
            },
            score: ScoreConfig::default(),
            count_only_seeing_sensors: false,
            keep_unconfirmed: true,
            selection: SelectionConfig {
                min_hits: 1,
                min_extent_m: 0.0,
            },
            stitching: StitchConfig::default(),
            merging: MergeConfig::disabled(),
            continuation_min_score: None,
        }
    }

    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), TrackError> {
        let bad = |m: &str| Err(TrackError::InvalidConfig(m.to_string()));
        if !(self.process_noise_q.is_finite() && self.process_noise_q >= 0.0) {
            return bad("process_noise_q must be finite and >= 0");
        }
        self.sensors.validate().map_err(TrackError::InvalidConfig)?;
        self.gate.validate().map_err(TrackError::InvalidConfig)?;
        if let ScanPolicy::Window { micros } = self.scans {
            if micros < 0 {
                return bad("scan window must be >= 0 microseconds");
            }
        }
        let i = &self.initiation;
        if i.confirm_hits == 0 || i.confirm_window < i.confirm_hits {
            return bad("M-of-N needs 1 <= M <= N");
        }
        if !(i.initial_velocity_sigma.is_finite() && i.initial_velocity_sigma > 0.0) {
            return bad("initial_velocity_sigma must be finite and > 0");
        }
        if i.min_detection_score.is_nan() {
            return bad("min_detection_score is NaN");
        }
        let d = &self.deletion;
        if d.max_covariance_trace
            .is_some_and(|v| v.is_nan() || v <= 0.0)
        {
            return bad("max_covariance_trace must be > 0");
        }
        if d.max_consecutive_misses == Some(0) {
            return bad("max_consecutive_misses must be >= 1");
        }
        if d.max_coast_s.is_some_and(|v| v.is_nan() || v < 0.0) {
            return bad("max_coast_s must be >= 0");
        }
        let s = &self.score;
        if !(s.detection_probability > 0.0 && s.detection_probability < 1.0) {
            return bad("detection_probability must be in (0, 1)");
        }
        if !(s.clutter_density.is_finite() && s.clutter_density > 0.0) {
            return bad("clutter_density must be finite and > 0");
        }
        if !s.detection_score_weight.is_finite() {
            return bad("detection_score_weight must be finite");
        }
        if !self.selection.min_extent_m.is_finite() {
            return bad("selection.min_extent_m must be finite");
        }
        if !(self.stitching.gate > 0.0 && self.stitching.max_gap_s >= 0.0) {
            return bad("stitching gate must be > 0 and max_gap_s >= 0");
        }
        self.merging.validate().map_err(TrackError::InvalidConfig)?;
        Ok(())
    }
}
