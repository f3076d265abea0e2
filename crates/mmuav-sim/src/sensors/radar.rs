//! 77 GHz mmWave radar: ~15 Hz, ≤ 20 points a message, a 120° × 30° field of view around a
//! configurable boresight, up to ~350 m. Detections are drawn, not ray-cast: the UAV is
//! detected with a probability falling with range⁴ / cross-section (radar equation) and gives
//! several scatter points near the rig, fewer far away; walkers, cars and (rarely) birds are
//! detected too; false points appear anywhere in the view; a ground multipath ghost (the UAV
//! mirrored below the ground) comes sometimes. Range and angles are noisy. Like the real
//! driver, a message sometimes repeats the previous one exactly. An empty message is written
//! with shape `(0,)`.

use super::{Frame, PointSensor};
use crate::clock::{ClockSpec, RADAR_CLOCK};
use crate::config::RadarConfig;
use crate::scene::HitKind;
use crate::world::{semi_axes_of_diagonal, World};
use mmuav_core::{Modality, Point, Timestamp, Vec3};
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Poisson, StandardNormal};

/// The radar model.
#[derive(Debug, Clone, PartialEq)]
pub struct Radar {
    pub cfg: RadarConfig,
    pub false_per_frame: f64,
    pub ghost_prob: f64,
    /// Farthest false point, metres (capped at the radar's range).
    pub false_max_m: f64,
    /// Mean far ghosts (beyond [`FAR_GHOST_MIN_M`]) per frame.
    pub far_ghosts_per_frame: f64,
}

/// Nearest far ghost, metres.
pub const FAR_GHOST_MIN_M: f64 = 150.0;
/// Probability that a fixed reflector returns in a frame.
pub const REFLECTOR_PD: f64 = 0.75;

fn poisson<R: Rng>(mean: f64, rng: &mut R) -> usize {
    if mean <= 0.0 {
        return 0;
    }
    Poisson::new(mean.min(1000.0))
        .map(|p| p.sample(rng) as usize)
        .unwrap_or(0)
}

fn wrap_pi(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    (a + std::f64::consts::PI).rem_euclid(t) - std::f64::consts::PI
}

impl Radar {
    /// (range, azimuth, elevation) of `p` from the radar (at the origin), radians.
    fn spherical(p: &Point) -> (f64, f64, f64) {
        let r = p.coords.norm();
        let h = p.x.hypot(p.y);
        (r, p.y.atan2(p.x), p.z.atan2(h))
    }

    /// Offsets of azimuth and elevation from the boresight, radians.
    fn off_boresight(&self, az: f64, el: f64) -> (f64, f64) {
        (
            wrap_pi(az - self.cfg.boresight_az_deg.to_radians()),
            el - self.cfg.tilt_deg.to_radians(),
        )
    }

    /// Whether `p` lies in the field of view (with `below` extra degrees under it, for
    /// side-lobe ghosts).
    pub fn in_view(&self, p: &Point, below_deg: f64) -> bool {
        let (r, az, el) = Self::spherical(p);
        if !(0.3..=self.cfg.max_range_m).contains(&r) {
            return false;
        }
        let (da, de) = self.off_boresight(az, el);
        let half_el = (self.cfg.fov_el_deg / 2.0).to_radians();
        da.abs() <= (self.cfg.fov_az_deg / 2.0).to_radians()
            && de <= half_el
            && de >= -half_el - below_deg.to_radians()
    }

    /// A noisy measurement of the true point `p`.
    fn noisy<R: Rng>(&self, p: &Point, rng: &mut R) -> Option<Point> {
        let (r, az, el) = Self::spherical(p);
        let n = |rng: &mut R| -> f64 { StandardNormal.sample(rng) };
        let sa = self.cfg.angle_sigma_deg.to_radians();
        let r = r + self.cfg.range_sigma_m * n(rng);
        let az = az + sa * n(rng);
        let el = el + sa * n(rng);
        (r > 0.2).then(|| {
            Point::new(
                r * el.cos() * az.cos(),
                r * el.cos() * az.sin(),
                r * el.sin(),
            )
        })
    }

    /// A point drawn uniformly in azimuth, elevation and range (in that order) within the
    /// view's half-widths `(half_az, half_el)` (radians) and `ranges`.
    fn anywhere<R: Rng>(
        &self,
        rng: &mut R,
        (half_az, half_el): (f64, f64),
        ranges: std::ops::RangeInclusive<f64>,
    ) -> Point {
        let az = self.cfg.boresight_az_deg.to_radians() + rng.random_range(-1.0..=1.0) * half_az;
        let el = self.cfg.tilt_deg.to_radians() + rng.random_range(-1.0..=1.0) * half_el;
        let r = rng.random_range(ranges);
        Point::new(
            r * el.cos() * az.cos(),
            r * el.cos() * az.sin(),
            r * el.sin(),
        )
    }

    /// Probability of detecting a target of diagonal `size` metres at range `r`.
    pub fn detection_prob(size: f64, r: f64) -> f64 {
        let r50 = 140.0 * (size / 0.5).max(0.01).sqrt();
        0.92 / (1.0 + (r / r50).powi(4))
    }
}

impl PointSensor for Radar {
    fn modality(&self) -> Modality {
        Modality::Radar
    }

    fn clock(&self) -> ClockSpec {
        RADAR_CLOCK
    }

    fn frame(&self, world: &World, t: Timestamp, rng: &mut ChaCha8Rng) -> Frame {
        // Every point with whether it is a return from the UAV itself.
        let mut pts: Vec<(Point, bool)> = Vec::new();
        let s = world.secs(t);
        // The UAV: scatterers on its body.
        let c = world.uav_at(t);
        let size = world.uav_diagonal_m;
        if self.in_view(&c, 0.0) {
            let r = c.coords.norm();
            let pd = (Self::detection_prob(size, r) * self.cfg.pd_scale).min(0.98);
            if rng.random::<f64>() < pd {
                let n = 1 + poisson((30.0 * size * 3.0 / r.max(1.0)).min(14.0), rng);
                let ax = semi_axes_of_diagonal(size);
                for _ in 0..n {
                    let off = Vec3::new(
                        rng.random_range(-1.0..1.0) * ax.x,
                        rng.random_range(-1.0..1.0) * ax.y,
                        rng.random_range(-1.0..1.0) * ax.z,
                    );
                    if let Some(p) = self.noisy(&(c + off), rng) {
                        pts.push((p, true));
                    }
                }
                if rng.random::<f64>() < self.ghost_prob {
                    let g = world.scene.ground.height(c.x, c.y);
                    let mirror = Point::new(c.x, c.y, 2.0 * g - c.z);
                    if self.in_view(&mirror, 15.0) {
                        for _ in 0..1 + poisson(0.5, rng) {
                            if let Some(p) = self.noisy(&mirror, rng) {
                                pts.push((p, false));
                            }
                        }
                    }
                }
            }
        }
        // Moving clutter.
        for a in &world.actors {
            let p = a.centre(s, &world.scene.ground);
            if !self.in_view(&p, 0.0) {
                continue;
            }
            let (pd, extra) = match a.kind() {
                HitKind::Walker => (0.5, 0.5),
                HitKind::Car => (0.85, 1.5),
                _ => (0.15, 0.0),
            };
            if rng.random::<f64>() < pd * Self::detection_prob(1.0, p.coords.norm()) / 0.92 {
                for _ in 0..1 + poisson(extra, rng) {
                    if let Some(q) = self.noisy(&p, rng) {
                        pts.push((q, false));
                    }
                }
            }
        }
        // False points anywhere in the view.
        let half_az = (self.cfg.fov_az_deg / 2.0).to_radians();
        let half_el = (self.cfg.fov_el_deg / 2.0).to_radians();
        for _ in 0..poisson(self.false_per_frame, rng) {
            let far = self.cfg.max_range_m.min(self.false_max_m).max(3.5);
            pts.push((self.anywhere(rng, (half_az, half_el), 3.0..=far), false));
        }
        // Far ghosts, and the fixed reflectors (drawn only where the world has them).
        if self.cfg.max_range_m > FAR_GHOST_MIN_M {
            for _ in 0..poisson(self.far_ghosts_per_frame, rng) {
                let ranges = FAR_GHOST_MIN_M..=self.cfg.max_range_m;
                pts.push((self.anywhere(rng, (half_az, half_el), ranges), false));
            }
        }
        for p in &world.radar_reflectors {
            if rng.random::<f64>() < REFLECTOR_PD {
                if let Some(q) = self.noisy(p, rng) {
                    pts.push((q, false));
                }
            }
        }
        // The shuffle draws depend on the length only, so tagging does not change the stream.
        pts.shuffle(rng);
        pts.truncate(self.cfg.max_points);
        if self.cfg.empty_prob > 0.0 && rng.random::<f64>() < self.cfg.empty_prob {
            pts.clear();
        }
        let n = pts.len();
        let uav_points = pts.iter().filter(|p| p.1).count();
        Frame {
            t,
            points: pts.into_iter().map(|p| p.0).collect(),
            slots: (0..n as u32).collect(),
            rows: n,
            uav_points,
        }
    }

    fn finish(&self, mut frames: Vec<Frame>, rng: &mut ChaCha8Rng) -> Vec<Frame> {
        for k in 1..frames.len() {
            if rng.random::<f64>() < self.cfg.repeat_prob {
                let (before, after) = frames.split_at_mut(k);
                if let (Some(prev), Some(cur)) = (before.last(), after.first_mut()) {
                    cur.points.clone_from(&prev.points);
                    cur.slots.clone_from(&prev.slots);
                    cur.rows = prev.rows;
                    cur.uav_points = prev.uav_points;
                }
            }
        }
        frames
    }
}
