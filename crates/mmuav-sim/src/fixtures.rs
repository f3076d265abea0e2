//! What a world adds around the rig beyond its scene and actors: static objects inside the
//! Avia's cone, fixed radar reflectors, and sensor dropouts. Each draws from its own stream of
//! the sequence's seed (`fixtures`, `dropouts`), so a world without them draws exactly what
//! it did before they existed.

use crate::config::SimConfig;
use crate::scene::{DynObject, HitKind, Shape};
use crate::seed;
use crate::sensors::Frame;
use crate::world::World;
use mmuav_core::{Point, Timestamp, Vec3};
use rand::Rng;
use rand_distr::{Distribution, Poisson};
use std::f64::consts::TAU;

/// Largest angle of an Avia static object off the cone's axis, degrees (inside the 35°
/// half-cone, so the Mid-360, which looks no higher than 52° elevation, never sees it).
pub const AVIA_STATIC_OFF_AXIS_DEG: f64 = 30.0;
/// Nearest and farthest fixed radar reflector, metres.
pub const REFLECTOR_RANGE_M: (f64, f64) = (8.0, 80.0);
/// Highest fixed radar reflector above the ground, metres.
pub const REFLECTOR_MAX_HEIGHT_M: f64 = 12.0;

fn count<R: Rng>(mean: f64, rng: &mut R) -> usize {
    if mean.is_nan() || mean <= 0.0 {
        return 0;
    }
    Poisson::new(mean.min(100.0))
        .map(|p| p.sample(rng) as usize)
        .unwrap_or(0)
}

/// Places the Avia's static objects and the radar's fixed reflectors of `cfg` in `world`.
pub fn place(world: &mut World, cfg: &SimConfig, sequence_seed: u64) {
    let c = &cfg.clutter;
    if !(c.avia_statics > 0.0 || c.radar_reflectors > 0.0) {
        return;
    }
    let mut rng = seed::rng(seed::stream_seed(sequence_seed, "fixtures"));
    let [near, far] = c.avia_static_range_m;
    let (near, far) = (near.max(1.0), far.max(near.max(1.0)));
    for _ in 0..count(c.avia_statics, &mut rng) {
        let r = rng.random_range(near..=far);
        let off = rng.random_range(0.0..AVIA_STATIC_OFF_AXIS_DEG).to_radians();
        let az = rng.random_range(0.0..TAU);
        let centre = Point::new(
            r * off.sin() * az.cos(),
            r * off.sin() * az.sin(),
            r * off.cos(),
        );
        let a = rng.random_range(0.4..1.5);
        let b = rng.random_range(0.3..1.2);
        world.avia_statics.push(DynObject::new(
            Shape::Ellipsoid {
                c: centre,
                r: Vec3::new(a, a, b),
            },
            HitKind::Tree,
            0.9,
        ));
    }
    let radar = crate::sequence::sensor_models(cfg).2;
    for _ in 0..count(c.radar_reflectors, &mut rng) {
        // A place in the radar's view: drawn in its azimuth sector, kept if in view.
        for _attempt in 0..20 {
            let h = rng.random_range(REFLECTOR_RANGE_M.0..REFLECTOR_RANGE_M.1);
            let half = (radar.cfg.fov_az_deg / 2.0).to_radians();
            let az = radar.cfg.boresight_az_deg.to_radians() + rng.random_range(-half..=half);
            let (x, y) = (h * az.cos(), h * az.sin());
            let z = world.scene.ground.height(x, y) + rng.random_range(0.3..REFLECTOR_MAX_HEIGHT_M);
            let p = Point::new(x, y, z);
            if radar.in_view(&p, 0.0) {
                world.radar_reflectors.push(p);
                break;
            }
        }
    }
}

/// Removes the frames of each sensor's dropout (at most one per sensor and sequence, with
/// probability [`crate::config::DropoutConfig::prob`]); returns the frames removed per sensor.
pub fn drop_out(
    cfg: &SimConfig,
    sequence_seed: u64,
    start: Timestamp,
    duration_us: i64,
    sensors: [&mut Vec<Frame>; 3],
) -> [usize; 3] {
    let d = &cfg.dropouts;
    let mut dropped = [0usize; 3];
    if d.prob.is_nan() || d.prob <= 0.0 {
        return dropped;
    }
    let mut rng = seed::rng(seed::stream_seed(sequence_seed, "dropouts"));
    let [lo, hi] = d.seconds;
    for (frames, n) in sensors.into_iter().zip(dropped.iter_mut()) {
        if rng.random::<f64>() >= d.prob {
            continue;
        }
        let len_us = (rng.random_range(lo..=hi.max(lo)) * 1e6).round() as i64;
        let from_us = rng.random_range(0..=(duration_us - len_us).max(0));
        let (a, b) = (start.offset(from_us), start.offset(from_us + len_us));
        let before = frames.len();
        frames.retain(|f| f.t < a || f.t >= b);
        *n = before - frames.len();
    }
    dropped
}
