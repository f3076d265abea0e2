//! Ground truth at arbitrary times: the truth comes on its own ~10 Hz clock, the sensors on
//! theirs, so labels for a sensor frame are interpolated linearly between the two truth samples
//! around it. Outside the truth's time span, or across a gap longer than `max_gap_us`, there is
//! no label (the frame is left out of training rather than labelled by a guess).

use mmuav_core::{Point, Sensor, Stamped, Timestamp};

/// How near the truth a detection must lie to be the UAV's: `metres` for the lidars; for the
/// radar the larger of that and `radar_fraction` × the UAV's range (the radar's angle noise
/// spreads its returns in proportion to range). The training labels, the oracle and the
/// near-truth share all use it, so they agree on what "the UAV's detection" is.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LabelRadius {
    pub metres: f64,
    pub radar_fraction: f64,
}

impl LabelRadius {
    /// The radius for a detection by `sensor` of a UAV truly at `truth`, metres.
    pub fn at(&self, sensor: Sensor, truth: &Point) -> f64 {
        if sensor.is_lidar() {
            self.metres
        } else {
            self.metres.max(self.radar_fraction * truth.coords.norm())
        }
    }

    /// Whether `p`, detected by `sensor`, is the UAV truly at `truth`.
    pub fn contains(&self, sensor: Sensor, truth: &Point, p: &Point) -> bool {
        (p - truth).norm() <= self.at(sensor, truth)
    }
}

/// A time-sorted ground-truth trajectory.
#[derive(Debug, Clone, Default)]
pub struct Truth {
    samples: Vec<Stamped<Point>>,
    max_gap_us: i64,
}

impl Truth {
    /// From samples in any order; duplicate times keep the first.
    pub fn new(mut samples: Vec<Stamped<Point>>, max_gap_us: i64) -> Self {
        samples.sort_by_key(|s| s.t);
        samples.dedup_by_key(|s| s.t);
        Self {
            samples,
            max_gap_us,
        }
    }

    pub fn samples(&self) -> &[Stamped<Point>] {
        &self.samples
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The interpolated position at `t`, if `t` lies within the truth and not inside a gap.
    pub fn at(&self, t: Timestamp) -> Option<Point> {
        let i = self.samples.partition_point(|s| s.t < t);
        let after = self.samples.get(i)?;
        if after.t == t {
            return Some(after.value);
        }
        let before = self.samples.get(i.checked_sub(1)?)?;
        let span = after.t.since(before.t);
        if span > self.max_gap_us {
            return None;
        }
        let a = t.since(before.t) as f64 / span as f64;
        Some(before.value + (after.value - before.value) * a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(t: i64, x: f64) -> Stamped<Point> {
        Stamped::new(Timestamp::from_micros(t), Point::new(x, 0.0, 0.0))
    }

    #[test]
    fn interpolates_inside_and_refuses_outside_and_gaps() {
        let tr = Truth::new(
            vec![s(200, 2.0), s(0, 0.0), s(100, 1.0), s(1_000, 0.0)],
            150,
        );
        assert_eq!(
            tr.at(Timestamp::from_micros(50)),
            Some(Point::new(0.5, 0.0, 0.0))
        );
        assert_eq!(
            tr.at(Timestamp::from_micros(100)),
            Some(Point::new(1.0, 0.0, 0.0))
        );
        assert_eq!(tr.at(Timestamp::from_micros(175)).map(|p| p.x), Some(1.75));
        assert_eq!(tr.at(Timestamp::from_micros(-1)), None);
        assert_eq!(tr.at(Timestamp::from_micros(1_001)), None);
        assert_eq!(
            tr.at(Timestamp::from_micros(500)),
            None,
            "inside an 800 µs gap"
        );
        assert_eq!(tr.at(Timestamp::from_micros(1_000)).map(|p| p.x), Some(0.0));
    }
}
