//! One sequence made ready to draw and tabulate: finite points sorted by time, the time origin,
//! the detections grouped by sensor (thinned when there are very many), the error series, its
//! statistics and worst stretches.

use std::collections::BTreeMap;

use crate::analysis::{self, ErrorSample, ErrorStats, Stretch};
use crate::model::{SensorDetection, SequenceReport, TimedPoint};

/// Most detection markers drawn per plot; beyond this every k-th detection is drawn.
pub const MAX_MARKERS: usize = 6000;
/// Worst stretches listed per sequence.
pub const WORST_STRETCHES: usize = 3;

/// Sensors in the order they are drawn and listed: the rig's three first, then others by name.
const KNOWN_SENSORS: [&str; 3] = ["mid360", "avia", "radar"];

/// A sequence prepared for the page.
pub struct SeqView<'a> {
    pub seq: &'a SequenceReport,
    /// Time origin, µs: the first finite time of the estimate, truth or detections.
    pub t0: Option<i64>,
    /// The estimate sorted by time, split into runs of plausible points (a line breaks at a
    /// non-finite or implausible point).
    pub estimate_runs: Vec<Vec<TimedPoint>>,
    /// The plausible truth, sorted by time.
    pub truth: Vec<TimedPoint>,
    /// Plausible detections by sensor, sorted by time, thinned to [`MAX_MARKERS`] in all.
    pub detections: Vec<(String, Vec<&'a SensorDetection>)>,
    /// Plausible detections before thinning.
    pub n_detections: usize,
    /// Detections drawn (after thinning).
    pub n_drawn: usize,
    pub errors: Vec<ErrorSample>,
    pub stats: Option<ErrorStats>,
    pub threshold: f64,
    pub stretches: Vec<Stretch>,
    /// Points and detections skipped for non-finite coordinates.
    pub skipped: usize,
    /// Points and detections left out because a finite coordinate lies beyond
    /// ±[`crate::PLAUSIBLE_M`].
    pub implausible: usize,
}

/// Points and detections of `seq` with a non-finite coordinate.
fn non_finite(seq: &SequenceReport) -> usize {
    seq.estimate.iter().filter(|p| !p.is_finite()).count()
        + seq.truth.iter().filter(|p| !p.is_finite()).count()
        + seq.detections.iter().filter(|d| !d.is_finite()).count()
}

impl<'a> SeqView<'a> {
    pub fn new(seq: &'a SequenceReport) -> Self {
        let mut estimate_all: Vec<TimedPoint> = seq.estimate.clone();
        estimate_all.sort_by_key(|p| p.t_us);
        let mut estimate_runs: Vec<Vec<TimedPoint>> = Vec::new();
        let mut run: Vec<TimedPoint> = Vec::new();
        for p in estimate_all {
            if p.is_plausible() {
                run.push(p);
            } else if !run.is_empty() {
                estimate_runs.push(std::mem::take(&mut run));
            }
        }
        if !run.is_empty() {
            estimate_runs.push(run);
        }
        let n_estimate: usize = estimate_runs.iter().map(Vec::len).sum();

        let truth = analysis::clean_points(&seq.truth);

        let mut finite: Vec<&SensorDetection> =
            seq.detections.iter().filter(|d| d.is_plausible()).collect();
        finite.sort_by(|a, b| a.t_us.cmp(&b.t_us).then(a.sensor.cmp(&b.sensor)));
        let n_detections = finite.len();
        let stride = n_detections.div_ceil(MAX_MARKERS).max(1);
        let mut groups: BTreeMap<(usize, String), Vec<&SensorDetection>> = BTreeMap::new();
        let mut n_drawn = 0;
        for d in finite.iter().step_by(stride) {
            let rank = KNOWN_SENSORS
                .iter()
                .position(|k| *k == d.sensor)
                .unwrap_or(KNOWN_SENSORS.len());
            groups.entry((rank, d.sensor.clone())).or_default().push(d);
            n_drawn += 1;
        }
        let detections = groups.into_iter().map(|((_, s), v)| (s, v)).collect();

        let left_out = (seq.estimate.len() - n_estimate)
            + (seq.truth.len() - truth.len())
            + (seq.detections.len() - n_detections);
        let skipped = non_finite(seq);
        let implausible = left_out - skipped;

        let t0 = estimate_runs
            .iter()
            .flatten()
            .map(|p| p.t_us)
            .chain(truth.iter().map(|p| p.t_us))
            .chain(finite.iter().map(|d| d.t_us))
            .min();

        let errors = analysis::error_series(&seq.estimate, &seq.truth);
        let stats = ErrorStats::from_series(&errors);
        let threshold = analysis::stretch_threshold(stats.map_or(0.0, |s| s.rmse));
        let stretches = analysis::worst_stretches(&errors, threshold, WORST_STRETCHES);

        Self {
            seq,
            t0,
            estimate_runs,
            truth,
            detections,
            n_detections,
            n_drawn,
            errors,
            stats,
            threshold,
            stretches,
            skipped,
            implausible,
        }
    }

    /// Seconds since [`SeqView::t0`] (the difference taken exactly, whatever the times).
    pub fn secs(&self, t_us: i64) -> f64 {
        (i128::from(t_us) - i128::from(self.t0.unwrap_or(0))) as f64 / 1e6
    }

    /// Finite estimate points, in time order.
    pub fn estimate_points(&self) -> impl Iterator<Item = &TimedPoint> {
        self.estimate_runs.iter().flatten()
    }

    /// Whether the sequence has any finite truth.
    pub fn has_truth(&self) -> bool {
        !self.truth.is_empty()
    }

    /// The classification outcome: `Some(true)` when both classes are given and agree.
    pub fn class_correct(&self) -> Option<bool> {
        match (&self.seq.class_pred, &self.seq.class_truth) {
            (Some(p), Some(t)) => Some(p.trim().eq_ignore_ascii_case(t.trim())),
            _ => None,
        }
    }
}
