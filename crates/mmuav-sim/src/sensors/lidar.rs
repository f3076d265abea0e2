//! What the two Livox lidars share: the non-repetitive quasi-random ray pattern (an R2
//! low-discrepancy sequence from a fresh random start every frame) and the return model
//! (range noise, systematic bias on the UAV).

use crate::scene::{Hit, HitKind};
use crate::world::{lidar_bias, World};
use mmuav_core::{Point, Vec3};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// R2 sequence steps (inverse powers of the plastic number).
const R2_A: f64 = 0.754_877_666_246_692_7;
const R2_B: f64 = 0.569_840_290_998_053_2;

/// The `i`-th point of the R2 sequence started at `(o1, o2)`.
pub fn r2(i: usize, o1: f64, o2: f64) -> (f64, f64) {
    let fi = i as f64;
    ((o1 + fi * R2_A).fract(), (o2 + fi * R2_B).fract())
}

/// Unit direction from azimuth and elevation (radians).
pub fn direction(az: f64, el: f64) -> Vec3 {
    let c = el.cos();
    Vec3::new(c * az.cos(), c * az.sin(), el.sin())
}

/// Turns a ray hit into a measured point: Gaussian range noise and, on the UAV, the smooth
/// systematic bias. `None` when the noisy range leaves `[min_r, max_r]`.
pub fn measure<R: Rng>(
    world: &World,
    d: &Vec3,
    hit: &Hit,
    sigma: f64,
    min_r: f64,
    max_r: f64,
    rng: &mut R,
) -> Option<Point> {
    let z: f64 = StandardNormal.sample(rng);
    let r = hit.t + sigma * z;
    if !(min_r..=max_r).contains(&r) {
        return None;
    }
    let mut p = Point::from(d * r);
    if matches!(hit.kind, HitKind::Uav) {
        p += lidar_bias(&Point::from(d * hit.t), world.lidar_bias_scale);
    }
    (p.coords.norm_squared() > 0.0).then_some(p)
}
