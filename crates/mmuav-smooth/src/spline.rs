//! Smoothing B-splines with `scipy.interpolate.splrep` / `splev` parity.
//!
//! This is a hand-written implementation of the smoothing-spline algorithm of P. Dierckx
//! ("Curve and Surface Fitting with Splines", 1993, ch. 5; FITPACK's `curfit`), which is what
//! `scipy.interpolate.splrep(x, y, w, k, s)` runs. No FITPACK code was copied; the steps below
//! follow the published algorithm.
//!
//! # Why not the `splinefit` crate
//! `splinefit` 0.4.1 (a pure-Rust translation of FITPACK) fits all 24 fixtures of
//! `tests/splrep_parity.rs` like scipy (same knots, coefficients within 1.2e-14 and values inside
//! the data within 2.8e-15 of the largest value, `fp` to 1e-6), but it fails where this module
//! may not (all asserted in `tests/splinefit_parity.rs`, which fails when a release changes it):
//! * its `evaluate` clamps to the data range, so every fixture's points 5 % beyond the data are
//!   off (by 1.1e-2 to 1.0 of the largest value); `splev` extrapolates;
//! * `k = 1`: it sizes its knot array `m k + 1 = m + 1`, one short of an interpolating fit's
//!   `m + 2`: it refuses `s = 0` and `m = 2` (the pipeline fits `k = 1` on two-node grids), and
//!   where a smoothing fit needs `m + 2` knots it fails or stops at `m + 1` (not scipy's knots);
//! * where FITPACK ends with `ier = 2` or `3` (scipy warns and returns the last iterate) it
//!   returns no spline, and it reports neither `fp` nor `ier`;
//! * on a noisy 10 Hz track (`tests/fixtures/splinefit_hang.json`: 106 nodes, 1 m noise, the
//!   full method's `s = 0.0025 sum w²`) it does not return (spinning in its knot placement,
//!   measured > 60 s; this module takes 1.4 ms). On 1 500 synthetic 10 Hz tracks, each fitted
//!   with the three methods' settings, it hung once and failed 5 times (of 4 500 fits), all
//!   with 1 m noise; with 2 to 30 cm noise it returned a fit wherever this module did.
//!
//! # The algorithm
//! Given data `(x_i, y_i, w_i)`, `i = 1..m`, degree `k` and smoothing factor `s >= 0`, find the
//! spline `g` with knots `t` that minimises the roughness (the sum of squared jumps of the
//! `k`-th derivative at the interior knots) subject to
//! `fp = sum_i (w_i (y_i - g(x_i)))^2 <= s`:
//!
//! 1. `s = 0`: interpolation. Interior knots are the data points (odd `k`: `x[k/2+1 ..]`,
//!    the not-a-knot choice; even `k`: midpoints), `m + k + 1` knots in all.
//! 2. `s > 0`: start with no interior knots (the least-squares polynomial of degree `k`, whose
//!    residual is `fp0`). If `fp0 <= s` that polynomial is the answer. Otherwise repeatedly fit
//!    the least-squares spline on the current knots (banded QR by Givens rotations), split the
//!    residual into per-knot-interval sums (a data point sitting on a knot contributes half to
//!    each side) and add knots at the data point in the middle of the interval with the largest
//!    residual sum. The number of knots added per round grows geometrically, guided by how much
//!    the last round reduced `fp`, until `fp <= s` (or the spline interpolates).
//! 3. With the knots fixed, solve for the smoothing parameter `p` of the penalised problem
//!    `min  sum (w (y - g))^2 / ... + (1/p) * sum jumps^2`, so that `f(p) = fp(p) = s` within
//!    `0.001 s`: the jump rows (scaled as in Dierckx, by `(nrint / (xe - xb))^k`) are rotated into
//!    the triangular least-squares system with weight `1/p`; `p` is updated by
//!    rational interpolation `f(p) ~ (u p + v) / (p + w)` through three bracketing iterates,
//!    starting from `p = (n - k - 1) / trace(R)`.
//!
//! The bookkeeping (starting `p`, number of knots per round, tie-breaking, tolerances) follows the
//! book closely, so the knots and coefficients agree with scipy's to rounding (see the parity test
//! `tests/splrep_parity.rs` and its fixture generator `tests/fixtures/gen_splrep.py`).
//!
//! Evaluation ([`Spline::eval`]) is de Boor's recursion on the `k + 1` non-zero B-splines, with
//! scipy's default `ext = 0`: outside `[t_k, t_{n-k-1}]` the end polynomial pieces are
//! extrapolated.

use thiserror::Error;

/// Largest supported degree (FITPACK's limit).
pub const MAX_DEGREE: usize = 5;
const K1MAX: usize = MAX_DEGREE + 1;
const K2MAX: usize = MAX_DEGREE + 2;

/// Relative tolerance of `|fp - s|` in the smoothing-parameter iteration (FITPACK's `tol`).
const TOL: f64 = 1e-3;
/// Maximum number of smoothing-parameter iterations (FITPACK's `maxit`).
const MAXIT: usize = 20;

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
}

/// How the fit ended (FITPACK's `ier`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum FitStatus {
    /// `ier = 0`: a smoothing spline with `|fp - s| <= 0.001 s`.
    Smoothing,
    /// `ier = -1`: the interpolating spline (`fp = 0`).
    Interpolating,
    /// `ier = -2`: the least-squares polynomial of degree `k` (`s >= fp0`).
    Polynomial,
    /// `ier = 2`: the `p` iteration left its theoretical path; the last iterate is returned.
    Irregular,
    /// `ier = 3`: 20 `p` iterations without reaching the tolerance; the last iterate is returned.
    MaxIterations,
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

/// Givens rotation that annihilates `piv` against the diagonal `ww` (updated in place).
/// Returns `(cos, sin)`.
fn givens(piv: f64, ww: &mut f64) -> (f64, f64) {
    let store = piv.abs();
    let dd = if store >= *ww {
        if store == 0.0 {
            return (1.0, 0.0);
        }
        store * (1.0 + (*ww / piv).powi(2)).sqrt()
    } else {
        *ww * (1.0 + (piv / *ww).powi(2)).sqrt()
    };
    let cos = *ww / dd;
    let sin = piv / dd;
    *ww = dd;
    (cos, sin)
}

/// Applies a Givens rotation to the pair `(a, b)`: `b <- c b + s a`, `a <- c a - s b`.
fn rotate(cos: f64, sin: f64, a: &mut f64, b: &mut f64) {
    let s1 = *a;
    let s2 = *b;
    *b = cos * s2 + sin * s1;
    *a = cos * s1 - sin * s2;
}

/// Back substitution for the upper-triangular band system `R c = z`, `R` stored by rows with
/// bandwidth `kb` (`r[i][j]` is element `(i, i + j)`).
fn back_substitute<const W: usize>(r: &[[f64; W]], z: &[f64], kb: usize) -> Vec<f64> {
    let n = z.len();
    let mut c = vec![0.0; n];
    for i in (0..n).rev() {
        let mut store = z[i];
        for l in 1..kb {
            if i + l < n {
                store -= c[i + l] * r[i][l];
            }
        }
        c[i] = if r[i][0] != 0.0 { store / r[i][0] } else { 0.0 };
    }
    c
}

/// Validated input of [`splrep`].
struct Data<'a> {
    x: &'a [f64],
    y: &'a [f64],
    w: Vec<f64>,
}

/// The triangularised least-squares system for one knot set.
struct LsqSystem {
    /// `R` rows, bandwidth `k + 1`.
    a: Vec<[f64; K1MAX]>,
    /// `Q^T (w y)`.
    z: Vec<f64>,
    /// Unweighted B-spline values at every data point.
    q: Vec<[f64; K1MAX]>,
    c: Vec<f64>,
    fp: f64,
}

/// Least-squares spline on the knots `t` (boundary knots already set).
fn least_squares(d: &Data, t: &[f64], k: usize) -> LsqSystem {
    let k1 = k + 1;
    let n = t.len();
    let nk1 = n - k1;
    let mut a = vec![[0.0; K1MAX]; nk1];
    let mut z = vec![0.0; nk1];
    let mut q = Vec::with_capacity(d.x.len());
    let mut fp = 0.0;
    let mut l = k;
    for ((&xi, &yraw), &wi) in d.x.iter().zip(d.y).zip(&d.w) {
        let mut yi = yraw * wi;
        while !(xi < t[l + 1] || l == nk1 - 1) {
            l += 1;
        }
        let mut h = bspline_basis(t, k, xi, l);
        q.push(h);
        for hv in h.iter_mut().take(k1) {
            *hv *= wi;
        }
        for i in 0..k1 {
            let j = l - k + i;
            let piv = h[i];
            if piv == 0.0 {
                continue;
            }
            let (cos, sin) = givens(piv, &mut a[j][0]);
            rotate(cos, sin, &mut yi, &mut z[j]);
            if i == k {
                break;
            }
            for i1 in i + 1..k1 {
                let (hl, al) = (&mut h[i1], &mut a[j][i1 - i]);
                rotate(cos, sin, hl, al);
            }
        }
        fp += yi * yi;
    }
    let c = back_substitute(&a, &z, k1);
    LsqSystem { a, z, q, c, fp }
}

/// Spline value at data point `it` from the stored basis values, given the interval tracker.
/// Calls must come in data order; `l` is the index of the next interior knot.
fn value_at(
    d: &Data,
    t: &[f64],
    c: &[f64],
    q: &[f64; K1MAX],
    k: usize,
    it: usize,
    l: &mut usize,
) -> (f64, bool) {
    let k1 = k + 1;
    let nk1 = c.len();
    let mut new = false;
    if !(d.x[it] < t[*l] || *l >= nk1) {
        new = true;
        *l += 1;
    }
    let start = *l - k1;
    let mut term = 0.0;
    for j in 0..k1 {
        term += c[start + j] * q[j];
    }
    (term, new)
}

/// Weighted residual sum of squares of coefficients `c` on knots `t`.
fn residual(d: &Data, t: &[f64], c: &[f64], q: &[[f64; K1MAX]], k: usize) -> f64 {
    let mut l = k + 1;
    let mut fp = 0.0;
    for (it, qi) in q.iter().enumerate() {
        let (v, _) = value_at(d, t, c, qi, k, it, &mut l);
        fp += (d.w[it] * (v - d.y[it])).powi(2);
    }
    fp
}

/// Sets the interior knots for interpolation (`n = m + k + 1`).
fn interpolation_knots(x: &[f64], k: usize) -> Vec<f64> {
    let m = x.len();
    let k1 = k + 1;
    let n = m + k1;
    let mut t = vec![0.0; n];
    let k3 = k / 2;
    for l in 0..m - k1 {
        t[k1 + l] = if k % 2 == 1 {
            x[k3 + 1 + l]
        } else {
            0.5 * (x[k3 + 1 + l] + x[k3 + l])
        };
    }
    t
}

fn set_boundary(t: &mut [f64], k: usize, xb: f64, xe: f64) {
    let n = t.len();
    for j in 0..=k {
        t[j] = xb;
        t[n - 1 - j] = xe;
    }
}

/// Adds one knot in the interval with the largest residual share that still holds data points.
/// Returns false when no interval can take a knot.
fn add_knot(
    x: &[f64],
    t: &mut Vec<f64>,
    k: usize,
    fpint: &mut Vec<f64>,
    nrdata: &mut Vec<usize>,
) -> bool {
    let mut fpmax = 0.0;
    let mut best: Option<(usize, usize, usize)> = None; // (interval, points, first data index)
    let mut jbegin = 0usize;
    for (j, (&fj, &pts)) in fpint.iter().zip(nrdata.iter()).enumerate() {
        if !(fpmax >= fj || pts == 0) {
            fpmax = fj;
            best = Some((j, pts, jbegin));
        }
        jbegin += pts + 1;
    }
    let Some((number, maxpt, maxbeg)) = best else {
        return false;
    };
    let ihalf = maxpt / 2 + 1;
    let nrx = maxbeg + ihalf;
    let Some(&xnew) = x.get(nrx) else {
        return false;
    };
    let am = maxpt as f64;
    let left = ihalf - 1;
    let right = maxpt - ihalf;
    nrdata[number] = left;
    nrdata.insert(number + 1, right);
    fpint[number] = fpmax * left as f64 / am;
    fpint.insert(number + 1, fpmax * right as f64 / am);
    t.insert(number + k + 1, xnew);
    true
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
pub fn splrep(
    x: &[f64],
    y: &[f64],
    w: Option<&[f64]>,
    k: usize,
    s: f64,
) -> Result<SplineFit, SplineError> {
    let d = validate(x, y, w, k, s)?;
    let m = x.len();
    let k1 = k + 1;
    let nmin = 2 * k1;
    let nmax = m + k1;
    let xb = x[0];
    let xe = x[m - 1];
    let acc = TOL * s;

    // Part 1: the knots.
    let mut t: Vec<f64>;
    let mut fpint: Vec<f64> = vec![0.0];
    let mut nrdata: Vec<usize> = vec![m.saturating_sub(2)];
    if s == 0.0 {
        t = interpolation_knots(x, k);
    } else {
        t = vec![0.0; nmin];
    }
    let mut fp0 = 0.0;
    let mut fpold = 0.0;
    let mut nplus: usize = 0;
    let mut sys;
    let mut iter = 0usize;
    loop {
        iter += 1;
        let n = t.len();
        let poly = n == nmin;
        set_boundary(&mut t, k, xb, xe);
        sys = least_squares(&d, &t, k);
        let fp = sys.fp;
        if poly {
            fp0 = fp;
        }
        let fpms = fp - s;
        if fpms.abs() < acc {
            return Ok(finish(t, sys.c, k, fp, FitStatus::Smoothing));
        }
        if fpms < 0.0 {
            if poly {
                return Ok(finish(t, sys.c, k, fp, FitStatus::Polynomial));
            }
            break;
        }
        if n == nmax {
            // fp > s although the spline interpolates (s = 0, or rounding): FITPACK's ier = -1.
            return Ok(finish(t, sys.c, k, fp, FitStatus::Interpolating));
        }
        // How many knots to add this round.
        if poly {
            nplus = 1;
        } else {
            let mut npl1 = nplus as f64 * 2.0;
            let rn = nplus as f64;
            if fpold - fp > acc {
                npl1 = (rn * fpms / (fpold - fp)).trunc();
            }
            let npl1 = if npl1 >= 0.0 {
                npl1.min(1e15) as usize
            } else {
                0
            };
            nplus = (nplus * 2).min(npl1.max(nplus / 2).max(1));
        }
        fpold = fp;
        // Residual share of every knot interval (n - 2k - 1 of them).
        fpint.clear();
        let mut fpart = 0.0;
        let mut l = k1;
        for (it, qi) in sys.q.iter().enumerate() {
            let (v, new) = value_at(&d, &t, &sys.c, qi, k, it, &mut l);
            let term = (d.w[it] * (v - d.y[it])).powi(2);
            fpart += term;
            if new {
                let store = 0.5 * term;
                fpint.push(fpart - store);
                fpart = store;
            }
        }
        fpint.push(fpart);
        let mut to_interp = false;
        for _ in 0..nplus {
            if !add_knot(x, &mut t, k, &mut fpint, &mut nrdata) || t.len() >= nmax {
                to_interp = true;
                break;
            }
        }
        if to_interp {
            t = interpolation_knots(x, k);
        }
        if iter > m + 1 {
            break;
        }
    }

    // Part 2: the smoothing parameter p with fp(p) = s.
    let n = t.len();
    let nk1 = n - k1;
    let n8 = n - nmin;
    let b = discontinuity_jumps(&t, k);
    let fpms0 = sys.fp - s;
    let mut p1 = 0.0;
    let mut f1 = fp0 - s;
    let mut p3 = -1.0;
    let mut f3 = fpms0;
    let trace: f64 = sys.a.iter().map(|r| r[0]).sum();
    let mut p = nk1 as f64 / trace;
    let (mut ich1, mut ich3) = (false, false);
    let k2 = k + 2;
    let mut c = sys.c.clone();
    let mut fp = sys.fp;
    for iter in 1..=MAXIT {
        let pinv = 1.0 / p;
        let mut g: Vec<[f64; K2MAX]> = sys
            .a
            .iter()
            .map(|r| {
                let mut row = [0.0; K2MAX];
                row[..k1].copy_from_slice(&r[..k1]);
                row
            })
            .collect();
        let mut rhs = sys.z.clone();
        for (it, brow) in b.iter().enumerate() {
            let mut h = [0.0; K2MAX];
            for i in 0..k2 {
                h[i] = brow[i] * pinv;
            }
            let mut yi = 0.0;
            for j in it..nk1 {
                let piv = h[0];
                let (cos, sin) = givens(piv, &mut g[j][0]);
                rotate(cos, sin, &mut yi, &mut rhs[j]);
                if j == nk1 - 1 {
                    break;
                }
                let i2 = if j + 1 > n8 { nk1 - j - 1 } else { k1 };
                for i in 0..i2 {
                    let (hl, gl) = (&mut h[i + 1], &mut g[j][i + 1]);
                    rotate(cos, sin, hl, gl);
                    h[i] = h[i + 1];
                }
                h[i2] = 0.0;
            }
        }
        c = back_substitute(&g, &rhs, k2);
        fp = residual(&d, &t, &c, &sys.q, k);
        let fpms = fp - s;
        if fpms.abs() < acc {
            return Ok(finish(t, c, k, fp, FitStatus::Smoothing));
        }
        if iter == MAXIT {
            return Ok(finish(t, c, k, fp, FitStatus::MaxIterations));
        }
        let p2 = p;
        let f2 = fpms;
        if !ich3 {
            if f2 - f3 <= acc {
                // p too large.
                p3 = p2;
                f3 = f2;
                p *= 0.04;
                if p <= p1 {
                    p = p1 * 0.9 + p2 * 0.1;
                }
                continue;
            }
            if f2 < 0.0 {
                ich3 = true;
            }
        }
        if !ich1 {
            if f1 - f2 <= acc {
                // p too small.
                p1 = p2;
                f1 = f2;
                p /= 0.04;
                if p3 < 0.0 {
                    continue;
                }
                if p >= p3 {
                    p = p2 * 0.1 + p3 * 0.9;
                }
                continue;
            }
            if f2 > 0.0 {
                ich1 = true;
            }
        }
        if f2 >= f1 || f2 <= f3 {
            return Ok(finish(t, c, k, fp, FitStatus::Irregular));
        }
        p = rational_root(&mut p1, &mut f1, p2, f2, &mut p3, &mut f3);
    }
    Ok(finish(t, c, k, fp, FitStatus::MaxIterations))
}

fn finish(t: Vec<f64>, c: Vec<f64>, k: usize, fp: f64, status: FitStatus) -> SplineFit {
    SplineFit {
        spline: Spline { t, c, k },
        fp,
        status,
    }
}

/// Zero of the rational function `r(p) = (u p + v) / (p + w)` through `(p1, f1)`, `(p2, f2)`,
/// `(p3, f3)` (`p3 < 0` meaning `p3 = infinity`); then narrows the bracket so that `f1 > 0 > f3`.
fn rational_root(p1: &mut f64, f1: &mut f64, p2: f64, f2: f64, p3: &mut f64, f3: &mut f64) -> f64 {
    let p = if *p3 > 0.0 {
        let h1 = *f1 * (f2 - *f3);
        let h2 = f2 * (*f3 - *f1);
        let h3 = *f3 * (*f1 - f2);
        -(*p1 * p2 * h3 + p2 * *p3 * h1 + *p3 * *p1 * h2) / (*p1 * h1 + p2 * h2 + *p3 * h3)
    } else {
        (*p1 * (*f1 - *f3) * f2 - p2 * (f2 - *f3) * *f1) / ((*f1 - f2) * *f3)
    };
    if f2 < 0.0 {
        *p3 = p2;
        *f3 = f2;
    } else {
        *p1 = p2;
        *f1 = f2;
    }
    p
}

/// Jumps of the `k`-th derivative of the B-splines at every interior knot, one row of `k + 2`
/// per knot (row `r` belongs to knot `t[k + 1 + r]` and coefficients `r ..= r + k + 1`), scaled
/// by `(nrint / (xe - xb))^k` so the penalty is independent of the x units.
fn discontinuity_jumps(t: &[f64], k: usize) -> Vec<[f64; K2MAX]> {
    let k1 = k + 1;
    let k2 = k + 2;
    let n = t.len();
    let nk1 = n - k1;
    let nrint = nk1 - k;
    let fac = nrint as f64 / (t[nk1] - t[k]);
    let mut b = Vec::with_capacity(nk1.saturating_sub(k1));
    for lt in k1..nk1 {
        let mut h = [0.0; 2 * K1MAX];
        for j in 0..k1 {
            h[j] = t[lt] - t[lt - k1 + j];
            h[k1 + j] = t[lt] - t[lt + 1 + j];
        }
        let mut row = [0.0; K2MAX];
        for (j, rj) in row.iter_mut().enumerate().take(k2) {
            let mut prod = h[j];
            for i in 1..=k {
                prod *= h[j + i] * fac;
            }
            let lp = lt - k1 + j;
            *rj = (t[lp + k1] - t[lp]) / prod;
        }
        b.push(row);
    }
    b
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
