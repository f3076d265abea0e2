//! Trajectory assembly: from a sparse, gappy track to a position at every query time.
//!
//! [`SmoothedTrajectory::fit`] runs, per axis:
//! 1. **resample** the track onto a regular grid from its first to its last sample
//!    (`grid_hz`, the step adjusted so both ends are grid nodes). A node is *observed* when the
//!    samples bracketing it are at most `max_interp_gap_s` apart (value: linear interpolation) or
//!    a sample lies within half a step of it (value: that sample); otherwise it is missing;
//! 2. **complete** the missing nodes: AR(3) forward/backward blend ([`crate::ar::complete`]) or
//!    linear interpolation;
//! 3. **smooth** with the splrep smoothing spline ([`crate::spline::splrep`]) on the grid.
//!    Observed nodes have weight 1, completed nodes `completed_weight`; the smoothing factor is
//!    scipy's `s` (an upper bound on `sum (w (y - g))^2`), given either absolutely
//!    ([`SmoothingFactor::Absolute`], what the original code passed to splrep) or per point
//!    ([`SmoothingFactor::PerPoint`]: `s = f * sum w^2`, i.e. `f` is the tolerated mean squared
//!    residual of an observed node, the noise variance `σ²` in m², so `s = m σ²` with unit
//!    weights — scipy's recommendation for `w = 1/σ`, scaled);
//! 4. **extrapolate** before the first and after the last sample with the configured
//!    [`Extrapolation`] strategy, fitted on the smoothed grid samples;
//! 5. evaluate at the query times.
//!
//! Degenerate input: an empty track is an error; a single sample (after merging duplicates)
//! gives that position at every query time; samples with equal timestamps are averaged;
//! decreasing timestamps or non-finite coordinates are errors.

use crate::ar::{self, ArConfig, ArError};
use crate::extrapolate::{ExtrapolateError, Extrapolation, Extrapolator, Side};
use crate::spline::{splrep, Spline, SplineError, MAX_DEGREE};
use mmuav_core::{Point, Stamped, Timestamp};
use thiserror::Error;

/// Why a trajectory could not be assembled.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SmoothError {
    #[error("the trajectory is empty")]
    Empty,
    #[error("trajectory times must be ascending; sample {0} is earlier than its predecessor")]
    NotAscending(usize),
    #[error("non-finite coordinate in sample {0}")]
    NonFinite(usize),
    #[error("invalid configuration: {0}")]
    BadConfig(&'static str),
    #[error(transparent)]
    Spline(#[from] SplineError),
    #[error(transparent)]
    Ar(#[from] ArError),
    #[error(transparent)]
    Extrapolate(#[from] ExtrapolateError),
}

/// How missing grid nodes are completed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CompletionMethod {
    /// AR(3), forward/backward blended across gaps.
    Ar3,
    /// Linear interpolation between the gap ends.
    Linear,
}

/// The smoothing factor `s` of the spline.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SmoothingFactor {
    /// scipy's `s` as is (independent of the number of grid nodes).
    Absolute(f64),
    /// `s = f * sum w_i^2` (`= f m` with unit weights): `f` is the noise variance in m².
    PerPoint(f64),
}

/// Spline smoothing settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Smoothing {
    /// Spline degree, 1..=5 (3 = cubic). Reduced automatically for very short tracks.
    pub degree: usize,
    pub factor: SmoothingFactor,
    /// Weight (`w`, as in splrep) of completed (not observed) grid nodes, > 0.
    pub completed_weight: f64,
}

impl Default for Smoothing {
    fn default() -> Self {
        Self {
            degree: 3,
            factor: SmoothingFactor::PerPoint(0.01),
            completed_weight: 0.5,
        }
    }
}

/// Settings of the whole completion + smoothing + extrapolation chain. `Default` is the improved
/// method; [`SmoothConfig::original`] reproduces the challenge winner's settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct SmoothConfig {
    /// Rate of the regular resampling grid, Hz.
    pub grid_hz: f64,
    /// Samples further apart than this (seconds) leave the grid nodes between them missing.
    pub max_interp_gap_s: f64,
    pub completion: CompletionMethod,
    pub ar: ArConfig,
    pub smoothing: Smoothing,
    pub extrapolation: Extrapolation,
}

impl Default for SmoothConfig {
    fn default() -> Self {
        Self {
            grid_hz: 10.0,
            max_interp_gap_s: 0.35,
            completion: CompletionMethod::Ar3,
            ar: ArConfig::default(),
            smoothing: Smoothing::default(),
            extrapolation: Extrapolation::default(),
        }
    }
}

impl SmoothConfig {
    /// The original code's settings: AR(3) completion on a 10 Hz grid, splrep with `s = 0.5`
    /// (absolute, all nodes weight 1) and plain linear extrapolation of the end segments.
    pub fn original() -> Self {
        Self {
            grid_hz: 10.0,
            max_interp_gap_s: 0.35,
            completion: CompletionMethod::Ar3,
            ar: ArConfig::default(),
            smoothing: Smoothing {
                degree: 3,
                factor: SmoothingFactor::Absolute(0.5),
                completed_weight: 1.0,
            },
            extrapolation: Extrapolation::Linear,
        }
    }

    fn validate(&self) -> Result<(), SmoothError> {
        if !(self.grid_hz.is_finite() && self.grid_hz > 0.0) {
            return Err(SmoothError::BadConfig("grid_hz must be finite and > 0"));
        }
        if self.max_interp_gap_s.is_nan() || self.max_interp_gap_s < 0.0 {
            return Err(SmoothError::BadConfig("max_interp_gap_s must be >= 0"));
        }
        if !(1..=MAX_DEGREE).contains(&self.smoothing.degree) {
            return Err(SmoothError::BadConfig("smoothing degree must be in 1..=5"));
        }
        let w = self.smoothing.completed_weight;
        if !(w.is_finite() && w > 0.0) {
            return Err(SmoothError::BadConfig(
                "completed_weight must be finite and > 0",
            ));
        }
        let f = match self.smoothing.factor {
            SmoothingFactor::Absolute(f) | SmoothingFactor::PerPoint(f) => f,
        };
        if !(f.is_finite() && f >= 0.0) {
            return Err(SmoothError::BadConfig(
                "smoothing factor must be finite and >= 0",
            ));
        }
        Ok(())
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Curve {
    Constant(Point),
    Splines(Box<[Spline; 3]>),
}

/// The resampled grid of a fitted trajectory (diagnostics).
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Node times, seconds since the first sample.
    pub times_s: Vec<f64>,
    /// Completed (not yet smoothed) node positions.
    pub completed: Vec<Point>,
    /// Whether each node was observed (`false` = completed).
    pub observed: Vec<bool>,
}

/// A completed, smoothed trajectory that can be evaluated at any time.
#[derive(Debug, Clone, PartialEq)]
pub struct SmoothedTrajectory {
    t0: Timestamp,
    t1: Timestamp,
    span_s: f64,
    curve: Curve,
    start: Extrapolator,
    end: Extrapolator,
    grid: Grid,
}

/// Merges equal timestamps (averaging) and validates order and finiteness.
fn clean(track: &[Stamped<Point>]) -> Result<Vec<(Timestamp, Point)>, SmoothError> {
    if track.is_empty() {
        return Err(SmoothError::Empty);
    }
    let mut out: Vec<(Timestamp, Point, usize)> = Vec::with_capacity(track.len());
    for (i, s) in track.iter().enumerate() {
        if !s.value.coords.iter().all(|v| v.is_finite()) {
            return Err(SmoothError::NonFinite(i));
        }
        match out.last_mut() {
            Some((t, p, cnt)) if *t == s.t => {
                *cnt += 1;
                let c = *cnt as f64;
                *p += (s.value - *p) / c;
            }
            Some((t, _, _)) if *t > s.t => return Err(SmoothError::NotAscending(i)),
            _ => out.push((s.t, s.value, 1)),
        }
    }
    Ok(out.into_iter().map(|(t, p, _)| (t, p)).collect())
}

impl SmoothedTrajectory {
    /// Resamples, completes, smooths and prepares the end extrapolation of `track` (times
    /// ascending; see the module doc).
    pub fn fit(track: &[Stamped<Point>], cfg: &SmoothConfig) -> Result<Self, SmoothError> {
        cfg.validate()?;
        let samples = clean(track)?;
        let t0 = samples[0].0;
        let t1 = samples[samples.len() - 1].0;
        if samples.len() == 1 {
            let p = samples[0].1;
            let hold = Extrapolator::new(&Extrapolation::Hold, &[0.0], &[p], Side::End)?;
            let hold_start = Extrapolator::new(&Extrapolation::Hold, &[0.0], &[p], Side::Start)?;
            return Ok(Self {
                t0,
                t1,
                span_s: 0.0,
                curve: Curve::Constant(p),
                start: hold_start,
                end: hold,
                grid: Grid {
                    times_s: vec![0.0],
                    completed: vec![p],
                    observed: vec![true],
                },
            });
        }
        let ts: Vec<f64> = samples.iter().map(|(t, _)| t.secs_since(t0)).collect();
        let span = t1.secs_since(t0);
        let nsteps = ((span * cfg.grid_hz).round() as usize).max(1);
        let step = span / nsteps as f64;
        let times_s: Vec<f64> = (0..=nsteps)
            .map(|i| {
                if i == nsteps {
                    span
                } else {
                    span * i as f64 / nsteps as f64
                }
            })
            .collect();

        // 1. Resample.
        let nodes: Vec<Option<Point>> = times_s
            .iter()
            .map(|&tau| node_value(&ts, &samples, tau, step, cfg.max_interp_gap_s))
            .collect();
        let observed: Vec<bool> = nodes.iter().map(Option::is_some).collect();

        // 2. Complete, per axis.
        let mut axes: [Vec<f64>; 3] = Default::default();
        for (a, axis) in axes.iter_mut().enumerate() {
            let series: Vec<Option<f64>> = nodes.iter().map(|p| p.map(|p| p[a])).collect();
            *axis = match cfg.completion {
                CompletionMethod::Ar3 => ar::complete(&series, &cfg.ar)?.values,
                CompletionMethod::Linear => linear_fill(&series),
            };
        }
        let completed: Vec<Point> = (0..times_s.len())
            .map(|i| Point::new(axes[0][i], axes[1][i], axes[2][i]))
            .collect();

        // 3. Smooth.
        let w: Vec<f64> = observed
            .iter()
            .map(|&o| {
                if o {
                    1.0
                } else {
                    cfg.smoothing.completed_weight
                }
            })
            .collect();
        let s = match cfg.smoothing.factor {
            SmoothingFactor::Absolute(s) => s,
            SmoothingFactor::PerPoint(f) => f * w.iter().map(|v| v * v).sum::<f64>(),
        };
        let k = cfg.smoothing.degree.min(times_s.len() - 1);
        let fit_axis = |a: usize| -> Result<Spline, SplineError> {
            Ok(splrep(&times_s, &axes[a], Some(&w), k, s)?.spline)
        };
        let splines = [fit_axis(0)?, fit_axis(1)?, fit_axis(2)?];
        let smoothed: Vec<Point> = times_s
            .iter()
            .map(|&t| Point::new(splines[0].eval(t), splines[1].eval(t), splines[2].eval(t)))
            .collect();

        // 4. Extrapolators.
        let start = Extrapolator::new(&cfg.extrapolation, &times_s, &smoothed, Side::Start)?;
        let end = Extrapolator::new(&cfg.extrapolation, &times_s, &smoothed, Side::End)?;
        Ok(Self {
            t0,
            t1,
            span_s: span,
            curve: Curve::Splines(Box::new(splines)),
            start,
            end,
            grid: Grid {
                times_s,
                completed,
                observed,
            },
        })
    }

    /// First and last sample time.
    pub fn time_range(&self) -> (Timestamp, Timestamp) {
        (self.t0, self.t1)
    }

    /// The resampled, completed grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The per-axis smoothing splines (x, y, z) over seconds since the first sample; `None`
    /// for a single-sample track.
    pub fn splines(&self) -> Option<&[Spline; 3]> {
        match &self.curve {
            Curve::Splines(s) => Some(s),
            Curve::Constant(_) => None,
        }
    }

    /// Position at `t`: the smoothing spline inside the track, the extrapolation outside.
    pub fn position(&self, t: Timestamp) -> Point {
        let tau = t.secs_since(self.t0);
        match &self.curve {
            Curve::Constant(p) => *p,
            Curve::Splines(sp) => {
                if tau < 0.0 {
                    self.start.at(tau)
                } else if tau > self.span_s {
                    self.end.at(tau)
                } else {
                    Point::new(sp[0].eval(tau), sp[1].eval(tau), sp[2].eval(tau))
                }
            }
        }
    }

    /// Positions at all `queries` (any order).
    pub fn positions(&self, queries: &[Timestamp]) -> Vec<Point> {
        queries.iter().map(|&q| self.position(q)).collect()
    }
}

/// Completes, smooths and extrapolates `track`, and evaluates it at `queries`.
pub fn smooth_trajectory(
    track: &[Stamped<Point>],
    queries: &[Timestamp],
    cfg: &SmoothConfig,
) -> Result<Vec<Point>, SmoothError> {
    Ok(SmoothedTrajectory::fit(track, cfg)?.positions(queries))
}

/// What [`interpolate_linear`] answers outside the track's time span.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinearEnds {
    /// The end positions are held.
    Hold,
    /// The first and last segments are extended (scipy's `interp1d(fill_value="extrapolate")`;
    /// a one-sample track is held).
    Extend,
}

/// Linear interpolation of `track` (times ascending; duplicates averaged) at `queries` (any
/// order); outside the track, `ends` decides.
pub fn interpolate_linear(
    track: &[Stamped<Point>],
    queries: &[Timestamp],
    ends: LinearEnds,
) -> Result<Vec<Point>, SmoothError> {
    let samples = clean(track)?;
    let n = samples.len();
    let segment = |j: usize, q: Timestamp| {
        let (ta, pa) = samples[j - 1];
        let (tb, pb) = samples[j];
        let f = q.secs_since(ta) / tb.secs_since(ta);
        pa + (pb - pa) * f
    };
    Ok(queries
        .iter()
        .map(|&q| {
            let j = samples.partition_point(|(t, _)| *t <= q);
            match (ends, j) {
                (LinearEnds::Extend, _) if n >= 2 => segment(j.clamp(1, n - 1), q),
                (_, 0) => samples[0].1,
                (_, j) if j >= n => samples[n - 1].1,
                (_, j) => segment(j, q),
            }
        })
        .collect())
}

/// The value of a grid node at `tau` seconds (see the module doc), `None` when in a gap.
fn node_value(
    ts: &[f64],
    samples: &[(Timestamp, Point)],
    tau: f64,
    step: f64,
    max_gap: f64,
) -> Option<Point> {
    let n = ts.len();
    let j = ts.partition_point(|&t| t <= tau).clamp(1, n - 1);
    let (ta, tb) = (ts[j - 1], ts[j]);
    let (pa, pb) = (samples[j - 1].1, samples[j].1);
    if tau == ta {
        return Some(pa);
    }
    if tau == tb {
        return Some(pb);
    }
    if tb - ta <= max_gap {
        let f = ((tau - ta) / (tb - ta)).clamp(0.0, 1.0);
        return Some(pa + (pb - pa) * f);
    }
    let (da, db) = ((tau - ta).abs(), (tb - tau).abs());
    if da.min(db) <= 0.5 * step {
        return Some(if da <= db { pa } else { pb });
    }
    None
}

/// Linear interpolation of the missing values; ends held at the nearest available value.
fn linear_fill(series: &[Option<f64>]) -> Vec<f64> {
    let known: Vec<(usize, f64)> = series
        .iter()
        .enumerate()
        .filter_map(|(i, v)| v.map(|v| (i, v)))
        .collect();
    let mut out = vec![0.0; series.len()];
    let (Some(&(i_first, y_first)), Some(&(i_last, y_last))) = (known.first(), known.last()) else {
        return out;
    };
    for v in out.iter_mut().take(i_first) {
        *v = y_first;
    }
    for v in out.iter_mut().skip(i_last) {
        *v = y_last;
    }
    for pair in known.windows(2) {
        let ((i0, y0), (i1, y1)) = (pair[0], pair[1]);
        for (i, v) in out.iter_mut().enumerate().take(i1 + 1).skip(i0) {
            let f = (i - i0) as f64 / (i1 - i0) as f64;
            *v = y0 + f * (y1 - y0);
        }
    }
    out
}
