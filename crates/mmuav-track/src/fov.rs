//! Fields of view: where each sensor can see the UAV at all. They give the detection
//! probability of a track for a sensor (negative information): inside a sensor's view a scan
//! without the track's detection is evidence against it, outside it is none, and a detection
//! of that sensor cannot be the track's (its association is worth `ln(P_D)` with the small
//! outside probability, so a coasting track that left the radar's view does not take radar
//! clutter).
//!
//! A view is a sector in range, azimuth and elevation around the rig; a track is inside when
//! its predicted position is, widened by two standard deviations of its position.

use mmuav_core::{Point, Sensor};
use serde::{Deserialize, Serialize};

use crate::models::GaussianState;

/// A sector in range, azimuth and elevation around the rig.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FieldOfView {
    /// Azimuth of the sector's middle, degrees (0 = +x, 90 = +y).
    pub az_center_deg: f64,
    /// Half its azimuth width, degrees (180: all round).
    pub az_half_deg: f64,
    /// Lowest and highest elevation, degrees above the horizon.
    pub el_min_deg: f64,
    pub el_max_deg: f64,
    /// Nearest and farthest range, metres.
    pub min_range_m: f64,
    pub max_range_m: f64,
}

impl FieldOfView {
    /// Whether `p` lies in the sector widened by `margin_m` (as a distance, so as an angle
    /// `margin_m / range`).
    pub fn contains(&self, p: &Point, margin_m: f64) -> bool {
        let r = p.coords.norm();
        if !r.is_finite() {
            return false;
        }
        if r + margin_m < self.min_range_m || r - margin_m > self.max_range_m {
            return false;
        }
        if r <= margin_m {
            return true;
        }
        let m = (margin_m / r).min(std::f64::consts::PI).to_degrees();
        let el = p.z.atan2(p.x.hypot(p.y)).to_degrees();
        if el + m < self.el_min_deg || el - m > self.el_max_deg {
            return false;
        }
        if self.az_half_deg >= 180.0 || el.abs() + m >= 89.0 {
            return true;
        }
        let az = p.y.atan2(p.x).to_degrees();
        let d = (az - self.az_center_deg + 540.0).rem_euclid(360.0) - 180.0;
        d.abs() <= self.az_half_deg + m
    }
}

/// Each sensor's view (`None`: it sees everywhere) and the detection probability outside.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FieldsOfView {
    pub lidar360: Option<FieldOfView>,
    pub avia: Option<FieldOfView>,
    pub radar: Option<FieldOfView>,
    /// P_D of a sensor for a track outside its view (tiny, so such an association loses to a
    /// miss; not 0, so costs stay finite; the two-sigma margin allows for approximate views).
    pub outside_detection_probability: f64,
}

impl FieldsOfView {
    /// The MMAUD rig's sensors (`../shared/docs/mmaud-format.md`): the Mid-360 all round from
    /// −7° to 52° elevation out to 150 m (its detector's range), the Avia a 35° cone about the
    /// zenith out to 450 m, the radar 120° × 30° towards −x tilted up 15° (0°–30°) out to
    /// 350 m.
    pub fn mmaud() -> Self {
        Self {
            lidar360: Some(FieldOfView {
                az_center_deg: 0.0,
                az_half_deg: 180.0,
                el_min_deg: -7.0,
                el_max_deg: 52.0,
                min_range_m: 0.1,
                max_range_m: 150.0,
            }),
            avia: Some(FieldOfView {
                az_center_deg: 0.0,
                az_half_deg: 180.0,
                el_min_deg: 55.0,
                el_max_deg: 90.0,
                min_range_m: 0.1,
                max_range_m: 450.0,
            }),
            radar: Some(FieldOfView {
                az_center_deg: 180.0,
                az_half_deg: 60.0,
                el_min_deg: 0.0,
                el_max_deg: 30.0,
                min_range_m: 0.3,
                max_range_m: 350.0,
            }),
            outside_detection_probability: 1e-6,
        }
    }

    pub fn of(&self, sensor: Sensor) -> Option<&FieldOfView> {
        match sensor {
            Sensor::Lidar360 => self.lidar360.as_ref(),
            Sensor::Avia => self.avia.as_ref(),
            Sensor::Radar => self.radar.as_ref(),
            Sensor::Camera => None,
        }
    }

    /// Whether `sensor` can see a track predicted as `predicted` (two position standard
    /// deviations of margin).
    pub fn sees(&self, sensor: Sensor, predicted: &GaussianState) -> bool {
        self.of(sensor).is_none_or(|v| {
            let sigma = predicted.position_covariance().trace().max(0.0).sqrt();
            v.contains(&predicted.position(), 2.0 * sigma)
        })
    }

    /// `detection_probability` where `sensor` sees the track, else the outside probability.
    pub fn detection_probability(
        &self,
        sensor: Sensor,
        predicted: &GaussianState,
        detection_probability: f64,
    ) -> f64 {
        if self.sees(sensor, predicted) {
            detection_probability
        } else {
            self.outside_detection_probability
        }
    }

    pub(crate) fn validate(&self) -> Result<(), String> {
        let p = self.outside_detection_probability;
        if !(p > 0.0 && p < 1.0) {
            return Err("fields_of_view.outside_detection_probability must be in (0, 1)".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rig_views_contain_what_each_sensor_sees() {
        let v = FieldsOfView::mmaud();
        let radar = v.radar.unwrap();
        let mid = v.lidar360.unwrap();
        let avia = v.avia.unwrap();
        // 20 m towards -x, 10 m up: elevation 26.6°, in the radar's view.
        let p = Point::new(-20.0, 0.0, 10.0);
        assert!(radar.contains(&p, 0.0) && mid.contains(&p, 0.0) && !avia.contains(&p, 0.0));
        // Above the rig: only the Avia.
        let up = Point::new(1.0, 0.5, 20.0);
        assert!(avia.contains(&up, 0.0) && !mid.contains(&up, 0.0) && !radar.contains(&up, 0.0));
        // 2.7 m out at -x, 1.7 m up (32°): above the radar's 30°; a 0.2 m margin reaches it.
        let hover = Point::new(-2.7, -0.3, 1.7);
        assert!(!radar.contains(&hover, 0.0) && radar.contains(&hover, 0.2));
        // Behind the radar (+x) never, whatever the small margin.
        assert!(!radar.contains(&Point::new(30.0, 0.0, 5.0), 1.0));
        // Azimuth wraps: 175° and -175° are both near 180°.
        assert!(radar.contains(&Point::new(-30.0, 2.6, 3.0), 0.0));
        assert!(radar.contains(&Point::new(-30.0, -2.6, 3.0), 0.0));
        // Out of range.
        assert!(!mid.contains(&Point::new(200.0, 0.0, 5.0), 1.0));
    }
}
