//! The `Initiator` concept: starts a tentative track from an unassociated detection and
//! decides M-of-N confirmation (confirmed once it has M hits within its first N counted scans,
//! rejected as soon as that has become impossible).

use mmuav_core::Detection;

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
    /// Whether `detection` may start a track at all.
    fn accepts(&self, detection: &Detection) -> bool;
    /// The first state of a track born from `detection` with measurement noise `r`.
    fn initial_state(&self, detection: &Detection, r: &MeasMatrix) -> GaussianState;
    /// Confirmation verdict for a tentative track with `hits` hits in `scans` counted scans.
    fn confirmation(&self, hits: u32, scans: u32) -> Confirmation;
}

/// Single-point initiation (position from the detection, velocity zero with standard deviation
/// `velocity_sigma` per axis) with M-of-N confirmation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MOfNInitiator {
    /// Hits needed (M >= 1).
    pub m: u32,
    /// Within the first N counted scans (N >= M).
    pub n: u32,
    /// Prior velocity standard deviation, m/s.
    pub velocity_sigma: f64,
    /// Detections scoring below this start no track.
    pub min_score: f64,
}

impl Initiator for MOfNInitiator {
    fn accepts(&self, detection: &Detection) -> bool {
        detection.score >= self.min_score
    }

    fn initial_state(&self, detection: &Detection, r: &MeasMatrix) -> GaussianState {
        let p = detection.position;
        let mean = StateVector::from_column_slice(&[p.x, p.y, p.z, 0.0, 0.0, 0.0]);
        let mut cov = StateMatrix::zeros();
        cov.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
        let vv = self.velocity_sigma * self.velocity_sigma;
        for i in 3..6 {
            cov[(i, i)] = vv;
        }
        GaussianState::new(detection.t, mean, cov)
    }

    fn confirmation(&self, hits: u32, scans: u32) -> Confirmation {
        if hits >= self.m && scans <= self.n.max(self.m) {
            Confirmation::Confirmed
        } else if hits + self.n.saturating_sub(scans) < self.m {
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
            m: 3,
            n: 5,
            velocity_sigma: 1.0,
            min_score: 0.0,
        };
        assert_eq!(i.confirmation(1, 1), Confirmation::Pending);
        assert_eq!(i.confirmation(3, 3), Confirmation::Confirmed);
        assert_eq!(i.confirmation(3, 5), Confirmation::Confirmed);
        assert_eq!(i.confirmation(2, 4), Confirmation::Pending);
        assert_eq!(i.confirmation(1, 4), Confirmation::Rejected);
        assert_eq!(i.confirmation(2, 5), Confirmation::Rejected);
        let one = MOfNInitiator { m: 1, n: 1, ..i };
        assert_eq!(one.confirmation(1, 1), Confirmation::Confirmed);
    }
}
