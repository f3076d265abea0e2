//! The `Updater` concept: the Kalman measurement update of a predicted state with a position
//! measurement, returning the posterior and the innovation (residual, its covariance `S`, the
//! squared Mahalanobis distance and `ln det S`).

use nalgebra::Cholesky;

use crate::error::TrackError;
use crate::models::{symmetrise, GaussianState, MeasMatrix, MeasVector, StateMatrix, StateVector};

/// The innovation of one measurement against one predicted state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Innovation {
    /// `z - H x`.
    pub residual: MeasVector,
    /// `S = H P H^T + R`.
    pub covariance: MeasMatrix,
    /// `y^T S^-1 y`.
    pub mahalanobis_sq: f64,
    /// `ln det S`.
    pub log_det: f64,
}

impl Innovation {
    /// Log of the Gaussian likelihood `N(z; Hx, S)`.
    pub fn log_likelihood(&self) -> f64 {
        -0.5 * (self.mahalanobis_sq + self.log_det + 3.0 * (2.0 * std::f64::consts::PI).ln())
    }
}

/// Updates a predicted state with a measurement (Stone Soup's `Updater`).
pub trait Updater: Send + Sync {
    /// The innovation of measurement `z` (noise `r`) against `predicted`, without updating.
    fn innovation(
        &self,
        predicted: &GaussianState,
        z: &MeasVector,
        r: &MeasMatrix,
    ) -> Result<Innovation, TrackError>;

    /// The posterior of `predicted` given `z`, and the innovation.
    fn update(
        &self,
        predicted: &GaussianState,
        z: &MeasVector,
        r: &MeasMatrix,
    ) -> Result<(GaussianState, Innovation), TrackError>;
}

/// The linear Kalman update for `H = [I 0]`, with the Joseph-form covariance update.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct KalmanUpdater;

/// `S`, its Cholesky factor, the residual and the innovation.
fn innovate(
    predicted: &GaussianState,
    z: &MeasVector,
    r: &MeasMatrix,
) -> Result<(Innovation, Cholesky<f64, nalgebra::Const<3>>), TrackError> {
    let residual = z - predicted.mean.fixed_rows::<3>(0);
    let s = symmetrise(&(predicted.covariance.fixed_view::<3, 3>(0, 0) + r));
    let chol = Cholesky::new(s).ok_or(TrackError::NotPositiveDefinite("innovation covariance"))?;
    let l = chol.l_dirty();
    let log_det = 2.0 * (l[(0, 0)].ln() + l[(1, 1)].ln() + l[(2, 2)].ln());
    let mahalanobis_sq = residual.dot(&chol.solve(&residual));
    Ok((
        Innovation {
            residual,
            covariance: s,
            mahalanobis_sq,
            log_det,
        },
        chol,
    ))
}

impl Updater for KalmanUpdater {
    fn innovation(
        &self,
        predicted: &GaussianState,
        z: &MeasVector,
        r: &MeasMatrix,
    ) -> Result<Innovation, TrackError> {
        innovate(predicted, z, r).map(|(i, _)| i)
    }

    fn update(
        &self,
        predicted: &GaussianState,
        z: &MeasVector,
        r: &MeasMatrix,
    ) -> Result<(GaussianState, Innovation), TrackError> {
        let (innov, chol) = innovate(predicted, z, r)?;
        let p = &predicted.covariance;
        // P H^T is the first three columns of P; K = P H^T S^-1 = (S^-1 H P)^T.
        let pht = p.fixed_view::<6, 3>(0, 0).into_owned();
        let k = chol.solve(&pht.transpose()).transpose();
        let mean: StateVector = predicted.mean + k * innov.residual;
        // Joseph form: (I - K H) P (I - K H)^T + K R K^T.
        let mut ikh = StateMatrix::identity();
        for row in 0..6 {
            for col in 0..3 {
                ikh[(row, col)] -= k[(row, col)];
            }
        }
        let cov = ikh * p * ikh.transpose() + k * r * k.transpose();
        Ok((
            GaussianState::new(predicted.t, mean, symmetrise(&cov)),
            innov,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::ConstantVelocity;
    use mmuav_core::Timestamp;

    /// Hand-computed 1-D-per-axis case: prior x = (0,0,0,1,0,0), P = I, dt = 1 s, q = 0.5.
    /// Predicted: pos var 1 + 1 + q/3 = 13/6, cross 1 + q/2 = 5/4, vel var 1 + q = 3/2.
    /// Update with z = (2,0,0), R = 0.5 I: S = 8/3, K = (13/16, 15/32), y = 1.
    #[test]
    fn one_step_predict_update_by_hand() {
        let prior = GaussianState::new(
            Timestamp::from_micros(0),
            StateVector::from_column_slice(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]),
            StateMatrix::identity(),
        );
        let pred = ConstantVelocity::new(0.5).predict(&prior, Timestamp::from_micros(1_000_000));
        assert!((pred.mean[0] - 1.0).abs() < 1e-12);
        assert!((pred.mean[3] - 1.0).abs() < 1e-12);
        assert!((pred.covariance[(0, 0)] - 13.0 / 6.0).abs() < 1e-12);
        assert!((pred.covariance[(0, 3)] - 1.25).abs() < 1e-12);
        assert!((pred.covariance[(3, 0)] - 1.25).abs() < 1e-12);
        assert!((pred.covariance[(3, 3)] - 1.5).abs() < 1e-12);
        assert!(pred.covariance[(0, 1)].abs() < 1e-15);

        let z = MeasVector::new(2.0, 0.0, 0.0);
        let r = MeasMatrix::identity() * 0.5;
        let (post, innov) = KalmanUpdater.update(&pred, &z, &r).unwrap();
        assert!((innov.residual[0] - 1.0).abs() < 1e-12);
        assert!((innov.covariance[(0, 0)] - 8.0 / 3.0).abs() < 1e-12);
        assert!((innov.mahalanobis_sq - 3.0 / 8.0).abs() < 1e-12);
        // ln det S = ln(8/3 * 8/3 * 8/3) (the y and z axes have the same numbers).
        assert!((innov.log_det - 3.0 * (8.0_f64 / 3.0).ln()).abs() < 1e-12);
        assert!((post.mean[0] - (1.0 + 13.0 / 16.0)).abs() < 1e-12);
        assert!((post.mean[3] - (1.0 + 15.0 / 32.0)).abs() < 1e-12);
        assert!(post.mean[1].abs() < 1e-12);
        assert!((post.covariance[(0, 0)] - 13.0 / 32.0).abs() < 1e-12);
        assert!((post.covariance[(0, 3)] - 15.0 / 64.0).abs() < 1e-12);
        assert!((post.covariance[(3, 3)] - (1.5 - 1.5625 * 3.0 / 8.0)).abs() < 1e-12);
        assert_eq!(post.t, pred.t);
    }

    #[test]
    fn singular_innovation_is_an_error() {
        let pred = GaussianState::new(
            Timestamp::from_micros(0),
            StateVector::zeros(),
            StateMatrix::zeros(),
        );
        let r = MeasMatrix::zeros();
        assert!(KalmanUpdater
            .update(&pred, &MeasVector::zeros(), &r)
            .is_err());
    }
}
