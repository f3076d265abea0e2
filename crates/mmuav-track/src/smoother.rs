//! The `Smoother` concept: fixed-interval smoothing of a track's stored history.
//! `RtsSmoother` is the Rauch–Tung–Striebel backward pass over the filtered and predicted
//! states the tracker stores per step, with the tracker's own predictor (so that a swapped
//! motion model cannot go out of step); it is the model-based alternative to the B-spline
//! smoothing of `mmuav-smooth`.

use std::sync::Arc;

use nalgebra::Cholesky;

use crate::error::TrackError;
use crate::models::{symmetrise, GaussianState};
use crate::predictor::Predictor;
use crate::track::{PointKind, TrackPoint, TrackStep};

/// Smooths a track history (Stone Soup's `Smoother`).
pub trait Smoother: Send + Sync {
    /// One smoothed state per step, same times.
    fn smooth(&self, steps: &[TrackStep]) -> Result<Vec<GaussianState>, TrackError>;

    /// The steps, smoothed, as [`TrackPoint`]s.
    fn smooth_points(&self, steps: &[TrackStep]) -> Result<Vec<TrackPoint>, TrackError> {
        let smoothed = self.smooth(steps)?;
        Ok(steps
            .iter()
            .zip(smoothed)
            .map(|(s, g)| TrackPoint::from_state(&g, PointKind::of(&s.kind)))
            .collect())
    }
}

/// Rauch–Tung–Striebel smoother for the motion model the track was filtered with.
#[derive(Clone)]
pub struct RtsSmoother {
    predictor: Arc<dyn Predictor>,
}

impl std::fmt::Debug for RtsSmoother {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RtsSmoother").finish_non_exhaustive()
    }
}

impl RtsSmoother {
    /// The smoother of tracks filtered with `predictor` (use [`crate::Tracker::smoother`] for
    /// a tracker's tracks).
    pub fn new(predictor: Arc<dyn Predictor>) -> Self {
        Self { predictor }
    }
}

impl Smoother for RtsSmoother {
    fn smooth(&self, steps: &[TrackStep]) -> Result<Vec<GaussianState>, TrackError> {
        let mut out: Vec<GaussianState> = steps.iter().map(|s| s.filtered.clone()).collect();
        // Backward: x_s[k] = x_f[k] + C (x_s[k+1] - x_p[k+1]),
        // P_s[k] = P_f[k] + C (P_s[k+1] - P_p[k+1]) C^T, C = P_f[k] F^T P_p[k+1]^-1.
        for k in (0..steps.len().saturating_sub(1)).rev() {
            let next = &steps[k + 1];
            let pred = next.predicted.as_ref().ok_or(TrackError::BadHistory(
                "step without prediction after the first",
            ))?;
            let filt = &steps[k].filtered;
            let f = self.predictor.transition(next.t.secs_since(steps[k].t));
            let chol = Cholesky::new(pred.covariance)
                .ok_or(TrackError::NotPositiveDefinite("predicted covariance"))?;
            let c = chol.solve(&(f * filt.covariance)).transpose();
            let (xs1, ps1) = (out[k + 1].mean, out[k + 1].covariance);
            let mean = filt.mean + c * (xs1 - pred.mean);
            let cov = filt.covariance + c * (ps1 - pred.covariance) * c.transpose();
            out[k] = GaussianState::new(filt.t, mean, symmetrise(&cov));
        }
        Ok(out)
    }
}
