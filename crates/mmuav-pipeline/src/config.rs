//! The methods and the ablation ladder between them.
//!
//! `original` reproduces the challenge winner's settings: DBSCAN eps 2 m / 10 points over
//! non-overlapping 20-frame windows of each lidar, the 9 features and a 64-unit LSTM, a CV Kalman
//! filter with q = 0.15 and R = 0.001 I, a 3 m gate, deletion at covariance trace 30, lidar only,
//! a smoothing spline with s = 0.5 and linear extrapolation. `full` is this project's method.
//! The ablation ([`Stages::ladder`]) adds one improvement at a time between the two.

use mmuav_core::Modality;
use mmuav_detect::DetectConfig;
use mmuav_smooth::{Extrapolation, SmoothConfig, Smoothing, SmoothingFactor};
use mmuav_track::TrackerConfig;
use serde::{Deserialize, Serialize};

/// The named methods of `mmuav run --method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    Original,
    /// This project's method (RTS-smoothed track, bounded-velocity extrapolation).
    Full,
    /// `full` with the paper's finish instead of the RTS smoother: AR(3) completion and a
    /// smoothing spline (sized to the noise) over the filtered track.
    FullSpline,
}

/// How the chosen track becomes positions at the query times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Finish {
    /// AR(3) completion, splrep s = 0.5, linear extrapolation (the original).
    Original,
    /// AR(3) completion, a smoothing spline sized to the noise, bounded-velocity extrapolation.
    Spline,
    /// Fixed-interval RTS smoothing of the track, then bounded-velocity extrapolation.
    Rts,
}

/// How the ends beyond the first and last detection are extrapolated: the end velocity,
/// bounded to a UAV's top speed, decaying with a time constant long enough for a cruising UAV
/// (tuned on the development splits, seeds 99 and 4242).
fn extrapolation() -> Extrapolation {
    Extrapolation::BoundedVelocity {
        max_speed: 12.0,
        tau_s: TAU_S,
        window_s: 1.0,
        ground_z: None,
    }
}

const TAU_S: f64 = 6.0;

/// Classifier probability a candidate needs to extend a confirmed track, when the hysteresis is
/// on ([`PipelineConfig::continuation_threshold`]). Near zero: whatever
/// the classifier thinks of one window, a detection that the kinematics put on a confirmed
/// UAV track is most likely that UAV (the classifier's verdicts on one object over time are
/// not independent: a sparse UAV far overhead stays "bird-like" for seconds).
pub const CONTINUATION_THRESHOLD: f32 = 0.0;

/// Which improvements are switched on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Stages {
    /// Per-frame windows with background suppression instead of the original's clustering.
    pub detection: bool,
    /// The attention-LSTM on the full features (else, with `detection`, every cluster passes).
    pub classifier: bool,
    /// PointNet centre regression (else the geometric mean).
    pub centre: bool,
    /// Polynomial bias correction.
    pub bias: bool,
    /// Radar detections and the improved tracker (chi-square gate, Hungarian GNN, M-of-N,
    /// per-sensor noise, track score and stitching).
    pub fusion: bool,
    pub finish: Finish,
}

impl Stages {
    pub const ORIGINAL: Stages = Stages {
        detection: false,
        classifier: true,
        centre: true,
        bias: true,
        fusion: false,
        finish: Finish::Original,
    };
    /// The full method. Its finish is the RTS smoother: on the development splits (seeds 5150
    /// and 6160, 70 test sequences) it halved the spline's error where far radar-only
    /// stretches dominate (its gain is the radar's noise model applied backwards in time).
    pub const FULL: Stages = Stages {
        detection: true,
        classifier: true,
        centre: true,
        bias: true,
        fusion: true,
        finish: Finish::Rts,
    };

    /// The ablation rows: the original, then one improvement added at a time.
    pub fn ladder() -> Vec<(&'static str, Stages)> {
        let base = Stages {
            detection: true,
            classifier: false,
            centre: false,
            bias: false,
            fusion: false,
            finish: Finish::Original,
        };
        let c = Stages {
            classifier: true,
            ..base
        };
        let ce = Stages { centre: true, ..c };
        let b = Stages { bias: true, ..ce };
        let f = Stages { fusion: true, ..b };
        vec![
            ("original", Stages::ORIGINAL),
            ("+ background suppression, per-frame windows", base),
            ("+ attention-LSTM classifier (15 features)", c),
            ("+ PointNet centre regression", ce),
            ("+ polynomial bias correction", b),
            ("+ radar fusion, GNN tracker", f),
            (
                "+ completion: smoothing spline, bounded extrapolation",
                Stages {
                    finish: Finish::Spline,
                    ..f
                },
            ),
            (
                "+ RTS smoother instead of the spline (full)",
                Stages {
                    finish: Finish::Rts,
                    ..f
                },
            ),
        ]
    }
}

/// Everything one run needs besides the models.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PipelineConfig {
    pub stages: Stages,
    pub detect: DetectConfig,
    /// Candidates whose classifier probability is below this start no track (and, without
    /// `continuation_threshold`, are dropped).
    pub threshold: f32,
    /// Hysteresis: candidates scoring at least this (but under `threshold`) still go to the
    /// tracker, where only an already confirmed track may take them (see
    /// `TrackerConfig::continuation_min_score`); they keep their centroid (no centre
    /// regression). `None`: everything under `threshold` is dropped.
    #[serde(default)]
    pub continuation_threshold: Option<f32>,
    /// The score given to every radar candidate instead of the classifier's (`None`: classify
    /// them like the lidar's).
    pub radar_prior: Option<f32>,
    pub tracker: TrackerConfig,
    pub smooth: SmoothConfig,
}

impl PipelineConfig {
    pub fn method(m: Method) -> Self {
        match m {
            Method::Original => Self::from_stages(Stages::ORIGINAL),
            Method::Full => Self::from_stages(Stages::FULL),
            Method::FullSpline => Self::from_stages(Stages {
                finish: Finish::Spline,
                ..Stages::FULL
            }),
        }
    }

    pub fn from_stages(stages: Stages) -> Self {
        let mut detect = if stages.detection {
            DetectConfig::default()
        } else {
            DetectConfig::original()
        };
        if !stages.fusion {
            detect.radar = None;
        }
        let mut tracker = if stages.fusion {
            TrackerConfig::default()
        } else {
            TrackerConfig::original()
        };
        if stages.fusion {
            // The tracker's default takes tracks that never move 2 m for static clutter. Here
            // the background model and the classifier have removed static structure already,
            // and a UAV hovering near the rig (the real sample) must win on its score.
            tracker.selection.min_extent_m = 0.0;
        }
        let smooth = match stages.finish {
            Finish::Original => SmoothConfig::original(),
            Finish::Spline => SmoothConfig {
                extrapolation: extrapolation(),
                ..SmoothConfig::default()
            },
            Finish::Rts => SmoothConfig {
                smoothing: Smoothing {
                    factor: SmoothingFactor::PerPoint(0.0025),
                    ..Smoothing::default()
                },
                extrapolation: extrapolation(),
                ..SmoothConfig::default()
            },
        };
        Self {
            stages,
            detect,
            threshold: 0.5,
            // Hysteresis is off by default (`Some(CONTINUATION_THRESHOLD)` turns it on): on 100
            // development sequences (seeds 5150, 6160, 31415) it saved a sparse overhead UAV
            // the classifier turns against (98.7 -> 0.3 m²) but let a bird the classifier once
            // accepted outscore a sparse UAV (4.5 -> 1146 m²).
            continuation_threshold: None,
            radar_prior: stages.fusion.then_some(0.5),
            tracker,
            smooth,
        }
    }

    /// The tracker as this configuration runs it: `tracker`, with the fused tracker's birth
    /// and hysteresis thresholds taken from `threshold` and `continuation_threshold` (they are
    /// set there only, so the two cannot disagree).
    pub fn tracker_config(&self) -> TrackerConfig {
        let mut t = self.tracker.clone();
        if self.stages.fusion {
            t.initiation.min_detection_score = f64::from(self.threshold);
            t.continuation_min_score = self.continuation_threshold.map(f64::from);
        }
        t
    }

    /// The classifier probability a candidate of `sensor` needs to reach the tracker. With
    /// the hysteresis on, a lidar candidate needs only `continuation_threshold`; a radar
    /// return's score is only a prior or a lidar verdict at its place, and one the lidars
    /// rejected extends nothing, so it always needs `threshold`.
    pub fn keep_threshold(&self, sensor: Modality) -> f32 {
        match self.continuation_threshold {
            Some(k) if matches!(sensor, Modality::Lidar360 | Modality::Avia) => {
                k.min(self.threshold)
            }
            _ => self.threshold,
        }
    }

    /// The model set this configuration's learned stages use: the original models go with the
    /// original clustering (they were trained on its clusters).
    pub fn uses_original_models(&self) -> bool {
        !self.stages.detection
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hysteresis is switched in one place: the tracker and the keep rule follow it.
    #[test]
    fn hysteresis_follows_the_pipeline_thresholds() {
        let mut cfg = PipelineConfig::method(Method::Full);
        let t = cfg.tracker_config();
        assert_eq!(t.continuation_min_score, None);
        assert_eq!(t.initiation.min_detection_score, 0.5);
        assert_eq!(cfg.keep_threshold(Modality::Avia), 0.5);

        cfg.continuation_threshold = Some(CONTINUATION_THRESHOLD);
        let t = cfg.tracker_config();
        assert_eq!(t.continuation_min_score, Some(0.0));
        assert_eq!(t.initiation.min_detection_score, 0.5);
        assert_eq!(cfg.keep_threshold(Modality::Avia), 0.0);
        assert_eq!(cfg.keep_threshold(Modality::Lidar360), 0.0);
        assert_eq!(cfg.keep_threshold(Modality::Radar), 0.5);

        // The original tracker is left as the original code had it.
        let orig = PipelineConfig::method(Method::Original);
        assert_eq!(orig.tracker_config(), orig.tracker);
    }
}
