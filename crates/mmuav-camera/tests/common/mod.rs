//! Synthetic calibration scenes, shared by the tests and the bench: a hidden rig moved from
//! a known one, UAV flights around the rig, and detections of them with noise, misses and
//! outliers.
#![allow(dead_code)] // each user takes what it needs

use mmuav_camera::{Correspondence, Lens, Pixel, Rig};
use mmuav_core::Point;
use nalgebra::{Rotation3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, UnitSphere};

/// A rotation of 2–6° about a random axis.
pub fn small_turn(rng: &mut ChaCha8Rng) -> Rotation3<f64> {
    let axis: [f64; 3] = UnitSphere.sample(rng);
    let angle = rng.random_range(2.0f64..6.0).to_radians();
    Rotation3::new(Vector3::from(axis) * angle)
}

/// `rig` with each view's extrinsics moved (and, if asked, its focal lengths and principal
/// point).
pub fn hide(rig: &Rig, rng: &mut ChaCha8Rng, intrinsics: bool) -> Rig {
    let mut hidden = rig.clone();
    for cam in &mut hidden.cameras {
        let e = &mut cam.extrinsics;
        e.rotation_vector_rad = (small_turn(rng) * e.rotation()).scaled_axis().into();
        for x in &mut e.position_m {
            *x += rng.random_range(-0.05..0.05);
        }
        if intrinsics {
            for (name, v) in cam.lens.parameters_mut() {
                match name {
                    "fx" | "fy" => *v *= 1.0 + rng.random_range(-0.08..0.08),
                    "cx" | "cy" => *v += rng.random_range(-15.0..15.0),
                    _ => {}
                }
            }
        }
    }
    hidden
}

/// Points along UAV flights: straight or gently turning, 2–10 m/s, sampled at 10 Hz, kept
/// while 5–60 m away and at least 3° above the horizon.
pub fn flights(rng: &mut ChaCha8Rng, count: usize) -> Vec<Point> {
    let mut points = Vec::new();
    while points.len() < count {
        let az = rng.random_range(0.0..std::f64::consts::TAU);
        let el = rng.random_range(10.0f64..85.0).to_radians();
        let range = rng.random_range(8.0..55.0);
        let mut p = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * range;
        let heading = rng.random_range(0.0..std::f64::consts::TAU);
        let speed = rng.random_range(2.0..10.0);
        let mut v = Vector3::new(heading.cos() * speed, heading.sin() * speed, 0.0);
        v.z = rng.random_range(-1.0..1.0);
        let rate = rng.random_range(-0.2..0.2) * 0.1;
        for _ in 0..150 {
            p += v * 0.1;
            v = Rotation3::new(Vector3::z() * rate) * v;
            let r = p.norm();
            if (5.0..=60.0).contains(&r) && p.z / r > 3f64.to_radians().sin() {
                points.push(Point::from(p));
            }
        }
    }
    points.truncate(count);
    points
}

/// Detections of the points in every view of the hidden rig: 10 % missed, 20 % wrong (half a
/// random pixel of the view, half where the other view sees the point), the rest with
/// σ = 1 px of noise.
pub fn detect(hidden: &Rig, points: &[Point], rng: &mut ChaCha8Rng) -> Vec<Correspondence> {
    let noise = Normal::new(0.0, 1.0).unwrap();
    let mut out = Vec::new();
    for p in points {
        for (view, cam) in hidden.cameras.iter().enumerate() {
            let Some(truth) = cam.project(p) else {
                continue;
            };
            if rng.random_bool(0.1) {
                continue;
            }
            let x0 = f64::from(cam.offset_x);
            let pixel = if rng.random_bool(0.2) {
                let other = &hidden.cameras[1 - view];
                match other.project(p).filter(|_| rng.random_bool(0.5)) {
                    Some(q) => Pixel {
                        u: q.u - f64::from(other.offset_x) + x0,
                        v: q.v,
                    },
                    None => Pixel {
                        u: x0 + rng.random_range(0.0..f64::from(cam.width) - 1.0),
                        v: rng.random_range(0.0..f64::from(cam.height) - 1.0),
                    },
                }
            } else {
                Pixel {
                    u: truth.u + noise.sample(rng),
                    v: truth.v + noise.sample(rng),
                }
            };
            out.push(Correspondence {
                view,
                point: *p,
                pixel,
                weight: None,
            });
        }
    }
    out
}

pub fn omni_lens() -> Lens {
    Lens::OmniRadtan {
        xi: 1.6,
        fx: 780.0,
        fy: 777.0,
        cx: 640.3,
        cy: 478.9,
        k1: -0.12,
        k2: 0.03,
        p1: 2e-4,
        p2: -1e-4,
    }
}

/// The default rig with the omni lens given as a user's intrinsics.
pub fn omni_rig() -> Rig {
    let mut rig = Rig::mmaud_default();
    for cam in &mut rig.cameras {
        cam.lens = omni_lens();
    }
    rig
}
