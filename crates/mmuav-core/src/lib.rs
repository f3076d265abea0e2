//! Shared types of mmuav: time in integer microseconds, 3-D points, the rig's sensors
//! ([`Sensor`]) and the folders of a sequence ([`Modality`]), the UAV types, and the feature
//! contract between detection and the learned models ([`features`]). Every other crate speaks
//! in these.

pub mod atomic;
pub mod disjoint;
pub mod features;
pub mod modality;
pub mod sensor;
pub mod time;
pub mod uav;
pub mod version;

pub use modality::Modality;
pub use sensor::Sensor;
pub use time::{Timestamp, TimestampError};
pub use uav::{UavType, UavTypeError};

/// A 3-D point in the rig's metric frame (z up, metres).
pub type Point = nalgebra::Point3<f64>;
/// A 3-D vector in the rig's metric frame.
pub type Vec3 = nalgebra::Vector3<f64>;

/// One timestamped sample of anything (a point cloud, a position, a class).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Stamped<T> {
    pub t: Timestamp,
    pub value: T,
}

impl<T> Stamped<T> {
    pub fn new(t: Timestamp, value: T) -> Self {
        Self { t, value }
    }
}

/// One detection of a candidate UAV by one sensor at one time: what the detectors hand the
/// tracker.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Detection {
    pub t: Timestamp,
    /// Estimated UAV centre, metres.
    pub position: Point,
    /// The sensor it came from (decides its measurement noise).
    pub sensor: Sensor,
    /// Confidence that this is the UAV, 0..=1 (1 where no classifier ran).
    pub score: f64,
    /// Number of points behind it.
    pub n_points: usize,
}
