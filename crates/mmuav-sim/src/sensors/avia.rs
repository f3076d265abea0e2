//! Livox Avia: a ~70° cone facing up (+z), 10 Hz, 24000 ray slots a frame, nearly all sky.
//! Returns come from the UAV (its count falls with range² and grows with its cross-section,
//! because the fixed ray density meets a smaller solid angle), birds, and a few spurious far
//! returns (30–450 m) in some frames.

use super::lidar::{direction, measure, r2};
use super::{Frame, PointSensor};
use crate::clock::{ClockSpec, AVIA_CLOCK};
use crate::scene::{Hit, HitKind};
use crate::world::World;
use mmuav_core::{Modality, Point, Timestamp, Vec3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Poisson};

/// Rows of a real frame.
pub const ROWS: usize = 24000;
/// Half-angle of the cone, degrees.
pub const HALF_ANGLE_DEG: f64 = 35.0;

/// The Avia model.
#[derive(Debug, Clone, PartialEq)]
pub struct Avia {
    pub max_range_m: f64,
    pub range_sigma_m: f64,
    /// Probability that a frame has a burst of spurious far returns.
    pub spurious_prob: f64,
    /// Mean points of a burst (at most 8).
    pub spurious_points: f64,
}

const SUBSTEPS: usize = 10;

impl Avia {
    /// Whether any ray of the frame at `t` could meet the UAV (its bounding sphere reaches
    /// into the cone within range at some sub-step). `false` means the frame has no UAV
    /// return; cheap (no ray casting).
    pub fn uav_may_be_in_view(&self, world: &World, t: Timestamp) -> bool {
        let period = self.clock().period_us;
        let half = HALF_ANGLE_DEG.to_radians();
        (0..SUBSTEPS).any(|j| {
            let dt = (j as i64 * 2 + 1) * period / (2 * SUBSTEPS as i64);
            let (c, r) = world.uav_object(t.offset(dt)).shape.bound();
            let dist = c.coords.norm();
            if !dist.is_finite() || dist - r > self.max_range_m {
                return false;
            }
            if dist <= r + 0.1 {
                return true;
            }
            let off_axis = (c.z / dist).clamp(-1.0, 1.0).acos();
            off_axis - (r / dist).clamp(0.0, 1.0).asin() <= half + 1e-3
        })
    }
}

impl PointSensor for Avia {
    fn modality(&self) -> Modality {
        Modality::Avia
    }

    fn clock(&self) -> ClockSpec {
        AVIA_CLOCK
    }

    fn frame(&self, world: &World, t: Timestamp, rng: &mut ChaCha8Rng) -> Frame {
        let (o1, o2): (f64, f64) = (rng.random(), rng.random());
        let period = self.clock().period_us;
        // Only moving things and the world's static objects above the rig reach into the cone
        // (the scene is kept below it).
        let dynamic: Vec<Vec<_>> = (0..SUBSTEPS)
            .map(|j| {
                let dt = (j as i64 * 2 + 1) * period / (2 * SUBSTEPS as i64);
                let tj = t.offset(dt);
                let sj = world.secs(tj);
                let mut v = vec![world.uav_object(tj)];
                v.extend(
                    world
                        .actors
                        .iter()
                        .filter(|a| a.kind() == HitKind::Bird)
                        .map(|a| a.object(sj, &world.scene.ground)),
                );
                v.extend(world.avia_statics.iter().cloned());
                v
            })
            .collect();
        let origin = Point::origin();
        let cos_max = HALF_ANGLE_DEG.to_radians().cos();
        let mut points = Vec::new();
        let mut slots = Vec::new();
        let mut uav_points = 0;
        for i in 0..ROWS {
            let (u1, u2) = r2(i, o1, o2);
            let cz = 1.0 - u2 * (1.0 - cos_max);
            let sz = (1.0 - cz * cz).max(0.0).sqrt();
            let (sa, ca) = (std::f64::consts::TAU * u1).sin_cos();
            let d = Vec3::new(sz * ca, sz * sa, cz);
            let dyn_now = &dynamic[(i * SUBSTEPS / ROWS).min(SUBSTEPS - 1)];
            let mut best: Option<(f64, usize)> = None;
            for (k, obj) in dyn_now.iter().enumerate() {
                if let Some(t0) = obj.entry(&origin, &d) {
                    if t0 > 0.05 && best.is_none_or(|(b, _)| t0 < b) {
                        best = Some((t0, k));
                    }
                }
            }
            let Some((t_hit, k)) = best else { continue };
            let obj = &dyn_now[k];
            if t_hit > self.max_range_m || rng.random::<f64>() >= obj.reflect_prob {
                continue;
            }
            let hit = Hit {
                t: t_hit,
                kind: obj.kind,
                grazing_sin: 1.0,
            };
            if let Some(p) = measure(
                world,
                &d,
                &hit,
                self.range_sigma_m,
                0.1,
                self.max_range_m,
                rng,
            ) {
                points.push(p);
                slots.push(i as u32);
                uav_points += usize::from(obj.kind == HitKind::Uav);
            }
        }
        // Spurious far returns: a burst around one direction, along the ray.
        if rng.random_bool(self.spurious_prob.clamp(0.0, 1.0)) {
            let extra = Poisson::new((self.spurious_points - 1.0).max(0.01))
                .map(|p| p.sample(rng) as usize)
                .unwrap_or(0);
            let n = (1 + extra).min(8);
            let az0 = rng.random_range(0.0..std::f64::consts::TAU);
            let el0 = (1.0 - rng.random::<f64>() * (1.0 - cos_max)).asin();
            for _ in 0..n {
                let az = az0 + rng.random_range(-0.04..0.04);
                let el = (el0 + rng.random_range(-0.04..0.04)).min(std::f64::consts::FRAC_PI_2);
                let r = rng.random_range(30.0..450.0);
                let slot = rng.random_range(0..ROWS as u32);
                if let Err(pos) = slots.binary_search(&slot) {
                    slots.insert(pos, slot);
                    points.insert(pos, Point::from(direction(az, el) * r));
                }
            }
        }
        Frame {
            t,
            points,
            slots,
            rows: ROWS,
            uav_points,
        }
    }
}
