//! Detection quality against the truth: precision = kept detections within the label distance
//! of the truth at their time / kept detections (at times the truth covers); recall = truth
//! samples with such a detection within ±`window_us` / truth samples. Recall counts every
//! truth sample, also where the UAV is out of every sensor's view, so it is a floor.

use crate::label::Truth;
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
        .filter(|s| {
            let i = tp_times.partition_point(|t| t.since(s.t) < -window_us);
            tp_times.get(i).is_some_and(|t| t.since(s.t) <= window_us)
        })
        .count();
    c
}
