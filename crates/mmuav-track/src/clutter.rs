//! Clutter: how many false detections per cubic metre and scan to expect where a detection
//! lies (Stone Soup's `ClutterModel`). It sets the association cost and the track score of a
//! hit: `ln(P_D / lambda)` is what a detection is worth over the clutter it could be.
//!
//! - [`ClutterModel`]: the density at a detection.
//! - [`SensorClutter`]: one uniform density for the lidars (their candidates passed the
//!   classifier), and for the radar a density uniform in range and angle, as a radar's false
//!   alarms fall: per cubic metre it falls with the square of the range, so clutter near the
//!   rig is dense and far clutter thin. The radar's rate is estimated from the sequence's own
//!   radar detections ([`RadarClutterConfig::estimate`]); the density never drops below the
//!   uniform one, so a world with sparse radar clutter is scored as before.

use mmuav_core::{Detection, Sensor};
use serde::{Deserialize, Serialize};

/// The expected density of false detections at a detection, per cubic metre and scan.
pub trait ClutterModel: Send + Sync {
    fn density(&self, detection: &Detection) -> f64;
}

/// The radar's clutter geometry: the solid angle and range span its false alarms fill.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RadarClutterConfig {
    /// Solid angle of the radar's field of view, steradians (120° × 30°: 1.09 sr).
    pub solid_angle_sr: f64,
    /// Nearest and farthest clutter, metres; nearer detections count at `min_range_m`.
    pub min_range_m: f64,
    pub max_range_m: f64,
}

impl Default for RadarClutterConfig {
    fn default() -> Self {
        Self {
            solid_angle_sr: 120f64.to_radians() * 2.0 * 15f64.to_radians().sin(),
            min_range_m: 1.0,
            max_range_m: 350.0,
        }
    }
}

impl RadarClutterConfig {
    /// False radar detections per scan, per metre of range and steradian, from `detections`
    /// (a whole sequence): the radar detections per distinct radar time, less one (the UAV
    /// gives at most one of a scan's candidates, its returns merged), over the polar span
    /// they fill: from `min_range_m` to the 95th percentile of their ranges (at most
    /// `max_range_m`; clutter that stays near the rig is dense there). `None` without radar
    /// detections.
    pub fn estimate(&self, detections: &[Detection]) -> Option<f64> {
        let radar = detections.iter().filter(|d| d.sensor == Sensor::Radar);
        let mut times: Vec<_> = radar.clone().map(|d| d.t).collect();
        let mut ranges: Vec<f64> = radar
            .map(|d| d.position.coords.norm())
            .filter(|r| r.is_finite())
            .collect();
        let n = times.len();
        if n == 0 || ranges.is_empty() {
            return None;
        }
        times.sort_unstable();
        times.dedup();
        ranges.sort_by(f64::total_cmp);
        let k = ((ranges.len() - 1) as f64 * 0.95).round() as usize;
        let far = ranges[k.min(ranges.len() - 1)].min(self.max_range_m);
        let span = (far - self.min_range_m).max(1.0) * self.solid_angle_sr;
        Some((n as f64 / times.len() as f64 - 1.0).max(0.0) / span)
    }

    pub(crate) fn validate(&self) -> Result<(), String> {
        if !(self.solid_angle_sr.is_finite() && self.solid_angle_sr > 0.0) {
            return Err("radar_clutter.solid_angle_sr must be finite and > 0".into());
        }
        if !(self.min_range_m.is_finite()
            && self.min_range_m > 0.0
            && self.max_range_m.is_finite()
            && self.max_range_m >= self.min_range_m)
        {
            return Err("radar_clutter ranges must be finite with 0 < min <= max".into());
        }
        Ok(())
    }
}

/// Uniform clutter for every sensor, and for the radar optionally the denser of that and a
/// rate uniform in range and angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorClutter {
    /// Detections per cubic metre and scan, everywhere.
    pub uniform: f64,
    /// The radar's rate per scan, metre of range and steradian, with its geometry.
    pub radar: Option<(f64, RadarClutterConfig)>,
}

impl ClutterModel for SensorClutter {
    fn density(&self, d: &Detection) -> f64 {
        match (d.sensor, self.radar) {
            (Sensor::Radar, Some((rate, geo))) => {
                let r = d.position.coords.norm().max(geo.min_range_m);
                // Uniform in range and angle: rate per (m sr) over r^2 m^2 sr^-1 of volume.
                (rate / (r * r)).max(self.uniform)
            }
            _ => self.uniform,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmuav_core::{Point, Timestamp};

    fn det(t: i64, r: f64, sensor: Sensor) -> Detection {
        Detection {
            t: Timestamp::from_micros(t),
            position: Point::new(-r, 0.0, 0.0),
            sensor,
            score: 0.5,
            n_points: 1,
        }
    }

    #[test]
    fn the_radar_rate_is_detections_per_scan_over_the_polar_span() {
        let geo = RadarClutterConfig {
            solid_angle_sr: 1.0,
            min_range_m: 1.0,
            max_range_m: 500.0,
        };
        // Two scans of six radar detections (five false, one may be the UAV); lidar
        // detections do not count.
        // Their ranges run to 101 m.
        let mut dets: Vec<Detection> = (0..12)
            .map(|i| det(i / 6, 1.0 + 100.0 * (i % 6) as f64 / 5.0, Sensor::Radar))
            .collect();
        dets.push(det(0, 3.0, Sensor::Lidar360));
        let rate = geo.estimate(&dets).unwrap();
        assert!((rate - 5.0 / 100.0).abs() < 1e-12, "{rate}");
        // One detection a scan is the UAV's: no clutter.
        assert_eq!(geo.estimate(&dets[..1]), Some(0.0));
        assert_eq!(geo.estimate(&dets[12..]), None);
        let c = SensorClutter {
            uniform: 1e-4,
            radar: Some((rate, geo)),
        };
        // 0.05 / 25 at 5 m; at 100 m the polar density (5e-6) is below the floor.
        assert!((c.density(&det(0, 5.0, Sensor::Radar)) - 0.002).abs() < 1e-12);
        assert_eq!(c.density(&det(0, 100.0, Sensor::Radar)), 1e-4);
        assert_eq!(c.density(&det(0, 5.0, Sensor::Avia)), 1e-4);
        // Nearer than the nearest clutter counts at it.
        assert_eq!(
            c.density(&det(0, 0.2, Sensor::Radar)),
            c.density(&det(0, 1.0, Sensor::Radar))
        );
    }
}
