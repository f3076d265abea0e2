//! The `Initiator` concept: starts a tentative track from an unassociated detection and
//! decides M-of-N confirmation (confirmed once it has M hits within its first N counted scans,
//! rejected as soon as that has become impossible).

use mmuav_core::Detection;

use serde::{Deserialize, Serialize};

use crate::models::{GaussianState, MeasMatrix, StateMatrix, StateVector};

/// Outcome of the confirmation logic for a tentative track.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Confirmation {
    Pending,
    Confirmed,
    Rejected,
}

/// Starts and confirms tracks (Stone Soup's `Initiator`).
pub trait Initiator: Send + Sync {
    /// Whether an unassociated `detection` may start a track; `in_gate` says whether it lay
    /// inside some live track's gate.
    fn accepts(&self, detection: &Detection, in_gate: bool) -> bool;
    /// Whether `detection` is one its sensor's detector vouches for (it scores enough to
    /// start a track, wherever it lies).
    fn vouches(&self, detection: &Detection) -> bool;
    /// The first state of a track born from `detection` with measurement noise `r`.
    fn initial_state(&self, detection: &Detection, r: &MeasMatrix) -> GaussianState;
    /// Confirmation verdict for a tentative track with `hits` hits in `scans` counted scans.
    fn confirmation(&self, hits: u32, scans: u32) -> Confirmation;
}

/// Single-point initiation (position from the detection, velocity zero with standard deviation
/// `initial_velocity_sigma` per axis) with M-of-N confirmation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MOfNInitiator {
    /// M: hits needed for confirmation (M >= 1).
    pub confirm_hits: u32,
    /// N: within this many counted scans from birth (N >= M).
    pub confirm_window: u32,
    /// Prior velocity standard deviation of a new track, m/s.
    pub initial_velocity_sigma: f64,
    /// Detections scoring below this start no track.
    pub min_detection_score: f64,
    /// Unassociated detections inside the gate of an existing track start no track (they are
    /// taken as split or duplicate returns of that track, not as a new object).
    pub suppress_in_gates: bool,
}

impl Default for MOfNInitiator {
    fn default() -> Self {
        Self {
            confirm_hits: 3,
            confirm_window: 5,
            initial_velocity_sigma: 10.0,
            min_detection_score: 0.0,
            suppress_in_gates: true,
        }
    }
}

impl MOfNInitiator {
    pub(crate) fn validate(&self) -> Result<(), String> {
        if self.confirm_hits == 0 || self.confirm_window < self.confirm_hits {
            return Err("M-of-N needs 1 <= M <= N".into());
        }
        if !(self.initial_velocity_sigma.is_finite() && self.initial_velocity_sigma > 0.0) {
            return Err("initial_velocity_sigma must be finite and > 0".into());
        }
        if self.min_detection_score.is_nan() {
            return Err("min_detection_score is NaN".into());
        }
        Ok(())
    }
}

impl Initiator for MOfNInitiator {
    fn accepts(&self, detection: &Detection, in_gate: bool) -> bool {
        !(self.suppress_in_gates && in_gate) && self.vouches(detection)
    }

    fn vouches(&self, detection: &Detection) -> bool {
        detection.score >= self.min_detection_score
    }

    fn initial_state(&self, detection: &Detection, r: &MeasMatrix) -> GaussianState {
        let p = detection.position;
        let mean = StateVector::from_column_slice(&[p.x, p.y, p.z, 0.0, 0.0, 0.0]);
        let mut cov = StateMatrix::zeros();
        cov.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
        let vv = self.initial_velocity_sigma * self.initial_velocity_sigma;
        for i in 3..6 {
            cov[(i, i)] = vv;
        }
        GaussianState::new(detection.t, mean, cov)
    }

    fn confirmation(&self, hits: u32, scans: u32) -> Confirmation {
        let (m, n) = (self.confirm_hits, self.confirm_window);
        if hits >= m && scans <= n.max(m) {
            Confirmation::Confirmed
        } else if hits + n.saturating_sub(scans) < m {
            Confirmation::Rejected
        } else {
            Confirmation::Pending
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn m_of_n() {
        let i = MOfNInitiator {
            confirm_hits: 3,
            confirm_window: 5,
            initial_velocity_sigma: 1.0,
            min_detection_score: 0.0,
            suppress_in_gates: true,
        };
        assert_eq!(i.confirmation(1, 1), Confirmation::Pending);
        assert_eq!(i.confirmation(3, 3), Confirmation::Confirmed);
        assert_eq!(i.confirmation(3, 5), Confirmation::Confirmed);
        assert_eq!(i.confirmation(2, 4), Confirmation::Pending);
        assert_eq!(i.confirmation(1, 4), Confirmation::Rejected);
        assert_eq!(i.confirmation(2, 5), Confirmation::Rejected);
        let one = MOfNInitiator {
            confirm_hits: 1,
            confirm_window: 1,
            ..i
        };
        assert_eq!(one.confirmation(1, 1), Confirmation::Confirmed);
    }
}
