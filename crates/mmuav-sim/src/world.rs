//! One sequence's world: the static scene, the UAV (type and trajectory), the moving clutter
//! and the systematic lidar bias, the static returns above the rig and the fixed radar
//! reflectors. The sensors observe it; nothing here is random any more.

use crate::actors::Actor;
use crate::flight::{FlightKind, Trajectory};
use crate::scene::{DynObject, HitKind, Scene, Shape};
use mmuav_core::{Point, Timestamp, UavType, Vec3};

/// Default probability that a lidar ray hitting the UAV gives a return (dark, small parts);
/// a world sets its own ([`crate::SimConfig::lidar_uav_reflect`]).
pub const UAV_LIDAR_REFLECT: f64 = 0.6;

/// Everything the sensors observe in one sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    pub scene: Scene,
    pub uav: UavType,
    /// The UAV's body diagonal without propellers, metres: its type's
    /// ([`UavType::diagonal_m`]), or one size for all types
    /// ([`crate::SimConfig::same_size`]). The lidar's, the radar's and the camera's UAV.
    pub uav_diagonal_m: f64,
    pub flight: FlightKind,
    pub trajectory: Trajectory,
    pub actors: Vec<Actor>,
    /// Sequence start (the flight's time origin).
    pub start: Timestamp,
    /// Scale of [`lidar_bias`].
    pub lidar_bias_scale: f64,
    /// Probability that a lidar ray hitting the UAV gives a return.
    pub uav_reflect: f64,
    /// Static objects inside the Avia's cone (tree tops, masts, roof edges); the Mid-360 does
    /// not reach that high.
    pub avia_statics: Vec<DynObject>,
    /// Fixed radar reflectors (where they are; the radar decides what it sees of them).
    pub radar_reflectors: Vec<Point>,
}

/// Semi-axes of the UAV's body ellipsoid: the horizontal extent follows the diagonal, the
/// body is flat.
pub fn uav_semi_axes(uav: UavType) -> Vec3 {
    semi_axes_of_diagonal(uav.diagonal_m())
}

/// Semi-axes of the body ellipsoid of a UAV with body diagonal `d` (metres).
pub fn semi_axes_of_diagonal(d: f64) -> Vec3 {
    Vec3::new(0.32 * d, 0.32 * d, 0.15 * d)
}

/// The smooth systematic offset added to lidar returns on the UAV at true point `p`: about
/// 0.1 m near the rig, growing with altitude and range to ~0.9 m at 100 m altitude / 150 m
/// range. This is what the project's bias-correction model must learn.
pub fn lidar_bias(p: &Point, scale: f64) -> Vec3 {
    let r = p.coords.norm();
    let alt = p.z.max(0.0);
    let s = (0.1 + 0.5 * (alt / 100.0).min(1.0) + 0.3 * (r / 150.0).min(1.0)).min(0.9) * scale;
    let az = p.y.atan2(p.x);
    s * Vec3::new(
        0.55 * (az + 0.6).cos(),
        0.55 * (az + 0.6).sin(),
        -0.6 + 0.2 * (r / 35.0).sin(),
    )
}

impl World {
    /// Seconds since the sequence start.
    pub fn secs(&self, t: Timestamp) -> f64 {
        t.secs_since(self.start)
    }

    /// The true UAV centre at `t`.
    pub fn uav_at(&self, t: Timestamp) -> Point {
        self.trajectory.position_at(t)
    }

    /// The UAV as a solid at `t`.
    pub fn uav_object(&self, t: Timestamp) -> DynObject {
        DynObject::new(
            Shape::Ellipsoid {
                c: self.uav_at(t),
                r: semi_axes_of_diagonal(self.uav_diagonal_m),
            },
            HitKind::Uav,
            self.uav_reflect,
        )
    }

    /// The UAV and every actor as solids at `t` (the UAV first).
    pub fn dynamic_at(&self, t: Timestamp) -> Vec<DynObject> {
        let s = self.secs(t);
        let mut v = Vec::with_capacity(1 + self.actors.len());
        v.push(self.uav_object(t));
        v.extend(self.actors.iter().map(|a| a.object(s, &self.scene.ground)));
        v
    }
}
