//! The `Hypothesiser` concept: for a track predicted to a scan time and the scan's detections
//! at that time, the gated track–detection hypotheses with their association cost, and the
//! track-score rule that goes with that cost.
//!
//! * [`GatingHypothesiser`] pre-gates by a search radius around the prediction (detections
//!   come sorted by `x`, so far clutter costs a binary search), then gates either by a
//!   chi-square threshold on the squared Mahalanobis distance or, as the original code did, by
//!   a Euclidean radius (cost = distance in metres, miss cost = the radius).
//! * [`HysteresisHypothesiser`] wraps another hypothesiser: a tentative track takes only
//!   detections that could start a track, a confirmed one also doubted detections of sensors
//!   that vouched for it, and a doubted hit never raises the track score.
//!
//! With the chi-square gate the cost is the negative log-likelihood ratio of "this detection
//! is the track's" against clutter, `-(ln(P_D / lambda) + ln N(z; Hx, S))`, and the miss cost
//! `-ln(1 - P_D)`: the same terms as the track score ([`ScoreConfig`]). Plain `d^2` as cost
//! would let a vague new track (large `S`, hence small `d^2`) steal a detection from a
//! converged track; the `ln det S` inside the likelihood prevents that.

use mmuav_core::Detection;
use serde::{Deserialize, Serialize};

use crate::models::{GaussianState, MeasMatrix, MeasVector};
use crate::track::Track;
use crate::updater::Updater;

/// How a detection is admitted to a track's gate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Gate {
    /// Squared Mahalanobis distance `y^T S^-1 y <= threshold` (a chi-square quantile with
    /// 3 degrees of freedom: 11.34 is 99 %, 16.27 is 99.9 %).
    ChiSquare { threshold: f64 },
    /// Euclidean distance between predicted and measured position `<= radius` metres.
    Euclidean { radius: f64 },
}

impl Gate {
    pub(crate) fn validate(&self) -> Result<(), String> {
        let v = match self {
            Gate::ChiSquare { threshold } => *threshold,
            Gate::Euclidean { radius } => *radius,
        };
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err("gate threshold must be finite and > 0".into())
        }
    }
}

/// One gated association candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hypothesis {
    /// Index of the track in the tracker's list of live tracks (or in the caller's list).
    pub track: usize,
    /// Index of the detection in the scan.
    pub detection: usize,
    /// Association cost (lower is better) that the data associator minimises.
    pub cost: f64,
    /// Squared Mahalanobis distance of the innovation.
    pub mahalanobis_sq: f64,
    /// Euclidean distance between predicted and measured position, metres.
    pub distance: f64,
}

/// The gate test of one pair, without indices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairScore {
    pub cost: f64,
    pub mahalanobis_sq: f64,
    pub distance: f64,
}

/// The detections of a scan that share one time, as a hypothesiser sees them.
#[derive(Debug, Clone, Copy)]
pub struct Candidates<'a> {
    /// The whole scan.
    pub detections: &'a [Detection],
    /// The measurement noise of each detection of the scan.
    pub noises: &'a [MeasMatrix],
    /// The clutter density at each detection of the scan ([`crate::clutter`]).
    pub clutter: &'a [f64],
    /// Indices into `detections` of this time's detections, sorted by `x`.
    pub by_x: &'a [usize],
    /// Their `x`, in the same order.
    pub xs: &'a [f64],
    /// The largest `trace(R)` among them (NaN ignored).
    pub max_noise_trace: f64,
}

impl Candidates<'_> {
    /// The indices of the detections with `lo <= x <= hi`.
    pub fn x_between(&self, lo: f64, hi: f64) -> &[usize] {
        let a = self.xs.partition_point(|&x| x < lo);
        let b = self.xs.partition_point(|&x| x <= hi);
        self.by_x.get(a..b.max(a)).unwrap_or(&[])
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
        self.hit_in(log_likelihood, detection_score, self.clutter_density)
    }

    /// [`ScoreConfig::hit`] where the clutter density is `clutter_density`.
    pub fn hit_in(&self, log_likelihood: f64, detection_score: f64, clutter_density: f64) -> f64 {
        (self.detection_probability / clutter_density).ln()
            + log_likelihood
            + self.detection_score_weight * Self::logit(detection_score)
    }

    /// Score increment of a counted miss.
    pub fn miss(&self) -> f64 {
        (1.0 - self.detection_probability).ln()
    }

    pub(crate) fn validate(&self) -> Result<(), String> {
        if !(self.detection_probability > 0.0 && self.detection_probability < 1.0) {
            return Err("detection_probability must be in (0, 1)".into());
        }
        if !(self.clutter_density.is_finite() && self.clutter_density > 0.0) {
            return Err("clutter_density must be finite and > 0".into());
        }
        if !self.detection_score_weight.is_finite() {
            return Err("detection_score_weight must be finite".into());
        }
        Ok(())
    }
}

/// Builds gated hypotheses and scores what they do to a track (Stone Soup's
/// `Hypothesiser`, with the track score of the same likelihood terms).
pub trait Hypothesiser: Send + Sync {
    /// Appends to `out` the gated hypotheses of `track` (index `track_index`), predicted to
    /// the candidates' time as `predicted`, against `candidates`, in order of detection `x`.
    fn hypothesise(
        &self,
        updater: &dyn Updater,
        track_index: usize,
        track: &Track,
        predicted: &GaussianState,
        candidates: &Candidates<'_>,
        out: &mut Vec<Hypothesis>,
    );

    /// Cost of leaving a track without detection in a scan (the data associator's
    /// non-assignment cost).
    fn miss_cost(&self) -> f64;

    /// Track-score increment of a hit whose innovation has log-likelihood
    /// `log_likelihood`, by a detection scoring `detection_score` where the clutter density is
    /// `clutter_density`.
    fn hit_score(&self, log_likelihood: f64, detection_score: f64, clutter_density: f64) -> f64;

    /// Track-score increment of a counted miss.
    fn miss_score(&self) -> f64;

    /// Track score at birth from a detection scoring `detection_score`.
    fn birth_score(&self, detection_score: f64) -> f64;
}

/// Keeps, in order, those of the hypotheses appended since `first` that pass `keep`: how a
/// wrapping hypothesiser filters what its inner one produced.
pub fn retain_appended(
    out: &mut Vec<Hypothesis>,
    first: usize,
    mut keep: impl FnMut(&Hypothesis) -> bool,
) {
    let mut kept = first;
    for i in first..out.len() {
        let h = out[i];
        if keep(&h) {
            out[kept] = h;
            kept += 1;
        }
    }
    out.truncate(kept);
}

/// Gates by [`Gate`]; costs and scores by [`ScoreConfig`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GatingHypothesiser {
    pub gate: Gate,
    /// P_D and lambda set the likelihood cost of the chi-square gate, and the track score.
    pub score: ScoreConfig,
    /// Where each sensor sees: outside, a detection of it is worth the outside P_D.
    pub fields_of_view: Option<crate::fov::FieldsOfView>,
}

impl GatingHypothesiser {
    pub fn new(gate: Gate, score: ScoreConfig) -> Self {
        Self {
            gate,
            score,
            fields_of_view: None,
        }
    }

    /// With the sensors' fields of view.
    pub fn with_fields_of_view(mut self, fov: Option<crate::fov::FieldsOfView>) -> Self {
        self.fields_of_view = fov;
        self
    }

    /// Radius around the predicted position outside which no detection whose noise has
    /// `trace(R) <= max_noise_trace` can pass the gate.
    pub fn search_radius(&self, predicted: &GaussianState, max_noise_trace: f64) -> f64 {
        match self.gate {
            // y^T S^-1 y >= |y|^2 / lambda_max(S) >= |y|^2 / trace(S), and
            // trace(S) = trace(P_pos) + trace(R).
            Gate::ChiSquare { threshold } => {
                let p = predicted.covariance;
                let tr = p[(0, 0)] + p[(1, 1)] + p[(2, 2)] + max_noise_trace;
                (threshold * tr).sqrt()
            }
            Gate::Euclidean { radius } => radius,
        }
    }

    /// Gate test of one predicted state against measurement `z` with noise `r`, where the
    /// clutter density is `clutter_density` and the sensor detects the track with
    /// `detection_probability`: `Some` when the pair passes the gate.
    pub fn test(
        &self,
        updater: &dyn Updater,
        predicted: &GaussianState,
        z: &MeasVector,
        r: &MeasMatrix,
        (clutter_density, detection_probability): (f64, f64),
    ) -> Option<PairScore> {
        let dz = z - predicted.mean.fixed_rows::<3>(0);
        let distance = dz.norm();
        match self.gate {
            Gate::Euclidean { radius } => {
                if distance.is_nan() || distance > radius {
                    return None;
                }
                let mahalanobis_sq = updater
                    .innovation(predicted, z, r)
                    .map_or(f64::INFINITY, |i| i.mahalanobis_sq);
                Some(PairScore {
                    cost: distance,
                    mahalanobis_sq,
                    distance,
                })
            }
            Gate::ChiSquare { threshold } => {
                let innov = updater.innovation(predicted, z, r).ok()?;
                let d2 = innov.mahalanobis_sq;
                if d2.is_nan() || d2 > threshold {
                    return None;
                }
                let cost =
                    -((detection_probability / clutter_density).ln() + innov.log_likelihood());
                Some(PairScore {
                    cost,
                    mahalanobis_sq: d2,
                    distance,
                })
            }
        }
    }
}

impl Hypothesiser for GatingHypothesiser {
    fn hypothesise(
        &self,
        updater: &dyn Updater,
        track_index: usize,
        _track: &Track,
        predicted: &GaussianState,
        candidates: &Candidates<'_>,
        out: &mut Vec<Hypothesis>,
    ) {
        let radius = self.search_radius(predicted, candidates.max_noise_trace);
        let (px, py, pz) = (predicted.mean[0], predicted.mean[1], predicted.mean[2]);
        for &d in candidates.x_between(px - radius, px + radius) {
            let (Some(det), Some(r), Some(&lambda)) = (
                candidates.detections.get(d),
                candidates.noises.get(d),
                candidates.clutter.get(d),
            ) else {
                debug_assert!(false, "candidate index {d} outside the scan");
                continue;
            };
            let p = &det.position;
            if (p.y - py).abs() > radius || (p.z - pz).abs() > radius {
                continue;
            }
            let pd = self
                .fields_of_view
                .map_or(self.score.detection_probability, |f| {
                    f.detection_probability(det.sensor, predicted, self.score.detection_probability)
                });
            if let Some(ps) = self.test(updater, predicted, &p.coords, r, (lambda, pd)) {
                out.push(Hypothesis {
                    track: track_index,
                    detection: d,
                    cost: ps.cost,
                    mahalanobis_sq: ps.mahalanobis_sq,
                    distance: ps.distance,
                });
            }
        }
    }

    fn miss_cost(&self) -> f64 {
        match self.gate {
            Gate::ChiSquare { .. } => -(1.0 - self.score.detection_probability).ln(),
            Gate::Euclidean { radius } => radius,
        }
    }

    fn hit_score(&self, log_likelihood: f64, detection_score: f64, clutter_density: f64) -> f64 {
        self.score
            .hit_in(log_likelihood, detection_score, clutter_density)
    }

    fn miss_score(&self) -> f64 {
        self.score.miss()
    }

    fn birth_score(&self, detection_score: f64) -> f64 {
        self.score.birth(detection_score)
    }
}

/// Hysteresis on the detection score around another hypothesiser: a tentative track takes
/// only detections scoring at least `birth_score` (those that could start a track), a
/// confirmed one also detections scoring at least `continuation_score` from sensors that
/// vouched for it ([`Track::trusted`]). A confirmed UAV track then lives through a stretch the
/// classifier doubts, while doubtful detections alone never make a track. A doubted hit
/// (scoring below `birth_score`, or NaN) never raises the track score: it adds
/// `min(0, increment)`, so the score ranks tracks by the evidence that vouched for them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HysteresisHypothesiser<H> {
    pub inner: H,
    pub birth_score: f64,
    pub continuation_score: f64,
}

impl<H: Hypothesiser> HysteresisHypothesiser<H> {
    /// The score a detection of `det`'s sensor needs to update `track`.
    fn needs(&self, track: &Track, det: &Detection) -> f64 {
        if track.is_confirmed() && track.trusted().contains(det.sensor) {
            self.continuation_score
        } else {
            self.birth_score
        }
    }
}

impl<H: Hypothesiser> Hypothesiser for HysteresisHypothesiser<H> {
    fn hypothesise(
        &self,
        updater: &dyn Updater,
        track_index: usize,
        track: &Track,
        predicted: &GaussianState,
        candidates: &Candidates<'_>,
        out: &mut Vec<Hypothesis>,
    ) {
        let first = out.len();
        self.inner
            .hypothesise(updater, track_index, track, predicted, candidates, out);
        // The hypotheses whose detection scores enough (NaN passes here and counts as
        // doubted in the score).
        retain_appended(out, first, |h| {
            candidates
                .detections
                .get(h.detection)
                .is_some_and(|d| d.score.is_nan() || d.score >= self.needs(track, d))
        });
    }

    fn miss_cost(&self) -> f64 {
        self.inner.miss_cost()
    }

    fn hit_score(&self, log_likelihood: f64, detection_score: f64, clutter_density: f64) -> f64 {
        let inc = self
            .inner
            .hit_score(log_likelihood, detection_score, clutter_density);
        let doubted = detection_score.is_nan() || detection_score < self.birth_score;
        if doubted {
            inc.min(0.0)
        } else {
            inc
        }
    }

    fn miss_score(&self) -> f64 {
        self.inner.miss_score()
    }

    fn birth_score(&self, detection_score: f64) -> f64 {
        self.inner.birth_score(detection_score)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::{StateMatrix, StateVector};
    use crate::updater::KalmanUpdater;
    use mmuav_core::Timestamp;

    fn score(detection_probability: f64, clutter_density: f64) -> ScoreConfig {
        ScoreConfig {
            detection_probability,
            clutter_density,
            detection_score_weight: 1.0,
        }
    }

    fn state() -> GaussianState {
        GaussianState::new(
            Timestamp::from_micros(0),
            StateVector::zeros(),
            StateMatrix::identity() * 0.25,
        )
    }

    #[test]
    fn chi_square_gate_and_search_radius() {
        let h = GatingHypothesiser::new(Gate::ChiSquare { threshold: 9.0 }, score(0.5, 1e-3));
        // S = P_pos + R = I.
        let r = MeasMatrix::identity() * 0.75;
        // d^2 = 4 passes, d^2 = 16 fails.
        let near = h
            .test(
                &KalmanUpdater,
                &state(),
                &MeasVector::new(2.0, 0.0, 0.0),
                &r,
                (1e-3, 0.5),
            )
            .unwrap();
        assert!((near.mahalanobis_sq - 4.0).abs() < 1e-12);
        assert!((near.distance - 2.0).abs() < 1e-12);
        // cost = -(ln(0.5 / 1e-3) - (4 + ln det I + 3 ln 2 pi) / 2)
        let expect = -(500.0_f64.ln() - 0.5 * (4.0 + 3.0 * (2.0 * std::f64::consts::PI).ln()));
        assert!((near.cost - expect).abs() < 1e-12);
        // Ten times the clutter density costs ln 10 more.
        let dense = h
            .test(
                &KalmanUpdater,
                &state(),
                &MeasVector::new(2.0, 0.0, 0.0),
                &r,
                (1e-2, 0.5),
            )
            .unwrap();
        assert!((dense.cost - expect - 10f64.ln()).abs() < 1e-12);
        let far = MeasVector::new(0.0, 4.0, 0.0);
        assert!(h
            .test(&KalmanUpdater, &state(), &far, &r, (1e-3, 0.5))
            .is_none());
        // The search radius bounds every passing pair: sqrt(9 * (0.75 + 2.25)).
        let rad = h.search_radius(&state(), 2.25);
        assert!((rad - 27.0_f64.sqrt()).abs() < 1e-12);
        assert!(rad >= 3.0);
        assert!((h.miss_cost() - 2.0_f64.ln()).abs() < 1e-12);
    }

    #[test]
    fn euclidean_gate() {
        let h = GatingHypothesiser::new(Gate::Euclidean { radius: 3.0 }, score(0.5, 1e-3));
        let r = MeasMatrix::identity() * 1e-3;
        let a = h.test(
            &KalmanUpdater,
            &state(),
            &MeasVector::new(0.0, 2.9, 0.0),
            &r,
            (1e-4, 0.5),
        );
        assert!((a.map(|s| s.cost).unwrap_or(0.0) - 2.9).abs() < 1e-12);
        let b = h.test(
            &KalmanUpdater,
            &state(),
            &MeasVector::new(0.0, 3.1, 0.0),
            &r,
            (1e-4, 0.5),
        );
        assert!(b.is_none());
        assert_eq!(h.miss_cost(), 3.0);
    }
}
