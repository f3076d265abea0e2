//! Where an object is and how it is turned: a multirotor points its nose along its flight
//! (or turns slowly while it hovers) and tilts its thrust with its acceleration; a bird faces
//! where it flies.

use mmuav_core::{Point, Vec3};
use nalgebra::{Matrix3, Rotation3, Vector3};

/// Gravity, m/s².
const G: f64 = 9.81;
/// Most tilt a multirotor shows, radians (about 30°).
const MAX_TILT: f64 = 0.52;
/// Below this horizontal speed (m/s) the idle heading takes over from the flight direction.
const IDLE_SPEED: f64 = 0.6;

/// Position and attitude (body axes to rig axes) of an object.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    pub position: Point,
    pub rotation: Rotation3<f64>,
}

impl Pose {
    /// Upright, nose towards `yaw` (radians from +x).
    pub fn level(position: Point, yaw: f64) -> Self {
        Pose {
            position,
            rotation: Rotation3::from_axis_angle(&Vector3::z_axis(), yaw),
        }
    }
}

/// A multirotor's attitude: nose along the horizontal `velocity` (towards `idle_yaw` when it
/// barely moves, blending smoothly in between), body z along its thrust (`accel` plus
/// gravity), the tilt at most ~30°.
pub fn multirotor_attitude(velocity: &Vec3, accel: &Vec3, idle_yaw: f64) -> Rotation3<f64> {
    let idle = Vector3::new(idle_yaw.cos(), idle_yaw.sin(), 0.0) * IDLE_SPEED;
    let mut heading = Vector3::new(velocity.x, velocity.y, 0.0) + idle;
    if heading.norm() < 1e-9 {
        heading = idle;
    }
    let horizontal = Vector3::new(accel.x, accel.y, 0.0);
    let limit = G * MAX_TILT.tan();
    let h = if horizontal.norm() > limit {
        horizontal * (limit / horizontal.norm())
    } else {
        horizontal
    };
    let thrust = h + Vector3::new(0.0, 0.0, G);
    let z = thrust.normalize();
    let x = (heading - z * heading.dot(&z)).normalize();
    let y = z.cross(&x);
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]))
}

/// A bird's attitude: level, facing its horizontal velocity (or `+x` when it has none).
pub fn bird_attitude(velocity: &Vec3) -> Rotation3<f64> {
    let yaw = if velocity.x.hypot(velocity.y) > 1e-9 {
        velocity.y.atan2(velocity.x)
    } else {
        0.0
    };
    Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nose_follows_the_flight_and_tilt_the_acceleration() {
        let r = multirotor_attitude(&Vec3::new(0.0, 5.0, 0.0), &Vec3::zeros(), 0.0);
        // Flying along +y at 5 m/s: the nose points nearly along +y (the idle heading pulls a
        // little towards +x), the body is level.
        let nose = r * Vector3::x();
        assert!(nose.y > 0.99 && nose.x > 0.0, "{nose:?}");
        assert!(((r * Vector3::z()) - Vector3::z()).norm() < 1e-9);
        // Accelerating forwards at g·tan(10°) tilts the body 10° forwards.
        let a = G * 10f64.to_radians().tan();
        let r = multirotor_attitude(&Vec3::new(3.0, 0.0, 0.0), &Vec3::new(a, 0.0, 0.0), 0.0);
        let up = r * Vector3::z();
        assert!((up.z.acos().to_degrees() - 10.0).abs() < 1e-6 && up.x > 0.0);
        // A hover turns to its idle heading; absurd accelerations stop at 30°.
        let r = multirotor_attitude(&Vec3::zeros(), &Vec3::new(0.0, 500.0, 0.0), 2.0);
        let nose = r * Vector3::x();
        assert!((nose.y.atan2(nose.x) - 2.0).abs() < 0.3);
        assert!(((r * Vector3::z()).z.acos() - MAX_TILT).abs() < 1e-6);
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-9);
    }
}
