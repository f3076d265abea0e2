//! The `Predictor` concept: moves a Gaussian state to another time under a motion model.
//! `KalmanPredictor` is the linear Kalman prediction under the constant-velocity model.

use mmuav_core::Timestamp;

use crate::models::{ConstantVelocity, GaussianState, StateMatrix};

/// Predicts a state to a time (Stone Soup's `Predictor`).
pub trait Predictor: Send + Sync {
    /// The prior `state` moved to time `t`.
    fn predict(&self, state: &GaussianState, t: Timestamp) -> GaussianState;
    /// The state transition matrix over `dt` seconds (used by the RTS smoother).
    fn transition(&self, dt: f64) -> StateMatrix;
}

/// Linear Kalman prediction under constant velocity with white-noise acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KalmanPredictor {
    pub model: ConstantVelocity,
}

impl KalmanPredictor {
    pub fn new(q: f64) -> Self {
        Self {
            model: ConstantVelocity::new(q),
        }
    }
}

impl Predictor for KalmanPredictor {
    fn predict(&self, state: &GaussianState, t: Timestamp) -> GaussianState {
        self.model.predict(state, t)
    }

    fn transition(&self, dt: f64) -> StateMatrix {
        self.model.transition(dt)
    }
}
