//! Shared by the pipeline's tests.
#![allow(dead_code)] // each test file uses its own part

use mmuav_learn::TrackJudge;
use mmuav_track::evidence::{N_TRACK_FEATURES, TRACK_FEATURES};

/// A judge set by hand that weighs only evidence column `column`, by `w` per unit above
/// `centre` (the other columns standardised around 0.5 with weight 0): its probability is
/// σ(w · (value − centre)).
pub fn one_column_judge(column: usize, w: f64, centre: f64) -> TrackJudge {
    let mut weights = vec![0.0; N_TRACK_FEATURES + 1];
    weights[column] = w;
    let mut mean = vec![0.5; N_TRACK_FEATURES];
    mean[column] = centre;
    TrackJudge {
        format: 1,
        features: TRACK_FEATURES.iter().map(|s| s.to_string()).collect(),
        mean,
        std: vec![1.0; N_TRACK_FEATURES],
        weights,
        samples: 0,
        positives: 0,
        train_accuracy: 0.0,
    }
}
