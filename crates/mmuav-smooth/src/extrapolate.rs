//! Extrapolation of a trajectory beyond its first/last sample.
//!
//! The ends of a track that no detector saw are the largest error source of the original
//! method: a plain linear extrapolation of the end segment keeps the last (often noisy, often
//! decelerating) velocity forever. The strategies:
//!
//! * [`Extrapolation::Hold`]: constant position (the end point).
//! * [`Extrapolation::Linear`]: the original: the straight line through the last two samples.
//! * [`Extrapolation::BoundedVelocity`]: the velocity is the least-squares slope over the last
//!   `window_s` seconds, its magnitude clamped to `max_speed`, and it decays exponentially with
//!   time constant `tau_s`: `p(dt) = p_end + v tau (1 - exp(-dt / tau))`. Speed is therefore
//!   always `<= max_speed` and the total excursion `<= max_speed * tau_s`; the prediction settles
//!   instead of running away. Optionally `z >= ground_z`: where the prediction reaches that
//!   ground it stays at the touchdown point, across as well as up (a UAV on the ground does not
//!   slide along it; before the first sample, it took off from there).
//! * [`Extrapolation::Ar`]: AR(3) forecast per axis on the (regular) end samples, with the
//!   stability guard of [`crate::ar`] (damped linear fallback).
//!
//! Times are seconds (`f64`) on any common origin; the start side works on the time-reversed
//! track.

use crate::ar::{damped_linear, Ar3, ArConfig};
use mmuav_core::{Point, Vec3};
use thiserror::Error;

/// Why an extrapolator could not be built.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum ExtrapolateError {
    #[error("no samples to extrapolate from")]
    Empty,
    #[error("times and points differ in length ({0} vs {1})")]
    LengthMismatch(usize, usize),
    #[error("times must be finite and strictly increasing (index {0})")]
    BadTimes(usize),
    #[error("non-finite point at index {0}")]
    NonFinite(usize),
}

/// Which end of the track is extrapolated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Side {
    /// Before the first sample.
    Start,
    /// After the last sample.
    End,
}

/// How to extrapolate beyond the ends.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Extrapolation {
    /// Constant position.
    Hold,
    /// The original: the line through the end segment (last two samples), unbounded.
    Linear,
    /// Clamped, exponentially decaying velocity (see the module doc).
    BoundedVelocity {
        /// Largest speed in m/s (e.g. 10 for a small UAV).
        max_speed: f64,
        /// Decay time constant of the velocity in seconds (`<= 0` = hold).
        tau_s: f64,
        /// Length of the end stretch the velocity is fitted on, in seconds.
        window_s: f64,
        /// Lower bound of z (the ground), if any.
        ground_z: Option<f64>,
    },
    /// AR(3) forecast per axis on the end samples (assumed regularly spaced).
    Ar,
}

impl Extrapolation {
    /// The same extrapolation with `z >= ground_z` where it has a ground bound (the
    /// bounded-velocity model); the others are returned unchanged.
    pub fn with_ground(self, ground: f64) -> Self {
        match self {
            Self::BoundedVelocity {
                max_speed,
                tau_s,
                window_s,
                ..
            } if ground.is_finite() => Self::BoundedVelocity {
                max_speed,
                tau_s,
                window_s,
                ground_z: Some(ground),
            },
            other => other,
        }
    }
}

impl Default for Extrapolation {
    fn default() -> Self {
        Self::BoundedVelocity {
            max_speed: 10.0,
            tau_s: 1.0,
            window_s: 0.5,
            ground_z: None,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Model {
    Hold,
    Linear {
        v: Vec3,
    },
    Decaying {
        v: Vec3,
        tau: f64,
        ground_z: Option<f64>,
    },
    Ar {
        step: f64,
        history: Vec<[f64; 3]>,
        models: [Option<Ar3>; 3],
        damping: f64,
    },
}

/// An extrapolator for one end of a track, built once and evaluated at any time.
#[derive(Debug, Clone, PartialEq)]
pub struct Extrapolator {
    side: Side,
    t_end: f64,
    anchor: Point,
    model: Model,
}

impl Extrapolator {
    /// Builds the extrapolator of `side` from the track samples `(times, points)` (times strictly
    /// increasing, seconds). A single sample gives a hold for every strategy.
    pub fn new(
        strategy: &Extrapolation,
        times: &[f64],
        points: &[Point],
        side: Side,
    ) -> Result<Self, ExtrapolateError> {
        if times.len() != points.len() {
            return Err(ExtrapolateError::LengthMismatch(times.len(), points.len()));
        }
        if times.is_empty() {
            return Err(ExtrapolateError::Empty);
        }
        if let Some(i) = times.iter().position(|t| !t.is_finite()) {
            return Err(ExtrapolateError::BadTimes(i));
        }
        if let Some(i) = times.windows(2).position(|w| w[1] <= w[0]) {
            return Err(ExtrapolateError::BadTimes(i + 1));
        }
        if let Some(i) = points
            .iter()
            .position(|p| !p.coords.iter().all(|v| v.is_finite()))
        {
            return Err(ExtrapolateError::NonFinite(i));
        }
        // Work on "time since the end, growing outwards": reverse for the start.
        let (tt, pp): (Vec<f64>, Vec<Point>) = match side {
            Side::End => (times.to_vec(), points.to_vec()),
            Side::Start => (
                times.iter().rev().map(|t| -t).collect(),
                points.iter().rev().copied().collect(),
            ),
        };
        let n = tt.len();
        let anchor = pp[n - 1];
        let t_end = tt[n - 1];
        let model = if n < 2 {
            Model::Hold
        } else {
            match *strategy {
                Extrapolation::Hold => Model::Hold,
                Extrapolation::Linear => {
                    let dt = tt[n - 1] - tt[n - 2];
                    Model::Linear {
                        v: (pp[n - 1] - pp[n - 2]) / dt,
                    }
                }
                Extrapolation::BoundedVelocity {
                    max_speed,
                    tau_s,
                    window_s,
                    ground_z,
                } => {
                    let v = end_velocity(&tt, &pp, window_s);
                    let max_speed = if max_speed.is_finite() {
                        max_speed.max(0.0)
                    } else {
                        f64::INFINITY
                    };
                    let speed = v.norm();
                    let v = if speed > max_speed && speed > 0.0 {
                        v * (max_speed / speed)
                    } else {
                        v
                    };
                    if tau_s.is_nan() || tau_s <= 0.0 {
                        Model::Hold
                    } else {
                        Model::Decaying {
                            v,
                            tau: tau_s,
                            ground_z,
                        }
                    }
                }
                Extrapolation::Ar => {
                    let step = (tt[n - 1] - tt[0]) / (n - 1) as f64;
                    let cfg = ArConfig::default();
                    let history: Vec<[f64; 3]> = pp.iter().map(|p| [p.x, p.y, p.z]).collect();
                    let models = [0, 1, 2].map(|a| {
                        let s: Vec<Option<f64>> = history.iter().map(|h| Some(h[a])).collect();
                        Ar3::fit(&s, cfg.intercept, cfg.min_windows)
                            .ok()
                            .filter(|m| m.is_stable(cfg.max_root_modulus))
                    });
                    let keep = history.len().saturating_sub(3);
                    let history = history[keep..].to_vec();
                    Model::Ar {
                        step,
                        history,
                        models,
                        damping: cfg.fallback_damping,
                    }
                }
            }
        };
        Ok(Self {
            side,
            t_end,
            anchor,
            model,
        })
    }

    /// Which end this extrapolator serves.
    pub fn side(&self) -> Side {
        self.side
    }

    /// The predicted position at time `t` (seconds, same origin as the samples). Times on the
    /// inner side of the end give the end point.
    pub fn at(&self, t: f64) -> Point {
        let dt = match self.side {
            Side::End => t - self.t_end,
            Side::Start => -t - self.t_end,
        };
        if dt.is_nan() || dt <= 0.0 {
            return self.anchor;
        }
        match &self.model {
            Model::Hold => self.anchor,
            Model::Linear { v } => self.anchor + v * dt,
            Model::Decaying { v, tau, ground_z } => {
                // A UAV that reaches the ground stays where it touched down (before its first
                // sample: it took off from there).
                let dt = match ground_z {
                    Some(g) => dt.min(touchdown_s(self.anchor.z, v.z, *tau, *g)),
                    None => dt,
                };
                let mut p = self.anchor + v * (tau * (1.0 - (-dt / tau).exp()));
                if let Some(g) = ground_z {
                    p.z = p.z.max(*g);
                }
                p
            }
            Model::Ar {
                step,
                history,
                models,
                damping,
            } => {
                if step.is_nan() || *step <= 0.0 {
                    return self.anchor;
                }
                let steps_f = (dt / step).ceil().min(1e6);
                let steps = steps_f as usize;
                let frac = dt / step - (steps_f - 1.0);
                let mut out = [0.0; 3];
                for (a, o) in out.iter_mut().enumerate() {
                    let h: Vec<f64> = history.iter().map(|p| p[a]).collect();
                    let f = match models[a] {
                        Some(m) if h.len() >= 3 => m.forecast(&h, steps),
                        _ => damped_linear(&h, steps, *damping),
                    };
                    let last = h.last().copied().unwrap_or(0.0);
                    let hi = f.last().copied().unwrap_or(last);
                    let lo = if steps >= 2 {
                        f.get(steps - 2).copied().unwrap_or(last)
                    } else {
                        last
                    };
                    *o = lo + frac * (hi - lo);
                }
                Point::new(out[0], out[1], out[2])
            }
        }
    }
}

/// Least-squares slope of the samples within `window_s` of the last one (at least the last
/// two samples), in units per second.
/// The time (seconds outwards from the end) at which the decaying extrapolation from height
/// `z0` with vertical speed `vz` and time constant `tau` reaches `ground`: 0 where it starts
/// on or below it and descends, infinite where it never gets there.
fn touchdown_s(z0: f64, vz: f64, tau: f64, ground: f64) -> f64 {
    if vz >= 0.0 || vz.is_nan() {
        return f64::INFINITY;
    }
    if z0 <= ground {
        return 0.0;
    }
    // z0 + vz tau (1 - exp(-dt / tau)) = ground
    let f = (z0 - ground) / (-vz * tau);
    if f >= 1.0 || f.is_nan() {
        f64::INFINITY
    } else {
        -tau * (1.0 - f).ln()
    }
}

fn end_velocity(tt: &[f64], pp: &[Point], window_s: f64) -> Vec3 {
    let n = tt.len();
    let t_end = tt[n - 1];
    let w = if window_s.is_finite() {
        window_s.max(0.0)
    } else {
        f64::INFINITY
    };
    let mut start = n - 2;
    while start > 0 && t_end - tt[start - 1] <= w {
        start -= 1;
    }
    let ts = &tt[start..];
    let ps = &pp[start..];
    let cnt = ts.len() as f64;
    let tm = ts.iter().sum::<f64>() / cnt;
    let pm: Vec3 = ps.iter().map(|p| p.coords).sum::<Vec3>() / cnt;
    let mut num = Vec3::zeros();
    let mut den = 0.0;
    for (t, p) in ts.iter().zip(ps) {
        let d = t - tm;
        num += (p.coords - pm) * d;
        den += d * d;
    }
    if den > 0.0 {
        num / den
    } else {
        Vec3::zeros()
    }
}
