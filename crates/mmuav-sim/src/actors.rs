//! Moving things other than the UAV: pedestrians and cars on the ground (seen by the Mid-360
//! and the radar) and birds in the sky (small, erratic; seen by both lidars and sometimes the
//! radar). Every actor is an analytic function of time, so any sensor can ask where it is at
//! any instant.

use crate::config::ClutterConfig;
use crate::scene::{Aabb, DynObject, Ground, HitKind, Shape};
use mmuav_core::{Point, Vec3};
use rand::Rng;
use rand_distr::{Distribution, Poisson};
use std::f64::consts::TAU;

/// One moving actor.
#[derive(Debug, Clone, PartialEq)]
pub enum Actor {
    /// A pedestrian walking a straight line that turns once.
    Walker {
        p0: (f64, f64),
        v1: (f64, f64),
        v2: (f64, f64),
        turn_s: f64,
    },
    /// A car driving along a straight road parallel to x (`along_x`) or y.
    Car {
        along_x: bool,
        offset: f64,
        s0: f64,
        speed: f64,
    },
    /// A bird: drift plus erratic oscillations.
    Bird {
        c0: Point,
        v: Vec3,
        osc: Vec<(Vec3, f64, f64)>,
        radius: f64,
    },
}

fn poisson_count<R: Rng>(mean: f64, rng: &mut R) -> usize {
    if mean <= 0.0 {
        return 0;
    }
    Poisson::new(mean.min(100.0))
        .map(|p| p.sample(rng) as usize)
        .unwrap_or(0)
}

impl Actor {
    /// Draws the actors of one sequence.
    pub fn generate<R: Rng>(cfg: &ClutterConfig, rng: &mut R) -> Vec<Actor> {
        let mut out = Vec::new();
        for _ in 0..poisson_count(cfg.walkers, rng) {
            let h = rng.random_range(6.0..40.0);
            let az = rng.random_range(0.0..TAU);
            let sp = rng.random_range(0.8..1.7);
            let hd = rng.random_range(0.0..TAU);
            let hd2 = hd + rng.random_range(-2.0..2.0);
            out.push(Actor::Walker {
                p0: (h * f64::cos(az), h * f64::sin(az)),
                v1: (sp * hd.cos(), sp * hd.sin()),
                v2: (sp * hd2.cos(), sp * hd2.sin()),
                turn_s: rng.random_range(0.0..20.0),
            });
        }
        for _ in 0..poisson_count(cfg.cars, rng) {
            let speed = rng.random_range(4.0..12.0) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            out.push(Actor::Car {
                along_x: rng.random_bool(0.5),
                offset: sign * rng.random_range(12.0..40.0),
                s0: rng.random_range(-60.0..60.0),
                speed,
            });
        }
        for _ in 0..poisson_count(cfg.birds, rng) {
            let h = rng.random_range(5.0..80.0);
            let az = rng.random_range(0.0..TAU);
            let c0 = Point::new(h * az.cos(), h * az.sin(), rng.random_range(3.0..60.0));
            let hd = rng.random_range(0.0..TAU);
            let sp = rng.random_range(2.0..8.0);
            let v = Vec3::new(sp * hd.cos(), sp * hd.sin(), rng.random_range(-0.5..0.5));
            let osc = (0..3)
                .map(|_| {
                    let w = rng.random_range(0.5..3.0);
                    let a = Vec3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-0.4..0.4),
                    ) * (rng.random_range(0.5..2.5) / w);
                    (a, w, rng.random_range(0.0..TAU))
                })
                .collect();
            out.push(Actor::Bird {
                c0,
                v,
                osc,
                radius: rng.random_range(0.08..0.2),
            });
        }
        out
    }

    /// Centre of the actor at `s` seconds after the sequence start.
    pub fn centre(&self, s: f64, ground: &Ground) -> Point {
        match self {
            Actor::Walker { .. } | Actor::Car { .. } => {
                let (x, y) = self.ground_xy(s);
                let h = if matches!(self, Actor::Walker { .. }) {
                    0.85
                } else {
                    0.75
                };
                Point::new(x, y, ground.height(x, y) + h)
            }
            Actor::Bird { c0, v, osc, .. } => {
                let mut p = c0 + v * s;
                for (a, w, ph) in osc {
                    p += a * (w * s + ph).sin();
                }
                p.z = p.z.max(ground.height(p.x, p.y) + 2.0);
                p
            }
        }
    }

    fn ground_xy(&self, s: f64) -> (f64, f64) {
        match self {
            Actor::Walker { p0, v1, v2, turn_s } => {
                let s1 = s.min(*turn_s);
                let s2 = (s - turn_s).max(0.0);
                (p0.0 + v1.0 * s1 + v2.0 * s2, p0.1 + v1.1 * s1 + v2.1 * s2)
            }
            Actor::Car {
                along_x,
                offset,
                s0,
                speed,
            } => {
                let a = s0 + speed * s;
                if *along_x {
                    (a, *offset)
                } else {
                    (*offset, a)
                }
            }
            Actor::Bird { c0, .. } => (c0.x, c0.y),
        }
    }

    /// The actor as a solid at `s` seconds, for ray casting.
    pub fn object(&self, s: f64, ground: &Ground) -> DynObject {
        let c = self.centre(s, ground);
        match self {
            Actor::Walker { .. } => {
                let g = c.z - 0.85;
                DynObject::new(
                    Shape::Box(Aabb {
                        min: Point::new(c.x - 0.25, c.y - 0.2, g),
                        max: Point::new(c.x + 0.25, c.y + 0.2, g + 1.75),
                    }),
                    HitKind::Walker,
                    0.95,
                )
            }
            Actor::Car { along_x, .. } => {
                let (hx, hy) = if *along_x { (2.2, 0.9) } else { (0.9, 2.2) };
                let g = c.z - 0.75;
                DynObject::new(
                    Shape::Box(Aabb {
                        min: Point::new(c.x - hx, c.y - hy, g),
                        max: Point::new(c.x + hx, c.y + hy, g + 1.5),
                    }),
                    HitKind::Car,
                    0.95,
                )
            }
            Actor::Bird { radius, .. } => DynObject::new(
                Shape::Ellipsoid {
                    c,
                    r: Vec3::new(*radius, *radius, radius * 0.5),
                },
                HitKind::Bird,
                0.5,
            ),
        }
    }

    /// The kind of the actor as a ray-hit kind.
    pub fn kind(&self) -> HitKind {
        match self {
            Actor::Walker { .. } => HitKind::Walker,
            Actor::Car { .. } => HitKind::Car,
            Actor::Bird { .. } => HitKind::Bird,
        }
    }
}
