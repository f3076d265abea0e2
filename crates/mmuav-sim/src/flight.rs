//! UAV flights: smooth trajectories of hovers and moves between waypoints. A move follows a
//! minimum-jerk profile (zero speed and acceleration at both ends) along a straight line with
//! an optional sideways bow, so speeds are bounded by construction; hovers wobble by a few
//! centimetres. Each profile ([`FlightKind`]) draws its own kind of waypoints.

use crate::config::FlightProfile;
use crate::scene::Ground;
use mmuav_core::{Point, Timestamp, Vec3};
use rand::Rng;
use std::f64::consts::{PI, TAU};

/// Highest waypoint, metres (wobble stays far below the 100 m ceiling).
pub const MAX_ALTITUDE_M: f64 = 98.0;
/// Fastest cruise speed, m/s.
pub const MAX_SPEED_MPS: f64 = 10.0;

/// The kind of one sequence's flight (a resolved [`FlightProfile`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlightKind {
    Easy,
    Local,
    Far,
    Overhead,
    /// Stop-and-go legs within ~35 m, sharp turns, climbs and drops at up to 9 m/s (only from
    /// [`crate::config::FlightOptions::agile_prob`]; no profile draws it).
    Agile,
}

impl FlightKind {
    /// Resolves a profile, drawing for `Mixed`.
    pub fn draw<R: Rng>(profile: FlightProfile, rng: &mut R) -> Self {
        match profile {
            FlightProfile::Easy => FlightKind::Easy,
            FlightProfile::Local => FlightKind::Local,
            FlightProfile::Far => FlightKind::Far,
            FlightProfile::Overhead => FlightKind::Overhead,
            FlightProfile::Mixed => {
                let u: f64 = rng.random();
                if u < 0.20 {
                    FlightKind::Easy
                } else if u < 0.55 {
                    FlightKind::Local
                } else if u < 0.85 {
                    FlightKind::Far
                } else {
                    FlightKind::Overhead
                }
            }
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum SegKind {
    Hover {
        p: Point,
        amp: Vec3,
        omega: f64,
        phase: Vec3,
    },
    Move {
        a: Point,
        b: Point,
        bow: Vec3,
    },
}

#[derive(Debug, Clone, PartialEq)]
struct Segment {
    t0: f64,
    dur: f64,
    kind: SegKind,
}

/// A continuous UAV trajectory from a start time.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    start: Timestamp,
    segments: Vec<Segment>,
    end: Point,
}

fn min_jerk(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
}

impl Trajectory {
    /// The true UAV centre at time `t` (held at the ends outside the flight).
    pub fn position_at(&self, t: Timestamp) -> Point {
        let s = t.secs_since(self.start);
        let i = self.segments.partition_point(|g| g.t0 <= s);
        let Some(seg) = i.checked_sub(1).and_then(|k| self.segments.get(k)) else {
            return self.segments.first().map_or(self.end, |g| g.start_point());
        };
        let tau = s - seg.t0;
        if tau >= seg.dur {
            return seg.end_point();
        }
        seg.at(tau)
    }

    /// Velocity at `t` (central difference over ±5 ms), m/s.
    pub fn velocity_at(&self, t: Timestamp) -> Vec3 {
        let a = self.position_at(t.offset(-5_000));
        let b = self.position_at(t.offset(5_000));
        (b - a) / 0.01
    }

    /// The flight's start time.
    pub fn start(&self) -> Timestamp {
        self.start
    }

    /// Generates a flight of `kind` lasting at least `duration_s` from `start`.
    pub fn generate<R: Rng>(
        kind: FlightKind,
        start: Timestamp,
        duration_s: f64,
        ground: &Ground,
        rng: &mut R,
    ) -> Self {
        Self::generate_from(kind, start, duration_s, ground, None, rng)
    }

    /// [`Trajectory::generate`], with a roaming flight's take-off forced onto the ground
    /// `takeoff_h` metres (horizontally) from the rig when given.
    pub fn generate_from<R: Rng>(
        kind: FlightKind,
        start: Timestamp,
        duration_s: f64,
        ground: &Ground,
        takeoff_h: Option<f64>,
        rng: &mut R,
    ) -> Self {
        let mut b = Builder {
            segments: Vec::new(),
            t: 0.0,
        };
        let d = duration_s.max(0.1);
        let end = match kind {
            FlightKind::Easy => b.easy(d, rng),
            FlightKind::Local | FlightKind::Far | FlightKind::Overhead | FlightKind::Agile => {
                let roam = Roam {
                    kind,
                    ground,
                    takeoff_h,
                };
                let pos = roam.take_off(&mut b, rng);
                roam.fly(&mut b, pos, d, rng)
            }
        };
        Trajectory {
            start,
            segments: b.segments,
            end,
        }
    }
}

/// The point at horizontal distance `h`, azimuth `az` (radians) and height `z`.
fn polar(h: f64, az: f64, z: f64) -> Point {
    Point::new(h * az.cos(), h * az.sin(), z)
}

/// `p` with its height kept between `min_agl` above the ground and [`MAX_ALTITUDE_M`].
fn above(ground: &Ground, p: Point, min_agl: f64) -> Point {
    let g = ground.height(p.x, p.y);
    Point::new(p.x, p.y, p.z.clamp(g + min_agl, MAX_ALTITUDE_M))
}

/// Horizontal distance at height `z` for a fraction `u` of 60 % of the Avia's 35° half-cone.
fn cone(z: f64, u: f64) -> f64 {
    u * 0.6 * z * 35f64.to_radians().tan()
}

/// The flights that roam between random waypoints: Local, Far, Overhead and Agile.
struct Roam<'g> {
    kind: FlightKind,
    ground: &'g Ground,
    /// A take-off on the ground this far from the rig (horizontally), whatever the kind.
    takeoff_h: Option<f64>,
}

impl Roam<'_> {
    /// The start of the flight: on the ground, hovering there and then climbing, or already in
    /// the air; returns where it is then.
    fn take_off<R: Rng>(&self, b: &mut Builder, rng: &mut R) -> Point {
        let kind = self.kind;
        if let Some(h) = self.takeoff_h {
            // On the ground itself (the Mid-360 sees it only once it rises into its view).
            let g0 = above(
                self.ground,
                polar(h, rng.random_range(0.0..TAU), f64::NEG_INFINITY),
                0.15,
            );
            b.hover(g0, rng.random_range(0.5..3.0), rng);
            let top = above(
                self.ground,
                Point::new(g0.x, g0.y, rng.random_range(3.0..12.0)),
                1.5,
            );
            b.go(g0, top, rng.random_range(1.0..3.5), 0.0);
            return top;
        }
        let (on_ground_p, gh, air) = match kind {
            FlightKind::Local | FlightKind::Agile => (0.7, (3.0, 10.0), ((3.0, 40.0), (3.0, 40.0))),
            FlightKind::Far => (0.4, (4.0, 20.0), ((40.0, 150.0), (10.0, MAX_ALTITUDE_M))),
            _ => (0.5, (0.8, 2.0), ((0.0, 1.0), (10.0, 60.0))),
        };
        if rng.random_bool(on_ground_p) {
            let g0 = polar(
                rng.random_range(gh.0..gh.1),
                rng.random_range(0.0..TAU),
                0.0,
            );
            let g0 = above(self.ground, g0, 0.15);
            b.hover(g0, rng.random_range(0.3..2.5), rng);
            let climb_z = match kind {
                FlightKind::Local => rng.random_range(3.0..15.0),
                FlightKind::Far => rng.random_range(10.0..40.0),
                _ => rng.random_range(4.0..8.0),
            };
            let top = above(self.ground, Point::new(g0.x, g0.y, climb_z), 1.5);
            b.go(g0, top, rng.random_range(1.5..4.0), 0.0);
            top
        } else {
            let z = rng.random_range(air.1 .0..air.1 .1);
            let h = if kind == FlightKind::Overhead {
                cone(z, rng.random())
            } else {
                rng.random_range(air.0 .0..air.0 .1)
            };
            above(self.ground, polar(h, rng.random_range(0.0..TAU), z), 1.5)
        }
    }

    /// Legs from `pos` (a move to the next waypoint, then a hover there) until the flight
    /// lasts `d` seconds; returns the last waypoint.
    fn fly<R: Rng>(&self, b: &mut Builder, mut pos: Point, d: f64, rng: &mut R) -> Point {
        let mut guard = 0;
        while b.t < d && guard < 1000 {
            guard += 1;
            let (next, speed, hover) = self.next_leg(pos, rng);
            let next = above(self.ground, next, 1.5);
            let bow = match self.kind {
                FlightKind::Overhead => 0.0,
                FlightKind::Agile => rng.random_range(-0.45..0.45),
                _ => rng.random_range(-0.15..0.15),
            };
            b.go(pos, next, speed, bow);
            pos = next;
            b.hover(pos, hover, rng);
        }
        pos
    }

    /// The next waypoint after `from` (before it is kept above the ground), the cruise speed
    /// to it and the hover time there.
    fn next_leg<R: Rng>(&self, from: Point, rng: &mut R) -> (Point, f64, f64) {
        match self.kind {
            FlightKind::Local => (
                polar(
                    rng.random_range(3.0..40.0),
                    rng.random_range(0.0..TAU),
                    rng.random_range(1.5..40.0),
                ),
                rng.random_range(1.5..6.0),
                rng.random_range(0.0..3.0),
            ),
            FlightKind::Far => (
                polar(
                    rng.random_range(20.0..150.0),
                    rng.random_range(0.0..TAU),
                    rng.random_range(10.0..MAX_ALTITUDE_M),
                ),
                rng.random_range(4.0..MAX_SPEED_MPS),
                rng.random_range(0.0..1.5),
            ),
            FlightKind::Agile => {
                let here = rng.random_range(0.0..1.0);
                let z = rng.random_range(2.0..30.0);
                let wp = if here < 0.25 {
                    // A climb or a drop: the next waypoint straight above or below the last.
                    Point::new(from.x, from.y, z)
                } else {
                    polar(rng.random_range(4.0..35.0), rng.random_range(0.0..TAU), z)
                };
                (wp, rng.random_range(3.0..9.0), rng.random_range(0.0..1.2))
            }
            _ => {
                let z = rng.random_range(3.0..MAX_ALTITUDE_M);
                (
                    polar(cone(z, rng.random()), rng.random_range(0.0..TAU), z),
                    rng.random_range(2.0..8.0),
                    rng.random_range(0.0..2.0),
                )
            }
        }
    }
}

struct Builder {
    segments: Vec<Segment>,
    t: f64,
}

impl Builder {
    /// The easy flight (the real sample's): a hover about a metre from the rig, a short move
    /// out to about 3 m, a hover there, a move round to one side and a hover to the end;
    /// returns the last waypoint.
    fn easy<R: Rng>(&mut self, d: f64, rng: &mut R) -> Point {
        let p1 = Point::new(
            -rng.random_range(0.8..1.15),
            rng.random_range(-0.25..0.25),
            rng.random_range(1.55..1.85),
        );
        self.hover(p1, rng.random_range(0.2..0.3) * d, rng);
        let p2 = Point::new(
            -rng.random_range(2.7..3.4),
            rng.random_range(-0.6..0.6),
            rng.random_range(1.45..1.75),
        );
        self.go_in(p1, p2, rng.random_range(1.2..1.8), 0.0);
        self.hover(p2, rng.random_range(0.3..0.4) * d, rng);
        let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
        let p3 = polar(
            rng.random_range(2.0..3.2),
            side * rng.random_range(60f64..120.0).to_radians(),
            rng.random_range(1.45..1.75),
        );
        self.go_in(p2, p3, rng.random_range(1.5..2.5), 0.2);
        self.hover(p3, d, rng);
        p3
    }
    fn hover<R: Rng>(&mut self, p: Point, dur: f64, rng: &mut R) {
        if dur <= 0.0 {
            return;
        }
        let scale = (dur / 3.0).min(1.0);
        let amp = Vec3::new(
            rng.random_range(0.01..0.06),
            rng.random_range(0.01..0.06),
            rng.random_range(0.005..0.03),
        ) * scale;
        let phase = Vec3::new(
            rng.random_range(0.0..TAU),
            rng.random_range(0.0..TAU),
            rng.random_range(0.0..TAU),
        );
        self.segments.push(Segment {
            t0: self.t,
            dur,
            kind: SegKind::Hover {
                p,
                amp,
                omega: rng.random_range(1.5..3.5),
                phase,
            },
        });
        self.t += dur;
    }

    /// Moves from `a` to `b` in about `dur` seconds (slower if that would exceed 3 m/s).
    fn go_in(&mut self, a: Point, b: Point, dur: f64, bow: f64) {
        let path = (b - a).norm() * (1.0 + PI * bow.abs());
        let speed = (1.875 * path / dur.max(0.1)).min(3.0);
        self.go(a, b, speed, bow);
    }

    /// Moves from `a` to `b` at a peak speed of at most `speed`; `bow` bends the path sideways
    /// by that fraction of its length.
    fn go(&mut self, a: Point, b: Point, speed: f64, bow: f64) {
        let ab = b - a;
        let len = ab.norm();
        if len < 1e-6 {
            return;
        }
        let side = Vec3::new(-ab.y, ab.x, 0.0);
        let bow_v = if side.norm() > 1e-9 {
            side.normalize() * (bow * len)
        } else {
            Vec3::zeros()
        };
        let path = len + PI * bow_v.norm();
        let speed = speed.clamp(0.1, MAX_SPEED_MPS);
        let dur = (1.875 * path / speed).max(0.5);
        self.segments.push(Segment {
            t0: self.t,
            dur,
            kind: SegKind::Move { a, b, bow: bow_v },
        });
        self.t += dur;
    }
}

impl Segment {
    fn at(&self, tau: f64) -> Point {
        match &self.kind {
            SegKind::Hover {
                p,
                amp,
                omega,
                phase,
            } => {
                let w = (PI * tau / self.dur).sin().powi(2);
                let wob = Vec3::new(
                    (omega * tau + phase.x).sin(),
                    (0.8 * omega * tau + phase.y).sin(),
                    (1.3 * omega * tau + phase.z).sin(),
                );
                p + amp.component_mul(&wob) * w
            }
            SegKind::Move { a, b, bow } => {
                let s = min_jerk(tau / self.dur);
                a + (b - a) * s + bow * (PI * s).sin()
            }
        }
    }
    fn start_point(&self) -> Point {
        match &self.kind {
            SegKind::Hover { p, .. } => *p,
            SegKind::Move { a, .. } => *a,
        }
    }
    fn end_point(&self) -> Point {
        match &self.kind {
            SegKind::Hover { p, .. } => *p,
            SegKind::Move { b, .. } => *b,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flights_are_bounded_and_continuous() {
        let ground = Ground::new(-1.15, 0.2, vec![]);
        let t0 = Timestamp::from_micros(1_706_255_621_000_000);
        for seed in 0..40u64 {
            let mut r = crate::seed::rng(seed);
            for kind in [
                FlightKind::Easy,
                FlightKind::Local,
                FlightKind::Far,
                FlightKind::Overhead,
                FlightKind::Agile,
            ] {
                let tr = Trajectory::generate(kind, t0, 20.0, &ground, &mut r);
                let mut prev = tr.position_at(t0);
                for k in 1..=2000 {
                    let t = t0.offset(k * 10_000);
                    let p = tr.position_at(t);
                    assert!(p.z <= 100.0 && p.z >= -1.1, "{kind:?} {p:?}");
                    let v = (p - prev).norm() / 0.01;
                    assert!(v <= MAX_SPEED_MPS + 0.5, "{kind:?} speed {v}");
                    prev = p;
                }
            }
        }
    }
}
