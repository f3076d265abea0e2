//! Detection quality against the truth: precision = kept detections within the label distance
//! of the truth at their time / kept detections (at times the truth covers); recall = truth
//! samples with such a detection within ±`window_us` / truth samples. Recall counts every
//! truth sample, also where the UAV is out of every sensor's view, so it is a floor.
//!
//! Association, per sequence ([`SequenceFigures`]): of the detections near the truth, the share
//! the answer used ([`near_truth_used`]); of the truth's times, the share the chosen track
//! covers ([`covered`]). A low first with many near-truth detections says the loss is in the
//! association (classifier, tracker, picker), not in the detection.

use mmuav_core::{Detection, Point, Stamped, Timestamp};
use mmuav_eval::EvalReport;

use crate::label::{LabelRadius, Truth};
use crate::SequenceResult;

#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct DetectionCounts {
    pub kept: usize,
    pub true_positive: usize,
    pub truth_samples: usize,
    pub truth_detected: usize,
}

impl DetectionCounts {
    pub fn add(&mut self, o: &DetectionCounts) {
        self.kept += o.kept;
        self.true_positive += o.true_positive;
        self.truth_samples += o.truth_samples;
        self.truth_detected += o.truth_detected;
    }
    pub fn precision(&self) -> f64 {
        self.true_positive as f64 / self.kept.max(1) as f64
    }
    pub fn recall(&self) -> f64 {
        self.truth_detected as f64 / self.truth_samples.max(1) as f64
    }
}

/// Counts of one sequence's kept detections (those whose score passed `threshold`).
pub fn detection_counts(
    r: &SequenceResult,
    truth: &Truth,
    threshold: f64,
    label_m: f64,
    window_us: i64,
) -> DetectionCounts {
    let mut c = DetectionCounts::default();
    let mut tp_times = Vec::new();
    for d in r.detections.iter().filter(|d| d.score >= threshold) {
        let Some(tp) = truth.at(d.t) else { continue };
        c.kept += 1;
        if (d.position - tp).norm() <= label_m {
            c.true_positive += 1;
            tp_times.push(d.t);
        }
    }
    tp_times.sort();
    c.truth_samples = truth.samples().len();
    c.truth_detected = truth
        .samples()
        .iter()
        .filter(|s| any_within(&tp_times, s.t, window_us))
        .count();
    c
}

/// Whether one of the time-sorted `times` lies within ±`window_us` of `t`.
fn any_within(times: &[Timestamp], t: Timestamp, window_us: i64) -> bool {
    let i = times.partition_point(|x| x.since(t) < -window_us);
    times.get(i).is_some_and(|x| x.since(t) <= window_us)
}

/// A truth sample is covered when a point of the chosen track lies within this time of it,
/// microseconds. Not tuned: 250 ms, about two truth samples or two and a half Mid-360 frames,
/// so a track that follows the UAV with the sensors' usual gaps covers its time, and one that
/// stops does not cover the rest.
pub const COVER_WINDOW_US: i64 = 250_000;

/// Of `detections` within `radius` of the truth at their time, the share that `used` marks
/// (parallel to `detections`); `None` without such detections.
pub fn near_truth_used(
    detections: &[Detection],
    used: &[bool],
    truth: &Truth,
    radius: &LabelRadius,
) -> Option<f64> {
    let (mut near, mut near_used) = (0usize, 0usize);
    for (i, d) in detections.iter().enumerate() {
        let Some(tp) = truth.at(d.t) else { continue };
        if radius.contains(d.sensor, &tp, &d.position) {
            near += 1;
            if used.get(i).copied().unwrap_or(false) {
                near_used += 1;
            }
        }
    }
    (near > 0).then(|| near_used as f64 / near as f64)
}

/// Of the truth's sample times, the share with a point of `track` within
/// [`COVER_WINDOW_US`]; `None` for a truth without samples.
pub fn covered(track: &[Stamped<Point>], truth: &Truth) -> Option<f64> {
    let samples = truth.samples();
    if samples.is_empty() {
        return None;
    }
    let mut times: Vec<Timestamp> = track.iter().map(|s| s.t).collect();
    times.sort();
    let n = samples
        .iter()
        .filter(|s| any_within(&times, s.t, COVER_WINDOW_US))
        .count();
    Some(n as f64 / samples.len() as f64)
}

/// The pose MSE of sequence `name` in `rep`, if `rep` scored it.
pub fn sequence_mse(rep: &EvalReport, name: &str) -> Option<f64> {
    rep.per_sequence
        .iter()
        .find(|s| s.sequence == name)
        .map(|s| s.mse)
}

/// The mean of the values that are there; `None` if none is.
pub fn mean_of(values: impl IntoIterator<Item = Option<f64>>) -> Option<f64> {
    let (sum, n) = values
        .into_iter()
        .flatten()
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// Where one sequence's loss is, for one step of the ablation.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SequenceFigures {
    pub name: String,
    /// The step's pose MSE on the sequence, m².
    pub mse: f64,
    /// The same step's with the true association ([`crate::oracle`]), m²; `None` for a step
    /// without an oracle (the seed method).
    pub oracle_mse: Option<f64>,
    /// [`near_truth_used`] of the step's answer.
    pub near_truth_used: Option<f64>,
    /// [`covered`] by the step's chosen track.
    pub covered: Option<f64>,
}

impl SequenceFigures {
    /// The figures of `r`, the step's answer for a sequence with truth `truth`; the MSEs come
    /// from the step's and the oracle's scoring. `None` if either scoring lacks the sequence.
    pub fn of(
        r: &SequenceResult,
        truth: &Truth,
        radius: &LabelRadius,
        step: &EvalReport,
        oracle: Option<&EvalReport>,
    ) -> Option<Self> {
        let oracle_mse = match oracle {
            Some(o) => Some(sequence_mse(o, &r.name)?),
            None => None,
        };
        Some(Self {
            name: r.name.clone(),
            mse: sequence_mse(step, &r.name)?,
            oracle_mse,
            near_truth_used: near_truth_used(&r.detections, &r.used, truth, radius),
            covered: covered(&r.track, truth),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A radius of `m` metres whatever the sensor.
    fn lidar(m: f64) -> LabelRadius {
        LabelRadius {
            metres: m,
            radar_fraction: 0.0,
        }
    }
    use mmuav_core::Sensor;
    use mmuav_eval::{evaluate, EvalConfig};
    use mmuav_io::csv::ResultRow;

    fn t(us: i64) -> Timestamp {
        Timestamp::from_micros(us)
    }

    /// The UAV along x at 10 m/s, sampled every 100 ms from 0 to 1 s.
    fn truth() -> Truth {
        let samples = (0..=10)
            .map(|i| Stamped::new(t(i * 100_000), Point::new(i as f64, 0.0, 0.0)))
            .collect();
        Truth::new(samples, 500_000)
    }

    fn det(us: i64, x: f64, y: f64, z: f64) -> Detection {
        Detection {
            t: t(us),
            position: Point::new(x, y, z),
            sensor: Sensor::Lidar360,
            score: 1.0,
            n_points: 10,
        }
    }

    #[test]
    fn near_truth_used_counts_the_used_share_of_the_detections_near_the_truth() {
        let dets = [
            det(50_000, 0.5, 1.5, 0.0), // exactly 1.5 m from the truth (0.5, 0, 0): near
            det(150_000, 1.5, 0.0, 1.6), // 1.6 m: not near, though used
            det(200_000, 2.0, 0.0, 0.0), // near, not used
            det(2_000_000, 20.0, 0.0, 0.0), // after the truth: no truth to be near, though used
            det(300_000, 3.2, 0.0, 0.0), // near, used
        ];
        let used = [true, true, false, true, true];
        let share = near_truth_used(&dets, &used, &truth(), &lidar(1.5)).unwrap();
        assert!((share - 2.0 / 3.0).abs() < 1e-12, "{share}");
        // A tighter radius leaves only the two detections on the truth, one of them used.
        assert_eq!(
            near_truth_used(&dets, &used, &truth(), &lidar(0.5)),
            Some(0.5)
        );
        // Nothing near the truth, or no truth at all: no share.
        assert_eq!(
            near_truth_used(&dets[1..2], &used[1..2], &truth(), &lidar(1.5)),
            None
        );
        assert_eq!(
            near_truth_used(&dets, &used, &Truth::default(), &lidar(1.5)),
            None
        );
    }

    #[test]
    fn covered_counts_truth_samples_with_a_track_point_within_250_ms() {
        let pt = |us: i64| Stamped::new(t(us), Point::new(0.0, 0.0, 0.0));
        let tr = truth();
        // 300 ms covers the samples 100..=500 ms; 400 ms those up to 600 ms.
        assert_eq!(covered(&[pt(300_000), pt(400_000)], &tr), Some(6.0 / 11.0));
        // 750 ms: 500 ms is exactly 250 ms away and counts, 1000 ms too.
        assert_eq!(covered(&[pt(750_000)], &tr), Some(6.0 / 11.0));
        // In any order: together they cover all but the first sample.
        let all = [pt(750_000), pt(300_000), pt(400_000)];
        assert_eq!(covered(&all, &tr), Some(10.0 / 11.0));
        assert_eq!(covered(&[], &tr), Some(0.0));
        assert_eq!(covered(&all, &Truth::default()), None);
    }

    #[test]
    fn sequence_mse_reads_one_sequence_of_the_scoring_and_mean_of_skips_missing_values() {
        let row = |seq: &str, us: i64, x: f64| ResultRow {
            sequence: seq.to_string(),
            t: t(us),
            position: Some(Point::new(x, 0.0, 0.0)),
            class: None,
        };
        let truth = [row("a", 0, 0.0), row("a", 100, 0.0), row("b", 0, 0.0)];
        let pred = [row("a", 0, 1.0), row("a", 100, 0.0), row("b", 0, 2.0)];
        let rep = evaluate(&pred, &truth, EvalConfig::default()).unwrap();
        assert_eq!(sequence_mse(&rep, "a"), Some(0.5));
        assert_eq!(sequence_mse(&rep, "b"), Some(4.0));
        assert_eq!(sequence_mse(&rep, "c"), None);
        assert_eq!(mean_of([Some(1.0), None, Some(0.5)]), Some(0.75));
        assert_eq!(mean_of([None, None]), None);
    }

    #[test]
    fn figures_of_a_sequence_combine_its_answer_and_both_scorings() {
        let dets = vec![det(100_000, 1.0, 0.0, 0.0), det(200_000, 2.0, 0.0, 0.0)];
        let r = SequenceResult {
            name: "a".to_string(),
            queries: vec![t(0)],
            positions: vec![Point::new(0.0, 0.0, 3.0)],
            class: None,
            detections: dets,
            used: vec![false, true],
            track: vec![Stamped::new(t(1_000_000), Point::origin())],
            fallback: None,
            timings: crate::run::Timings::default(),
            lidar_type: None,
            type_stage: None,
            candidate_cap: None,
        };
        let row = |x: f64| ResultRow {
            sequence: "a".to_string(),
            t: t(0),
            position: Some(Point::new(x, 0.0, 0.0)),
            class: None,
        };
        let truth_rows = [row(0.0)];
        let step = evaluate(&[row(3.0)], &truth_rows, EvalConfig::default()).unwrap();
        let oracle = evaluate(&[row(1.0)], &truth_rows, EvalConfig::default()).unwrap();
        let f = SequenceFigures::of(&r, &truth(), &lidar(1.5), &step, Some(&oracle)).unwrap();
        // Without an oracle, the same figures less its MSE.
        let no_oracle = SequenceFigures::of(&r, &truth(), &lidar(1.5), &step, None).unwrap();
        assert_eq!(
            no_oracle,
            SequenceFigures {
                oracle_mse: None,
                ..f.clone()
            }
        );
        assert_eq!(
            f,
            SequenceFigures {
                name: "a".to_string(),
                mse: 9.0,
                oracle_mse: Some(1.0),
                near_truth_used: Some(0.5),
                // The track's one point at 1 s covers the samples from 800 ms.
                covered: Some(3.0 / 11.0),
            }
        );
        let other = evaluate(
            &[],
            &[ResultRow {
                sequence: "b".to_string(),
                ..row(0.0)
            }],
            EvalConfig::default(),
        )
        .unwrap();
        assert_eq!(
            SequenceFigures::of(&r, &truth(), &lidar(1.5), &other, Some(&oracle)),
            None
        );
    }
}
