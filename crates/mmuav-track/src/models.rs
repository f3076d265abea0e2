//! State and measurement models: the 6-D constant-velocity motion model with
//! continuous white-noise acceleration, the position measurement `z = H x + v` with
//! `H = [I 0]`, and the per-sensor measurement noise `R` (constant Cartesian diagonal for the
//! lidars, range/azimuth/elevation sigmas rotated into Cartesian for the radar).

use mmuav_core::{Detection, Point, Sensor, Timestamp, Vec3};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// State vector `(x, y, z, vx, vy, vz)`, metres and metres per second.
pub type StateVector = SVector<f64, 6>;
/// 6x6 state covariance.
pub type StateMatrix = SMatrix<f64, 6, 6>;
/// Measurement vector (a position).
pub type MeasVector = SVector<f64, 3>;
/// 3x3 measurement / innovation covariance.
pub type MeasMatrix = SMatrix<f64, 3, 3>;

/// A Gaussian state estimate at a time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaussianState {
    pub t: Timestamp,
    pub mean: StateVector,
    pub covariance: StateMatrix,
}

impl GaussianState {
    pub fn new(t: Timestamp, mean: StateVector, covariance: StateMatrix) -> Self {
        Self {
            t,
            mean,
            covariance,
        }
    }

    pub fn position(&self) -> Point {
        Point::new(self.mean[0], self.mean[1], self.mean[2])
    }

    pub fn velocity(&self) -> Vec3 {
        Vec3::new(self.mean[3], self.mean[4], self.mean[5])
    }

    /// The 3x3 position block of the covariance.
    pub fn position_covariance(&self) -> MeasMatrix {
        self.covariance.fixed_view::<3, 3>(0, 0).into_owned()
    }
}

/// Constant-velocity motion with continuous white-noise acceleration of spectral density `q`
/// (m^2/s^3) on each axis, discretised exactly over `dt`:
/// `Q = q [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConstantVelocity {
    pub q: f64,
}

impl ConstantVelocity {
    pub fn new(q: f64) -> Self {
        Self { q }
    }

    /// Transition matrix `F(dt) = [[I, dt I], [0, I]]`.
    pub fn transition(&self, dt: f64) -> StateMatrix {
        let mut f = StateMatrix::identity();
        for i in 0..3 {
            f[(i, i + 3)] = dt;
        }
        f
    }

    /// Process noise `Q(dt)`. A negative `dt` (a backward prediction) uses `|dt|` so that `Q`
    /// stays positive semi-definite.
    pub fn process_noise(&self, dt: f64) -> StateMatrix {
        let dt = dt.abs();
        let q = self.q;
        let (a, b, c) = (q * dt * dt * dt / 3.0, q * dt * dt / 2.0, q * dt);
        let mut m = StateMatrix::zeros();
        for i in 0..3 {
            m[(i, i)] = a;
            m[(i, i + 3)] = b;
            m[(i + 3, i)] = b;
            m[(i + 3, i + 3)] = c;
        }
        m
    }

    /// Predicts `state` to time `t` (`x = F x`, `P = F P F^T + Q`).
    pub fn predict(&self, state: &GaussianState, t: Timestamp) -> GaussianState {
        let dt = t.secs_since(state.t);
        if dt == 0.0 {
            return GaussianState::new(t, state.mean, state.covariance);
        }
        let f = self.transition(dt);
        let mean = f * state.mean;
        let p = f * state.covariance * f.transpose() + self.process_noise(dt);
        GaussianState::new(t, mean, symmetrise(&p))
    }
}

/// `(P + P^T) / 2`: removes round-off asymmetry.
pub fn symmetrise<const N: usize>(p: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (p + p.transpose()) * 0.5
}

/// Measurement noise of one sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SensorNoise {
    /// Constant diagonal `R = diag(variance)` in the rig frame (m^2).
    Cartesian { variance: [f64; 3] },
    /// Noise given in sensor-polar coordinates around `origin`: range sigma (m), azimuth and
    /// elevation sigmas (radians). `R = J diag(sr^2, saz^2, sel^2) J^T + floor I`, with `J` the
    /// Jacobian of the polar-to-Cartesian map at the measured position, so the cross-range
    /// noise grows linearly with range. `floor_variance` keeps `R` positive definite at the
    /// origin.
    Polar {
        origin: [f64; 3],
        range_sigma: f64,
        azimuth_sigma: f64,
        elevation_sigma: f64,
        floor_variance: f64,
    },
}

impl SensorNoise {
    /// Isotropic Cartesian noise of standard deviation `sigma` metres.
    pub fn isotropic(sigma: f64) -> Self {
        let v = sigma * sigma;
        Self::Cartesian {
            variance: [v, v, v],
        }
    }

    /// Isotropic Cartesian noise given by its variance (m^2).
    pub fn isotropic_variance(variance: f64) -> Self {
        Self::Cartesian {
            variance: [variance; 3],
        }
    }

    /// The rig's 77 GHz radar: 0.3 m range, 1.5 deg azimuth and elevation, at the origin, with
    /// a 0.3 m floor in every direction: near the rig the angular noise alone would claim a few
    /// centimetres across the line of sight, finer than the radar resolves (on the real sample a
    /// reflector 0.35 m from the UAV pulled a lidar track away with that claim).
    pub fn radar_default() -> Self {
        Self::Polar {
            origin: [0.0; 3],
            range_sigma: 0.3,
            azimuth_sigma: 1.5_f64.to_radians(),
            elevation_sigma: 1.5_f64.to_radians(),
            floor_variance: 0.09,
        }
    }

    /// `R` for a measurement at `z`.
    pub fn covariance(&self, z: &Point) -> MeasMatrix {
        self.covariance_of_mean(z, 1)
    }

    /// `R` for the mean of `n` independent measurements at `z` (`n` 0 counts as 1): the
    /// sensor's noise divided by `n`; a polar model's floor is not divided.
    pub fn covariance_of_mean(&self, z: &Point, n: usize) -> MeasMatrix {
        let k = 1.0 / n.max(1) as f64;
        match self {
            SensorNoise::Cartesian { variance } => {
                MeasMatrix::from_diagonal(&MeasVector::new(variance[0], variance[1], variance[2]))
                    * k
            }
            SensorNoise::Polar {
                origin,
                range_sigma,
                azimuth_sigma,
                elevation_sigma,
                floor_variance,
            } => {
                let d = z - Point::new(origin[0], origin[1], origin[2]);
                let rho = (d.x * d.x + d.y * d.y).sqrt();
                let r = d.norm();
                let az = d.y.atan2(d.x);
                let el = d.z.atan2(rho);
                let (sa, ca) = az.sin_cos();
                let (se, ce) = el.sin_cos();
                // Columns: d/dr, d/daz, d/del of (r ce ca, r ce sa, r se).
                let j = MeasMatrix::new(
                    ce * ca,
                    -r * ce * sa,
                    -r * se * ca,
                    ce * sa,
                    r * ce * ca,
                    -r * se * sa,
                    se,
                    0.0,
                    r * ce,
                );
                let s = MeasMatrix::from_diagonal(&MeasVector::new(
                    range_sigma * range_sigma,
                    azimuth_sigma * azimuth_sigma,
                    elevation_sigma * elevation_sigma,
                ));
                let rr = j * s * j.transpose() * k + MeasMatrix::identity() * *floor_variance;
                symmetrise(&rr)
            }
        }
    }

    /// `trace(R)` for a measurement at `z` (cheap upper bound on the largest eigenvalue).
    pub fn trace(&self, z: &Point) -> f64 {
        self.covariance(z).trace()
    }

    pub(crate) fn validate(&self, name: &str) -> Result<(), String> {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        match self {
            SensorNoise::Cartesian { variance } => {
                if variance.iter().all(|&v| ok(v)) {
                    Ok(())
                } else {
                    Err(format!("{name}: variances must be finite and > 0"))
                }
            }
            SensorNoise::Polar {
                origin,
                range_sigma,
                azimuth_sigma,
                elevation_sigma,
                floor_variance,
            } => {
                if origin.iter().all(|v| v.is_finite())
                    && ok(*range_sigma)
                    && ok(*azimuth_sigma)
                    && ok(*elevation_sigma)
                    && ok(*floor_variance)
                {
                    Ok(())
                } else {
                    Err(format!(
                        "{name}: polar sigmas and floor must be finite and > 0"
                    ))
                }
            }
        }
    }
}

/// Gives the measurement noise `R` of a detection (Stone Soup's measurement model, reduced
/// to its noise: the measurement matrix is always `H = [I 0]`).
pub trait MeasurementModel: Send + Sync {
    fn noise(&self, detection: &Detection) -> MeasMatrix;
}

/// One noise model per sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorNoiseConfig {
    /// Livox Mid-360.
    pub lidar360: SensorNoise,
    /// Livox Avia.
    pub avia: SensorNoise,
    /// mmWave radar.
    pub radar: SensorNoise,
    /// Any other sensor: the camera (image-derived positions).
    pub other: SensorNoise,
    /// Whether a radar detection is the mean of its `n_points` returns (the radar stage merges
    /// a target's scatter points): its polar noise is then divided by the count (the floor
    /// stays). The returns' noise is independent, so their mean is that much better.
    #[serde(default = "default_true")]
    pub radar_mean_of_points: bool,
}

fn default_true() -> bool {
    true
}

impl Default for SensorNoiseConfig {
    fn default() -> Self {
        Self {
            lidar360: SensorNoise::isotropic(0.1),
            avia: SensorNoise::isotropic(0.1),
            radar: SensorNoise::radar_default(),
            other: SensorNoise::isotropic(2.0),
            radar_mean_of_points: true,
        }
    }
}

impl SensorNoiseConfig {
    /// The same noise for every sensor.
    pub fn uniform(noise: SensorNoise) -> Self {
        Self {
            lidar360: noise.clone(),
            avia: noise.clone(),
            radar: noise.clone(),
            other: noise,
            radar_mean_of_points: false,
        }
    }

    pub fn for_sensor(&self, sensor: Sensor) -> &SensorNoise {
        match sensor {
            Sensor::Lidar360 => &self.lidar360,
            Sensor::Avia => &self.avia,
            Sensor::Radar => &self.radar,
            Sensor::Camera => &self.other,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), String> {
        self.lidar360.validate("lidar360")?;
        self.avia.validate("avia")?;
        self.radar.validate("radar")?;
        self.other.validate("other")
    }
}

impl MeasurementModel for SensorNoiseConfig {
    fn noise(&self, detection: &Detection) -> MeasMatrix {
        let model = self.for_sensor(detection.sensor);
        if self.radar_mean_of_points && detection.sensor == Sensor::Radar {
            model.covariance_of_mean(&detection.position, detection.n_points)
        } else {
            model.covariance(&detection.position)
        }
    }
}

/// The measurement matrix `H = [I 0]` (positions only).
pub fn measurement_matrix() -> SMatrix<f64, 3, 6> {
    let mut h = SMatrix::<f64, 3, 6>::zeros();
    for i in 0..3 {
        h[(i, i)] = 1.0;
    }
    h
}

/// A small bit set of sensors (which sensors have hit a track, which a scan holds).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash, Serialize, Deserialize)]
pub struct SensorSet(u8);

impl SensorSet {
    pub const EMPTY: SensorSet = SensorSet(0);

    fn bit(sensor: Sensor) -> u8 {
        match sensor {
            Sensor::Lidar360 => 1,
            Sensor::Avia => 2,
            Sensor::Radar => 4,
            Sensor::Camera => 8,
        }
    }

    pub fn insert(&mut self, sensor: Sensor) {
        self.0 |= Self::bit(sensor);
    }

    pub fn contains(self, sensor: Sensor) -> bool {
        self.0 & Self::bit(sensor) != 0
    }

    pub fn intersects(self, other: SensorSet) -> bool {
        self.0 & other.0 != 0
    }

    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The sensors in both sets.
    pub fn intersection(self, other: SensorSet) -> SensorSet {
        SensorSet(self.0 & other.0)
    }

    /// The set of `sensors`.
    pub fn of(sensors: &[Sensor]) -> Self {
        let mut s = Self::EMPTY;
        for &m in sensors {
            s.insert(m);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cv_matrices() {
        let m = ConstantVelocity::new(0.6);
        let f = m.transition(2.0);
        assert_eq!(f[(0, 3)], 2.0);
        assert_eq!(f[(3, 0)], 0.0);
        let q = m.process_noise(2.0);
        assert!((q[(0, 0)] - 0.6 * 8.0 / 3.0).abs() < 1e-12);
        assert!((q[(0, 3)] - 0.6 * 4.0 / 2.0).abs() < 1e-12);
        assert!((q[(3, 3)] - 1.2).abs() < 1e-12);
        assert_eq!(q[(0, 1)], 0.0);
    }

    #[test]
    fn polar_noise_grows_with_range_and_is_radial() {
        let n = SensorNoise::Polar {
            origin: [0.0; 3],
            range_sigma: 0.3,
            azimuth_sigma: 1.5_f64.to_radians(),
            elevation_sigma: 1.5_f64.to_radians(),
            floor_variance: 1e-4,
        };
        let near = n.covariance(&Point::new(10.0, 0.0, 0.0));
        let far = n.covariance(&Point::new(100.0, 0.0, 0.0));
        // Along the line of sight: range variance (+ floor), independent of range.
        assert!((near[(0, 0)] - (0.09 + 1e-4)).abs() < 1e-9);
        assert!((far[(0, 0)] - (0.09 + 1e-4)).abs() < 1e-9);
        // Across: (r * sigma_az)^2 grows with r^2.
        let saz = 1.5_f64.to_radians();
        assert!((far[(1, 1)] - ((100.0 * saz).powi(2) + 1e-4)).abs() < 1e-9);
        assert!(far[(1, 1)] > 90.0 * near[(1, 1)]);
        // A diagonal line of sight: the long axis of R points along the cross-range direction.
        let d = n.covariance(&Point::new(70.0, 70.0, 0.0));
        let u = MeasVector::new(1.0, -1.0, 0.0).normalize();
        let radial = MeasVector::new(1.0, 1.0, 0.0).normalize();
        assert!((u.dot(&(d * u)) - ((99.0_f64 * saz).powi(2))).abs() < 0.05);
        assert!((radial.dot(&(d * radial)) - 0.0901).abs() < 1e-6);
    }

    #[test]
    fn sensor_set() {
        let mut s = SensorSet::EMPTY;
        assert!(s.is_empty());
        s.insert(Sensor::Radar);
        assert!(s.contains(Sensor::Radar));
        assert!(!s.contains(Sensor::Avia));
        let mut o = SensorSet::EMPTY;
        o.insert(Sensor::Avia);
        assert!(!s.intersects(o));
        o.insert(Sensor::Radar);
        assert!(s.intersects(o));
    }
}
