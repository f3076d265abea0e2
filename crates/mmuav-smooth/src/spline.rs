//! Smoothing B-splines with `scipy.interpolate.splrep` / `splev` parity.
//!
//! The fit is [`splinefit`]'s (a pure-Rust translation of P. Dierckx' FITPACK `curfit`, the
//! routine `scipy.interpolate.splrep(x, y, w, k, s)` runs): the same knots as scipy and
//! coefficients to rounding on all 24 cases of `tests/splrep_parity.rs` (see also
//! `tests/splinefit_parity.rs`). This module adapts it to scipy's conventions:
//!
//! * the smoothing factor: splinefit's `smoothing_spline(rms)` runs `curfit` with
//!   `s = m rms²`; [`splrep`] passes `rms = sqrt(s / m)`;
//! * `fp` and the status (`ier`), which splinefit does not return, are recomputed from the fit;
//! * evaluation ([`Spline::eval`]) is de Boor's recursion here, with scipy's default `ext = 0`
//!   (outside `[t_k, t_{n-k-1}]` the end polynomial pieces are extrapolated): splinefit's
//!   `evaluate` clamps to the base interval (scipy's `ext = 3`) and fails the fixture points
//!   5 % beyond the data;
//! * inputs are validated here with errors that name the offending index (splinefit panics
//!   on length mismatches and reports a bare code for the rest).
//!
//! Where FITPACK ends with `ier = 2` or `3` (scipy warns and returns the last iterate)
//! splinefit returns no spline, and [`splrep`] fails with [`SplineError::Fit`].

use splinefit::SplineCurveFit;
use thiserror::Error;

/// Largest supported degree (FITPACK's limit).
pub const MAX_DEGREE: usize = 5;
const K1MAX: usize = MAX_DEGREE + 1;

/// Relative tolerance of `|fp - s|` in FITPACK's smoothing-parameter iteration (its `tol`).
const TOL: f64 = 1e-3;

/// Why a spline could not be fitted or built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SplineError {
    #[error("spline degree k = {0} is not in 1..=5")]
    BadDegree(usize),
    #[error("need more than k = {k} data points, got {m}")]
    TooFewPoints { m: usize, k: usize },
    #[error("lengths differ: x has {x}, y has {y}, w has {w}")]
    LengthMismatch { x: usize, y: usize, w: usize },
    #[error("x must be strictly increasing; x[{0}] <= x[{0}-1]")]
    NotIncreasing(usize),
    #[error("non-finite x or y at index {0}")]
    NonFinite(usize),
    #[error("weight w[{0}] must be finite and > 0")]
    BadWeight(usize),
    #[error("smoothing factor s = {0} must be finite and >= 0")]
    BadSmoothing(f64),
    #[error("invalid spline representation: {0}")]
    BadRepresentation(&'static str),
    /// splinefit (FITPACK `curfit`) gave up; its message (`ier` 1..3: too many knots needed,
    /// or the `p` iteration failed, which FITPACK reports for an `s` that is too small).
    #[error("spline fit failed (k = {k}, m = {m}, s = {s}): {msg}")]
    Fit {
        k: usize,
        m: usize,
        s: f64,
        msg: String,
    },
}

/// How the fit ended (FITPACK's `ier`; splinefit does not report it, so it is read off the
/// result: see [`splrep`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum FitStatus {
    /// `ier = 0`: a smoothing spline with `|fp - s| <= 0.001 s`.
    Smoothing,
    /// `ier = -1`: the interpolating spline (`fp = 0`).
    Interpolating,
    /// `ier = -2`: the least-squares polynomial of degree `k` (`s >= fp0`).
    Polynomial,
}

/// A B-spline in FITPACK's `(t, c, k)` form: `n` knots, `n - k - 1` coefficients, degree `k`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Spline {
    t: Vec<f64>,
    c: Vec<f64>,
    k: usize,
}

/// A fitted spline and its fit diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub struct SplineFit {
    pub spline: Spline,
    /// Weighted residual sum of squares `sum (w (y - g(x)))^2`.
    pub fp: f64,
    pub status: FitStatus,
}

impl Spline {
    /// Builds a spline from knots `t` (non-decreasing, at least `2k + 2`), coefficients `c`
    /// (at least `n - k - 1`; extra trailing entries, as scipy pads them, are dropped) and degree
    /// `k <= 5` (`k = 0` allowed here, for derivatives).
    pub fn from_parts(t: Vec<f64>, mut c: Vec<f64>, k: usize) -> Result<Self, SplineError> {
        if k > MAX_DEGREE {
            return Err(SplineError::BadDegree(k));
        }
        let n = t.len();
        if n < 2 * k + 2 {
            return Err(SplineError::BadRepresentation("fewer than 2k + 2 knots"));
        }
        if t.iter().any(|v| !v.is_finite()) || t.windows(2).any(|p| p[1] < p[0]) {
            return Err(SplineError::BadRepresentation(
                "knots must be finite and non-decreasing",
            ));
        }
        let nc = n - k - 1;
        if c.len() < nc {
            return Err(SplineError::BadRepresentation(
                "fewer than n - k - 1 coefficients",
            ));
        }
        c.truncate(nc);
        if t[k] >= t[nc] {
            return Err(SplineError::BadRepresentation("empty base interval"));
        }
        Ok(Self { t, c, k })
    }

    /// The knots `t` (length `n`).
    pub fn knots(&self) -> &[f64] {
        &self.t
    }

    /// The B-spline coefficients (length `n - k - 1`).
    pub fn coefficients(&self) -> &[f64] {
        &self.c
    }

    /// The degree `k`.
    pub fn degree(&self) -> usize {
        self.k
    }

    /// The base interval `[t_k, t_{n-k-1}]` (the data range for a fitted spline).
    pub fn domain(&self) -> (f64, f64) {
        (self.t[self.k], self.t[self.c.len()])
    }

    /// Value at `x` (scipy `splev` with `ext = 0`: extrapolates outside the base interval).
    /// A NaN `x` gives NaN.
    pub fn eval(&self, x: f64) -> f64 {
        let k = self.k;
        let nk1 = self.c.len();
        // Interval l with t[l] <= x < t[l+1], clamped to k..=nk1-1.
        let inner = &self.t[k + 1..nk1];
        let l = k + inner.partition_point(|&v| v <= x);
        let h = bspline_basis(&self.t, k, x, l);
        let mut sum = 0.0;
        for (j, hj) in h.iter().take(k + 1).enumerate() {
            sum += self.c[l - k + j] * hj;
        }
        sum
    }

    /// Values at many points.
    pub fn eval_many(&self, xs: &[f64]) -> Vec<f64> {
        xs.iter().map(|&x| self.eval(x)).collect()
    }

    /// The derivative spline (degree `k - 1`, scipy `splder`). A degree-0 spline gives the zero
    /// spline of degree 0.
    pub fn derivative(&self) -> Spline {
        let k = self.k;
        if k == 0 {
            return Spline {
                t: self.t.clone(),
                c: vec![0.0; self.c.len()],
                k: 0,
            };
        }
        let nc = self.c.len();
        let mut d = Vec::with_capacity(nc.saturating_sub(1));
        for i in 0..nc.saturating_sub(1) {
            let dt = self.t[i + k + 1] - self.t[i + 1];
            d.push(if dt > 0.0 {
                k as f64 * (self.c[i + 1] - self.c[i]) / dt
            } else {
                0.0
            });
        }
        let n = self.t.len();
        Spline {
            t: self.t[1..n - 1].to_vec(),
            c: d,
            k: k - 1,
        }
    }
}

/// The `k + 1` B-splines of degree `k` that are non-zero on `[t[l], t[l+1])`, evaluated at `x`
/// (Cox–de Boor recursion). Entry `j` belongs to coefficient `l - k + j`.
/// Requires `k <= l` and `l + k + 1 <= t.len() - 1`... guaranteed by the callers.
fn bspline_basis(t: &[f64], k: usize, x: f64, l: usize) -> [f64; K1MAX] {
    let mut h = [0.0; K1MAX];
    let mut hh = [0.0; K1MAX];
    h[0] = 1.0;
    for j in 1..=k {
        hh[..j].copy_from_slice(&h[..j]);
        h[0] = 0.0;
        for i in 1..=j {
            let li = l + i;
            let lj = li - j;
            let d = t[li] - t[lj];
            if d == 0.0 {
                h[i] = 0.0;
            } else {
                let f = hh[i - 1] / d;
                h[i - 1] += f * (t[li] - x);
                h[i] = f * (x - t[lj]);
            }
        }
    }
    h
}

/// Validated input of [`splrep`].
struct Data<'a> {
    x: &'a [f64],
    y: &'a [f64],
    w: Vec<f64>,
}

fn validate<'a>(
    x: &'a [f64],
    y: &'a [f64],
    w: Option<&[f64]>,
    k: usize,
    s: f64,
) -> Result<Data<'a>, SplineError> {
    if !(1..=MAX_DEGREE).contains(&k) {
        return Err(SplineError::BadDegree(k));
    }
    let m = x.len();
    let wl = w.map_or(m, |w| w.len());
    if y.len() != m || wl != m {
        return Err(SplineError::LengthMismatch {
            x: m,
            y: y.len(),
            w: wl,
        });
    }
    if m <= k {
        return Err(SplineError::TooFewPoints { m, k });
    }
    if !(s.is_finite() && s >= 0.0) {
        return Err(SplineError::BadSmoothing(s));
    }
    for (i, (xi, yi)) in x.iter().zip(y).enumerate() {
        if !xi.is_finite() || !yi.is_finite() {
            return Err(SplineError::NonFinite(i));
        }
    }
    if let Some(i) = x.windows(2).position(|p| p[1] <= p[0]) {
        return Err(SplineError::NotIncreasing(i + 1));
    }
    let w = match w {
        Some(w) => {
            if let Some(i) = w.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(SplineError::BadWeight(i));
            }
            w.to_vec()
        }
        None => vec![1.0; m],
    };
    Ok(Data { x, y, w })
}

/// Smoothing spline of degree `k` through `(x, y)` with weights `w` (default 1) and smoothing
/// factor `s`, like `scipy.interpolate.splrep(x, y, w, k=k, s=s)` (with `xb = x[0]`,
/// `xe = x[-1]`).
///
/// * `s = 0`: the interpolating spline.
/// * `s >= fp0` (e.g. huge): the weighted least-squares polynomial of degree `k`.
/// * otherwise the smoothest spline with `sum (w (y - g(x)))^2 ≈ s`. With `w = 1/σ` scipy's
///   advice is `s` in `m ± sqrt(2m)`; with unit weights `s ≈ m σ²`.
///
/// `x` must be strictly increasing and finite, `y` finite, `w > 0`, `m > k`, `1 <= k <= 5`.
/// The status is [`FitStatus::Interpolating`] for `s = 0`, [`FitStatus::Polynomial`] where
/// the fit has no interior knot and `fp < s (1 - 0.001)`, else [`FitStatus::Smoothing`].
pub fn splrep(
    x: &[f64],
    y: &[f64],
    w: Option<&[f64]>,
    k: usize,
    s: f64,
) -> Result<SplineFit, SplineError> {
    let d = validate(x, y, w, k, s)?;
    if k == 1 && (s == 0.0 || x.len() == 2) {
        return Ok(linear_interpolant(&d, s));
    }
    let (t, c) = match k {
        1 => fit::<1>(&d, s),
        2 => fit::<2>(&d, s),
        3 => fit::<3>(&d, s),
        4 => fit::<4>(&d, s),
        _ => fit::<5>(&d, s),
    }
    .map_err(|msg| SplineError::Fit {
        k,
        m: x.len(),
        s,
        msg,
    })?;
    let spline = Spline::from_parts(t, c, k)?;
    let fp =
        d.x.iter()
            .zip(d.y)
            .zip(&d.w)
            .map(|((&xi, &yi), &wi)| (wi * (yi - spline.eval(xi))).powi(2))
            .sum::<f64>();
    let status = if s == 0.0 {
        FitStatus::Interpolating
    } else if spline.t.len() == 2 * (k + 1) && s - fp > TOL * s {
        FitStatus::Polynomial
    } else {
        FitStatus::Smoothing
    };
    Ok(SplineFit { spline, fp, status })
}

/// The piecewise-linear interpolant (knots at the data points, end knots doubled): `splrep`'s
/// answer for `k = 1` with `s = 0`, and for `k = 1` with `m = 2` (the least-squares line through
/// two points), both of which splinefit refuses: it sizes its knot array `m k + 1 = m + 1`, one
/// short of the `m + 2` knots these need. Every data point meets one B-spline, of value `h ≈ 1`,
/// so FITPACK's Givens rotations reduce to `c_i = (y_i w_i) / (h_i w_i)`, computed so here.
fn linear_interpolant(d: &Data, s: f64) -> SplineFit {
    let m = d.x.len();
    let mut t = Vec::with_capacity(m + 2);
    t.push(d.x[0]);
    t.extend_from_slice(d.x);
    t.push(d.x[m - 1]);
    let c = (0..m)
        .map(|i| {
            // Point i lies in knot interval l = i + 1 (the last one at the right end of l = m - 1);
            // basis entry j belongs to coefficient l - 1 + j.
            let l = (i + 1).min(m - 1);
            let h = bspline_basis(&t, 1, d.x[i], l)[i + 1 - l];
            d.y[i] * d.w[i] / (h * d.w[i])
        })
        .collect();
    let status = if s == 0.0 {
        FitStatus::Interpolating
    } else {
        FitStatus::Polynomial
    };
    SplineFit {
        spline: Spline { t, c, k: 1 },
        fp: 0.0,
        status,
    }
}

/// splinefit's fit of degree `K`: knots and coefficients, or its error message.
fn fit<const K: usize>(d: &Data, s: f64) -> Result<(Vec<f64>, Vec<f64>), String> {
    let mut fit = SplineCurveFit::<K>::new(d.x.to_vec(), d.y.to_vec());
    fit = fit.set_weights(d.w.clone()).map_err(|e| e.to_string())?;
    let curve = if s == 0.0 {
        fit.interpolating_spline()
    } else {
        fit.smoothing_spline((s / d.x.len() as f64).sqrt())
    }
    .map_err(|e| e.to_string())?;
    Ok((curve.t, curve.c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_input() {
        let x = [0.0, 1.0, 2.0, 3.0, 4.0];
        let y = [0.0, 1.0, 0.0, 1.0, 0.0];
        assert_eq!(splrep(&x, &y, None, 0, 0.0), Err(SplineError::BadDegree(0)));
        assert_eq!(splrep(&x, &y, None, 6, 0.0), Err(SplineError::BadDegree(6)));
        assert!(matches!(
            splrep(&x[..3], &y[..3], None, 3, 0.0),
            Err(SplineError::TooFewPoints { .. })
        ));
        assert!(matches!(
            splrep(&x, &y[..4], None, 3, 0.0),
            Err(SplineError::LengthMismatch { .. })
        ));
        let xd = [0.0, 1.0, 1.0, 3.0, 4.0];
        assert_eq!(
            splrep(&xd, &y, None, 3, 0.0),
            Err(SplineError::NotIncreasing(2))
        );
        let yn = [0.0, f64::NAN, 0.0, 1.0, 0.0];
        assert_eq!(
            splrep(&x, &yn, None, 3, 0.0),
            Err(SplineError::NonFinite(1))
        );
        let w = [1.0, 1.0, 0.0, 1.0, 1.0];
        assert_eq!(
            splrep(&x, &y, Some(&w), 3, 0.0),
            Err(SplineError::BadWeight(2))
        );
        assert!(matches!(
            splrep(&x, &y, None, 3, -1.0),
            Err(SplineError::BadSmoothing(_))
        ));
        assert!(Spline::from_parts(vec![0.0; 3], vec![1.0], 3).is_err());
    }

    #[test]
    fn degree_one_interpolates_and_two_points_give_their_line() {
        let x = [0.0, 0.3, 0.5, 1.1, 1.7];
        let y = [2.0, -1.0, 0.25, 4.0, 3.5];
        let w = [1.0, 0.5, 2.0, 0.7, 1.3];
        let fit = splrep(&x, &y, Some(&w), 1, 0.0).unwrap();
        assert_eq!(fit.status, FitStatus::Interpolating);
        assert_eq!(fit.spline.knots(), &[0.0, 0.0, 0.3, 0.5, 1.1, 1.7, 1.7][..]);
        for (xi, yi) in x.iter().zip(&y) {
            assert!((fit.spline.eval(*xi) - yi).abs() < 1e-15);
        }
        assert!((fit.spline.eval(0.8) - 0.5 * (0.25 + 4.0)).abs() < 1e-14);
        // Two points, any s > 0: the line through them, extrapolated beyond.
        let two = splrep(&x[..2], &y[..2], Some(&w[..2]), 1, 0.5).unwrap();
        assert_eq!(two.status, FitStatus::Polynomial);
        assert_eq!(two.fp, 0.0);
        assert!((two.spline.eval(0.6) - (2.0 - 3.0 * 2.0)).abs() < 1e-14);
    }

    #[test]
    fn large_s_reproduces_a_cubic_and_interpolation_is_exact() {
        let x: Vec<f64> = (0..20).map(|i| i as f64 * 0.37).collect();
        let cubic = |v: f64| 1.0 - 2.0 * v + 0.5 * v * v - 0.1 * v * v * v;
        let y: Vec<f64> = x.iter().map(|&v| cubic(v)).collect();
        let fit = splrep(&x, &y, None, 3, 1e6).unwrap();
        assert_eq!(fit.status, FitStatus::Polynomial);
        assert_eq!(fit.spline.knots().len(), 8);
        for v in [0.1, 3.3, 7.0, 8.0] {
            assert!((fit.spline.eval(v) - cubic(v)).abs() < 1e-9);
        }
        let ys: Vec<f64> = x.iter().map(|v| (v * 1.3).sin()).collect();
        let interp = splrep(&x, &ys, None, 3, 0.0).unwrap();
        assert_eq!(interp.status, FitStatus::Interpolating);
        for (xi, yi) in x.iter().zip(&ys) {
            assert!((interp.spline.eval(*xi) - yi).abs() < 1e-12);
        }
    }

    #[test]
    fn derivative_matches_finite_differences() {
        let x: Vec<f64> = (0..30).map(|i| i as f64 * 0.2).collect();
        let y: Vec<f64> = x.iter().map(|v| v.sin() * 3.0).collect();
        let sp = splrep(&x, &y, None, 3, 0.01).unwrap().spline;
        let d = sp.derivative();
        assert_eq!(d.degree(), 2);
        for v in [0.3, 1.7, 4.1, 5.5] {
            let h = 1e-6;
            let fd = (sp.eval(v + h) - sp.eval(v - h)) / (2.0 * h);
            assert!((d.eval(v) - fd).abs() < 1e-6, "{} vs {fd}", d.eval(v));
        }
    }
}
