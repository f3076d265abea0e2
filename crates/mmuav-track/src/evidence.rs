//! Track-level evidence: what a whole track says about being the UAV, as one row of named
//! numbers a learned judge weighs (`mmuav_learn::judge`). Each column is a physical property of
//! the track over the sequence, not of one scan: how much of the sequence it covers and how
//! densely its sensors saw it, which sensors, where it flew (height, range), whether it stood
//! still (its spread against the radar's angle noise, the drift of its measured range), how
//! fast, and what the detector thought of its detections on average.
//!
//! A fixed radar reflector is low, still and seen from the first frame to the last; a bird
//! crosses the Avia's cone in a few seconds; a far UAV that hovers is high and drifts along the
//! line of sight. The hand rules of [`crate::SelectionConfig`] name some of these cases; the
//! judge learns their weights from simulated sequences of many worlds.

use mmuav_core::{Sensor, Timestamp};

use crate::track::{StepKind, Track};

/// The columns of [`track_features`], in order. A judge's file records them and is refused
/// where they differ.
pub const TRACK_FEATURES: [&str; N_TRACK_FEATURES] = [
    "coverage",
    "start_share",
    "end_share",
    "ln1p_hits",
    "ln1p_hit_rate",
    "share_mid360",
    "share_avia",
    "share_radar",
    "mean_z",
    "ln1p_range",
    "relative_spread",
    "ln1p_range_trend_t",
    "ln1p_speed",
    "mean_score_logit",
    "score_per_hit",
    "miss_share",
];

/// Number of [`TRACK_FEATURES`].
pub const N_TRACK_FEATURES: usize = 16;

/// The evidence row of `track` within a sequence spanning `span` (its first and last sensor
/// time). Every value is finite: ratios of empty counts are 0 and unbounded ones are clamped.
pub fn track_features(track: &Track, span: (Timestamp, Timestamp)) -> [f64; N_TRACK_FEATURES] {
    let total = span.1.secs_since(span.0).max(1e-3);
    let start = track.start_time().unwrap_or(span.0);
    let last = track.last_hit();
    let own = track.hit_span_s();
    let hits = f64::from(track.hits());
    let misses = f64::from(track.misses());
    let (mut mid, mut avia, mut radar) = (0.0, 0.0, 0.0);
    let (mut logit_sum, mut speed_sum) = (0.0, 0.0);
    for s in track.steps() {
        if let StepKind::Hit {
            sensor,
            detection_score,
            ..
        } = &s.kind
        {
            match sensor {
                Sensor::Lidar360 => mid += 1.0,
                Sensor::Avia => avia += 1.0,
                Sensor::Radar => radar += 1.0,
                Sensor::Camera => {}
            }
            let p = if detection_score.is_finite() {
                detection_score.clamp(1e-3, 1.0 - 1e-3)
            } else {
                0.5
            };
            logit_sum += (p / (1.0 - p)).ln();
            speed_sum += s.filtered.velocity().norm();
        }
    }
    let per_hit = |v: f64| if hits > 0.0 { v / hits } else { 0.0 };
    let (range, spread) = track.range_and_spread().unwrap_or((0.0, 0.0));
    let trend_t = track.range_trend().map_or(0.0, |r| r.t_stat.abs().min(1e3));
    let z = track.mean_hit_position().map_or(0.0, |p| p.z);
    let clamp = |v: f64, lo: f64, hi: f64| if v.is_finite() { v.clamp(lo, hi) } else { 0.0 };
    [
        clamp(own / total, 0.0, 1.0),
        clamp(start.secs_since(span.0) / total, 0.0, 1.0),
        clamp(span.1.secs_since(last) / total, 0.0, 1.0),
        hits.ln_1p(),
        clamp(hits / own.max(0.1), 0.0, 100.0).ln_1p(),
        per_hit(mid),
        per_hit(avia),
        per_hit(radar),
        clamp(z, -10.0, 150.0),
        clamp(range, 0.0, 1e3).ln_1p(),
        clamp(spread / range.max(0.5), 0.0, 2.0),
        trend_t.ln_1p(),
        clamp(per_hit(speed_sum), 0.0, 100.0).ln_1p(),
        per_hit(logit_sum),
        clamp(per_hit(track.score()), -50.0, 50.0),
        if hits + misses > 0.0 {
            misses / (hits + misses)
        } else {
            0.0
        },
    ]
}
