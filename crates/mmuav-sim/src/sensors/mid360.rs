//! Livox Mid-360: 360° × 59° (elevation −7°…+52°), 10 Hz, ~20k ray slots a frame (19968 or
//! 20064, the two packet counts of the real driver), of which the ~4k that hit ground,
//! buildings, vegetation or moving things within ~70 m are real returns; the rest stay exact
//! zero rows. Rays sweep during the 100 ms frame, so moving objects are sampled at ten
//! instants across it (the stamp is the frame start).

use super::lidar::{direction, measure, r2};
use super::{Frame, PointSensor};
use crate::clock::{ClockSpec, MID360_CLOCK};
use crate::scene::HitKind;
use crate::world::World;
use mmuav_core::{Modality, Point, Timestamp};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The two slot counts of a real frame.
pub const ROWS: [usize; 2] = [19968, 20064];
/// Lowest and highest ray elevation, degrees.
pub const EL_MIN_DEG: f64 = -7.0;
pub const EL_MAX_DEG: f64 = 52.0;
/// Inverse CDF of the ray elevation (degrees at cumulative fractions): denser near the
/// horizon, like the real scan pattern.
const EL_KNOTS: [(f64, f64); 5] = [
    (0.0, EL_MIN_DEG),
    (0.041, -4.0),
    (0.1335, 0.0),
    (0.241, 4.0),
    (1.0, EL_MAX_DEG),
];

/// The Mid-360 model.
#[derive(Debug, Clone, PartialEq)]
pub struct Mid360 {
    pub max_range_m: f64,
    pub range_sigma_m: f64,
    /// Ground returns fade at grazing incidence: none below this elevation of incidence,
    /// degrees, full above `ground_full_deg`.
    pub ground_fade_deg: f64,
    pub ground_full_deg: f64,
}

impl Default for Mid360 {
    fn default() -> Self {
        Self {
            max_range_m: 70.0,
            range_sigma_m: 0.02,
            ground_fade_deg: 0.7,
            ground_full_deg: 2.5,
        }
    }
}

fn elevation(u: f64) -> f64 {
    for w in EL_KNOTS.windows(2) {
        let (a, b) = (w[0], w[1]);
        if u <= b.0 {
            let f = (u - a.0) / (b.0 - a.0);
            return (a.1 + f * (b.1 - a.1)).to_radians();
        }
    }
    EL_MAX_DEG.to_radians()
}

/// Inverse of [`elevation`]: the cumulative fraction of rays below elevation `el` (radians),
/// clamped to [0, 1].
fn elevation_fraction(el: f64) -> f64 {
    let deg = el.to_degrees();
    if deg.is_nan() || deg <= EL_MIN_DEG {
        return 0.0;
    }
    for w in EL_KNOTS.windows(2) {
        let (a, b) = (w[0], w[1]);
        if deg <= b.1 {
            return a.0 + (deg - a.1) / (b.1 - a.1) * (b.0 - a.0);
        }
    }
    1.0
}

/// Sub-steps at which moving objects are placed during one frame.
const SUBSTEPS: usize = 10;

/// The first draws of a frame's stream: its slot count and the start of its ray pattern.
fn pattern(rng: &mut ChaCha8Rng) -> (usize, f64, f64) {
    let rows = ROWS[usize::from(rng.random_bool(0.5))];
    let (o1, o2): (f64, f64) = (rng.random(), rng.random());
    (rows, o1, o2)
}

/// The rays of one sub-step that may meet a sphere: a window in the pattern's (u1, u2)
/// coordinates (u1 wraps around; `None` for every azimuth).
#[derive(Debug, Clone, Copy)]
struct RayWindow {
    u1: Option<(f64, f64)>,
    u2: (f64, f64),
}

impl RayWindow {
    /// The window of a sphere (centre `c`, radius `r`) seen from the origin, up to `max_t`;
    /// `None` when no ray can reach it. Conservative (a small margin on every side).
    fn of_sphere(c: &Point, r: f64, max_t: f64) -> Option<Self> {
        let dist = c.coords.norm();
        if !dist.is_finite() || dist - r > max_t {
            return None;
        }
        const MARGIN: f64 = 2e-3;
        if dist <= r * 1.01 + 1e-3 {
            return Some(Self {
                u1: None,
                u2: (0.0, 1.0),
            });
        }
        let half = (r / dist).clamp(0.0, 1.0).asin() + MARGIN;
        let el_c = (c.z / dist).clamp(-1.0, 1.0).asin();
        let (lo, hi) = (el_c - half, el_c + half);
        if hi < EL_MIN_DEG.to_radians() || lo > EL_MAX_DEG.to_radians() {
            return None;
        }
        let u2 = (
            (elevation_fraction(lo) - 1e-9).max(0.0),
            (elevation_fraction(hi) + 1e-9).min(1.0),
        );
        let top = el_c.abs() + half;
        let u1 = if top >= 89f64.to_radians() {
            None
        } else {
            let daz = (half.sin() / top.cos()).min(1.0).asin() + MARGIN;
            if daz >= std::f64::consts::PI {
                None
            } else {
                let az = c.y.atan2(c.x);
                let tau = std::f64::consts::TAU;
                Some((((az - daz) / tau).rem_euclid(1.0), 2.0 * daz / tau))
            }
        };
        Some(Self { u1, u2 })
    }

    fn contains(&self, u1: f64, u2: f64) -> bool {
        if u2 < self.u2.0 || u2 > self.u2.1 {
            return false;
        }
        match self.u1 {
            None => true,
            Some((start, width)) => (u1 - start).rem_euclid(1.0) <= width,
        }
    }
}

impl Mid360 {
    /// An upper bound on the UAV returns of the frame at `t` whose stream is `rng` (a fresh
    /// copy of the frame's stream): the rays of the frame's real pattern that meet the UAV
    /// within range, ignoring occlusion, absorption and noise. Casts against the UAV only,
    /// and only the rays aimed near it, so it costs a small fraction of a frame.
    pub fn uav_ray_bound(&self, world: &World, t: Timestamp, rng: &mut ChaCha8Rng) -> usize {
        let (rows, o1, o2) = pattern(rng);
        let period = self.clock().period_us;
        let steps: Vec<_> = (0..SUBSTEPS)
            .map(|j| {
                let dt = (j as i64 * 2 + 1) * period / (2 * SUBSTEPS as i64);
                let obj = world.uav_object(t.offset(dt));
                let (c, r) = obj.shape.bound();
                RayWindow::of_sphere(&c, r, self.max_range_m).map(|w| (w, obj))
            })
            .collect();
        if steps.iter().all(Option::is_none) {
            return 0;
        }
        let origin = Point::origin();
        let mut n = 0;
        for i in 0..rows {
            let Some(Some((w, obj))) = steps.get((i * SUBSTEPS / rows).min(SUBSTEPS - 1)) else {
                continue;
            };
            let (u1, u2) = r2(i, o1, o2);
            if !w.contains(u1, u2) {
                continue;
            }
            let d = direction(std::f64::consts::TAU * u1, elevation(u2));
            if obj
                .entry(&origin, &d)
                .is_some_and(|t0| t0 < self.max_range_m)
            {
                n += 1;
            }
        }
        n
    }
}

impl PointSensor for Mid360 {
    fn modality(&self) -> Modality {
        Modality::Lidar360
    }

    fn clock(&self) -> ClockSpec {
        MID360_CLOCK
    }

    fn frame(&self, world: &World, t: Timestamp, rng: &mut ChaCha8Rng) -> Frame {
        let (rows, o1, o2) = pattern(rng);
        let period = self.clock().period_us;
        let dynamic: Vec<_> = (0..SUBSTEPS)
            .map(|j| {
                let dt = (j as i64 * 2 + 1) * period / (2 * SUBSTEPS as i64);
                world.dynamic_at(t.offset(dt))
            })
            .collect();
        let origin = Point::origin();
        let sin_fade = self.ground_fade_deg.to_radians().sin();
        let sin_full = self.ground_full_deg.to_radians().sin();
        let mut points = Vec::with_capacity(rows / 4);
        let mut slots = Vec::with_capacity(rows / 4);
        let mut uav_points = 0;
        for i in 0..rows {
            let (u1, u2) = r2(i, o1, o2);
            let az = std::f64::consts::TAU * u1;
            let d = direction(az, elevation(u2));
            let dyn_now = &dynamic[(i * SUBSTEPS / rows).min(SUBSTEPS - 1)];
            let Some(hit) = world
                .scene
                .cast_az(&origin, &d, az, self.max_range_m, dyn_now, rng)
            else {
                continue;
            };
            if hit.kind == HitKind::Ground {
                let keep = ((hit.grazing_sin - sin_fade) / (sin_full - sin_fade)).clamp(0.0, 1.0);
                if rng.random::<f64>() >= keep {
                    continue;
                }
            }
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
                uav_points += usize::from(hit.kind == HitKind::Uav);
            }
        }
        Frame {
            t,
            points,
            slots,
            rows,
            uav_points,
        }
    }
}
