//! The `Hypothesiser` concept: for a predicted track and candidate detections, the gated
//! track–detection hypotheses with their association cost. `GatingHypothesiser` gates either
//! by a chi-square threshold on the squared Mahalanobis distance or, as the original code
//! did, by a Euclidean radius (cost = distance in metres, miss cost = the radius).
//!
//! With the chi-square gate the cost is the negative log-likelihood ratio of "this detection
//! is the track's" against clutter, `-(ln(P_D / lambda) + ln N(z; Hx, S))`, and the miss cost
//! `-ln(1 - P_D)`: the same terms as the track score. Plain `d^2` as cost would let a vague
//! new track (large `S`, hence small `d^2`) steal a detection from a converged track; the
//! `ln det S` inside the likelihood prevents that.

use mmuav_core::Detection;
use serde::{Deserialize, Serialize};

use crate::models::{GaussianState, MeasMatrix, MeasVector};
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

/// Builds gated hypotheses (Stone Soup's `Hypothesiser`).
pub trait Hypothesiser: Send + Sync {
    /// Radius around the predicted position outside which no detection whose noise has
    /// `trace(R) <= max_noise_trace` can pass the gate; the tracker uses it to skip pairs
    /// cheaply. `f64::INFINITY` disables that pre-gating.
    fn search_radius(&self, predicted: &GaussianState, max_noise_trace: f64) -> f64;

    /// Gate test of one predicted state against measurement `z` with noise `r`: `Some` when
    /// the pair passes the gate.
    fn test(
        &self,
        updater: &dyn Updater,
        predicted: &GaussianState,
        z: &MeasVector,
        r: &MeasMatrix,
    ) -> Option<PairScore>;

    /// Cost of leaving a track without detection in a scan (the data associator's
    /// non-assignment cost).
    fn miss_cost(&self) -> f64;

    /// All gated hypotheses of one track against `detections` with noises `noises`
    /// (appended to `out`, ordered by detection index).
    fn hypothesise(
        &self,
        updater: &dyn Updater,
        track: usize,
        predicted: &GaussianState,
        detections: &[Detection],
        noises: &[MeasMatrix],
        out: &mut Vec<Hypothesis>,
    ) {
        for (d, (det, r)) in detections.iter().zip(noises).enumerate() {
            let z = det.position.coords;
            if let Some(s) = self.test(updater, predicted, &z, r) {
                out.push(Hypothesis {
                    track,
                    detection: d,
                    cost: s.cost,
                    mahalanobis_sq: s.mahalanobis_sq,
                    distance: s.distance,
                });
            }
        }
    }
}

/// Gates by [`Gate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GatingHypothesiser {
    pub gate: Gate,
    /// P_D, for the likelihood cost of the chi-square gate.
    pub detection_probability: f64,
    /// lambda (clutter per m^3), for the likelihood cost of the chi-square gate.
    pub clutter_density: f64,
}

impl GatingHypothesiser {
    pub fn new(gate: Gate, detection_probability: f64, clutter_density: f64) -> Self {
        Self {
            gate,
            detection_probability,
            clutter_density,
        }
    }
}

impl Hypothesiser for GatingHypothesiser {
    fn search_radius(&self, predicted: &GaussianState, max_noise_trace: f64) -> f64 {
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

    fn test(
        &self,
        updater: &dyn Updater,
        predicted: &GaussianState,
        z: &MeasVector,
        r: &MeasMatrix,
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
                let cost = -((self.detection_probability / self.clutter_density).ln()
                    + innov.log_likelihood());
                Some(PairScore {
                    cost,
                    mahalanobis_sq: d2,
                    distance,
                })
            }
        }
    }

    fn miss_cost(&self) -> f64 {
        match self.gate {
            Gate::ChiSquare { .. } => -(1.0 - self.detection_probability).ln(),
            Gate::Euclidean { radius } => radius,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::{StateMatrix, StateVector};
    use crate::updater::KalmanUpdater;
    use mmuav_core::Timestamp;

    fn state() -> GaussianState {
        GaussianState::new(
            Timestamp::from_micros(0),
            StateVector::zeros(),
            StateMatrix::identity() * 0.25,
        )
    }

    #[test]
    fn chi_square_gate_and_search_radius() {
        let h = GatingHypothesiser::new(Gate::ChiSquare { threshold: 9.0 }, 0.5, 1e-3);
        // S = P_pos + R = I.
        let r = MeasMatrix::identity() * 0.75;
        // d^2 = 4 passes, d^2 = 16 fails.
        let near = h
            .test(
                &KalmanUpdater,
                &state(),
                &MeasVector::new(2.0, 0.0, 0.0),
                &r,
            )
            .unwrap();
        assert!((near.mahalanobis_sq - 4.0).abs() < 1e-12);
        assert!((near.distance - 2.0).abs() < 1e-12);
        // cost = -(ln(0.5 / 1e-3) - (4 + ln det I + 3 ln 2 pi) / 2)
        let expect = -(500.0_f64.ln() - 0.5 * (4.0 + 3.0 * (2.0 * std::f64::consts::PI).ln()));
        assert!((near.cost - expect).abs() < 1e-12);
        let far = MeasVector::new(0.0, 4.0, 0.0);
        assert!(h.test(&KalmanUpdater, &state(), &far, &r).is_none());
        // The search radius bounds every passing pair: sqrt(9 * (0.75 + 2.25)).
        let rad = h.search_radius(&state(), 2.25);
        assert!((rad - 27.0_f64.sqrt()).abs() < 1e-12);
        assert!(rad >= 3.0);
        assert!((h.miss_cost() - 2.0_f64.ln()).abs() < 1e-12);
    }

    #[test]
    fn euclidean_gate() {
        let h = GatingHypothesiser::new(Gate::Euclidean { radius: 3.0 }, 0.5, 1e-3);
        let r = MeasMatrix::identity() * 1e-3;
        let a = h.test(
            &KalmanUpdater,
            &state(),
            &MeasVector::new(0.0, 2.9, 0.0),
            &r,
        );
        assert!((a.map(|s| s.cost).unwrap_or(0.0) - 2.9).abs() < 1e-12);
        let b = h.test(
            &KalmanUpdater,
            &state(),
            &MeasVector::new(0.0, 3.1, 0.0),
            &r,
        );
        assert!(b.is_none());
        assert_eq!(h.miss_cost(), 3.0);
    }
}
