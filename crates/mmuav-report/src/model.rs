//! The plain-data input of a report: sequences with their estimated and true trajectories,
//! the sensor detections behind them, scores and ablation rows. Everything is serde so the CLI
//! can hand a report over as JSON; time is integer microseconds throughout.

use serde::{Deserialize, Serialize};

/// The plausibility bound of a drawn coordinate, metres: a point or detection with a coordinate
/// beyond ±this (a million metres, far past any sensor's reach) is left out of the plots and
/// the report's error statistics, and counted on the page, like a non-finite one. Plotting
/// libraries misbehave on huge finite ranges (the axis of a range near `f64::MAX` never
/// finishes), so nothing beyond this reaches them. Not tuned.
pub const PLAUSIBLE_M: f64 = 1e6;

fn plausible(x: f64, y: f64, z: f64) -> bool {
    x.abs() <= PLAUSIBLE_M && y.abs() <= PLAUSIBLE_M && z.abs() <= PLAUSIBLE_M
}

/// Everything one report shows.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ReportInput {
    /// Page title, e.g. `"mmuav results: /data/sim/test"`.
    pub title: String,
    /// One section per sequence, in this order.
    #[serde(default)]
    pub sequences: Vec<SequenceReport>,
    /// Official scores (from the evaluator), when there are any.
    #[serde(default)]
    pub scores: Option<Scores>,
    /// Ablation rows (simulated splits); the table is left out when empty.
    #[serde(default)]
    pub ablation: Vec<AblationRow>,
    /// Free lines shown at the top (method, models, timings).
    #[serde(default)]
    pub notes: Vec<String>,
}

/// One sequence: what the submission says, what the truth says, what the sensors saw.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SequenceReport {
    pub name: String,
    /// The submission's positions at the query times.
    #[serde(default)]
    pub estimate: Vec<TimedPoint>,
    /// The true positions; empty for real data without truth.
    #[serde(default)]
    pub truth: Vec<TimedPoint>,
    /// Detections of all sensors, in any order.
    #[serde(default)]
    pub detections: Vec<SensorDetection>,
    /// Predicted UAV type.
    #[serde(default)]
    pub class_pred: Option<String>,
    /// True UAV type.
    #[serde(default)]
    pub class_truth: Option<String>,
    /// How the type stage voted, where it ran.
    #[serde(default)]
    pub type_vote: Option<TypeVote>,
}

/// The type stage's vote of one sequence: the keyframe crops that voted and the outcome.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TypeVote {
    pub keyframes: Vec<KeyframeCrop>,
    /// The group's summed scores per type, normalised, in the type order (Mavic 3, M30,
    /// M300, Phantom 4).
    pub scores: [f64; 4],
    /// What decided: images, the lidar cue or the prior.
    pub decided_by: String,
    /// The sequences voted with it (its fusion group, itself included).
    pub group: Vec<String>,
}

/// One keyframe that voted.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct KeyframeCrop {
    pub t_us: i64,
    /// The crop as an image the page shows (`data:image/png;base64,...`); empty where the
    /// frame could not be read back.
    pub image: String,
    /// The classifier's softmax, in the type order.
    pub probs: [f64; 4],
}

/// A position at a time, metres in the rig frame (z up), time in microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TimedPoint {
    pub t_us: i64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl TimedPoint {
    pub fn new(t_us: i64, x: f64, y: f64, z: f64) -> Self {
        Self { t_us, x, y, z }
    }

    /// Whether all three coordinates are finite (non-finite points are skipped everywhere).
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }

    /// Whether all three coordinates are finite and within ±[`PLAUSIBLE_M`] (only such points
    /// are drawn and scored in the report).
    pub fn is_plausible(&self) -> bool {
        plausible(self.x, self.y, self.z)
    }
}

fn default_score() -> f64 {
    1.0
}

fn default_used() -> bool {
    true
}

/// One detection of one sensor, and whether the tracker used it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorDetection {
    pub t_us: i64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
    /// `"mid360"`, `"avia"`, `"radar"`, or any other name (drawn in a further colour).
    pub sensor: String,
    /// Confidence, 0..=1.
    #[serde(default = "default_score")]
    pub score: f64,
    /// Whether the tracker used it (else it was rejected as clutter or an outlier).
    #[serde(default = "default_used")]
    pub used: bool,
}

impl SensorDetection {
    /// From a detector's output, with the sensor's short name (`mid360`, `avia`, `radar`).
    pub fn from_detection(d: &mmuav_core::Detection, used: bool) -> Self {
        Self {
            t_us: d.t.micros(),
            x: d.position.x,
            y: d.position.y,
            z: d.position.z,
            sensor: d.sensor.short().to_string(),
            score: d.score,
            used,
        }
    }

    /// Whether the position is finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }

    /// Whether the position is finite and within ±[`PLAUSIBLE_M`] (only such detections are
    /// drawn).
    pub fn is_plausible(&self) -> bool {
        plausible(self.x, self.y, self.z)
    }

    /// Distance from the rig, metres.
    pub fn range(&self) -> f64 {
        (self.x * self.x + self.y * self.y + self.z * self.z).sqrt()
    }
}

/// Overall scores; a small mirror of the evaluator's report.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Scores {
    pub mse: f64,
    pub rmse: f64,
    /// Classification accuracy, 0..=1.
    pub accuracy: f64,
    /// Truth rows with a position.
    pub rows: usize,
    /// Truth rows the submission did not answer.
    #[serde(default)]
    pub missing: usize,
    /// Official per-sequence scores; a sequence without a row here gets scores computed from
    /// its estimate and truth.
    #[serde(default)]
    pub per_sequence: Vec<SequenceScores>,
}

/// Official scores of one sequence.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SequenceScores {
    /// Matches [`SequenceReport::name`].
    pub sequence: String,
    pub rows: usize,
    #[serde(default)]
    pub missing: usize,
    pub mse: f64,
    pub rmse: f64,
    pub max_error: f64,
    pub accuracy: f64,
}

/// One row of an ablation table.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct AblationRow {
    pub name: String,
    pub mse: f64,
    pub rmse: f64,
    #[serde(default)]
    pub precision: Option<f64>,
    #[serde(default)]
    pub recall: Option<f64>,
    #[serde(default)]
    pub ms_per_seq: Option<f64>,
}
