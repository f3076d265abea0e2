//! Third-order autoregressive (AR(3)) completion of a regularly sampled series.
//!
//! The model is `x_t = c + a1 x_{t-1} + a2 x_{t-2} + a3 x_{t-3}`, fitted by least squares
//! (minimum-norm SVD solution, so a rank-deficient design such as an exactly linear track is
//! fine) on every window of four consecutive *available* samples of a series on a regular grid.
//! A second model is fitted on the time-reversed series for backward prediction.
//!
//! [`complete`] fills every missing sample:
//! * interior gaps: the forward prediction from the left and the backward prediction from the
//!   right are blended with weights falling linearly across the gap, so the completion is
//!   continuous at both gap ends. Where a side has no model (too little data, or unstable) the
//!   linear interpolation between the gap ends takes its place;
//! * leading/trailing missing samples: the backward/forward AR forecast.
//!
//! Stability guard: the characteristic roots of `z^3 - a1 z^2 - a2 z - a3` must lie inside the
//! unit circle up to [`ArConfig::max_root_modulus`] (a position track has a root at ~1, so the
//! default allows a small excess). An unstable or unfittable model is not used: interior gaps
//! fall back to linear interpolation, ends to a damped linear extrapolation
//! (see [`damped_linear`]).

use nalgebra::{DMatrix, DVector};
use thiserror::Error;

/// Why a series could not be completed.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum ArError {
    #[error("the series has no available sample")]
    Empty,
    #[error("too few complete 4-sample windows to fit AR(3): {got} < {need}")]
    TooFewWindows { got: usize, need: usize },
    #[error("non-finite sample at index {0}")]
    NonFinite(usize),
}

/// Settings of the AR(3) completion.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct ArConfig {
    /// Minimum number of complete 4-sample windows to fit a model.
    pub min_windows: usize,
    /// The stability guard: the largest characteristic-root modulus that is accepted.
    pub max_root_modulus: f64,
    /// Fit the intercept `c` (recommended for positions far from the origin).
    pub intercept: bool,
    /// Per-step velocity decay of the damped linear fallback extrapolation (0..=1).
    pub fallback_damping: f64,
}

impl Default for ArConfig {
    fn default() -> Self {
        Self {
            min_windows: 6,
            max_root_modulus: 1.01,
            intercept: true,
            fallback_damping: 0.9,
        }
    }
}

/// A fitted AR(3) model `x_t = intercept + coeffs[0] x_{t-1} + coeffs[1] x_{t-2} + coeffs[2] x_{t-3}`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Ar3 {
    pub coeffs: [f64; 3],
    pub intercept: f64,
}

impl Ar3 {
    /// Least-squares fit on all windows of four consecutive available samples of `series`
    /// (`None` = missing). Errors on non-finite samples or fewer than `min_windows` windows.
    pub fn fit(
        series: &[Option<f64>],
        intercept: bool,
        min_windows: usize,
    ) -> Result<Self, ArError> {
        if let Some(i) = series
            .iter()
            .position(|v| v.is_some_and(|x| !x.is_finite()))
        {
            return Err(ArError::NonFinite(i));
        }
        let windows: Vec<[f64; 4]> = series
            .windows(4)
            .filter_map(|w| match (w[0], w[1], w[2], w[3]) {
                (Some(a), Some(b), Some(c), Some(d)) => Some([a, b, c, d]),
                _ => None,
            })
            .collect();
        let need = min_windows.max(1);
        if windows.len() < need {
            return Err(ArError::TooFewWindows {
                got: windows.len(),
                need,
            });
        }
        // Centre for conditioning.
        let known: Vec<f64> = series.iter().flatten().copied().collect();
        let mean = if intercept {
            known.iter().sum::<f64>() / known.len() as f64
        } else {
            0.0
        };
        let ncol = if intercept { 4 } else { 3 };
        let rows = windows.len();
        let mut design = DMatrix::<f64>::zeros(rows, ncol);
        let mut rhs = DVector::<f64>::zeros(rows);
        for (r, w) in windows.iter().enumerate() {
            design[(r, 0)] = w[2] - mean;
            design[(r, 1)] = w[1] - mean;
            design[(r, 2)] = w[0] - mean;
            if intercept {
                design[(r, 3)] = 1.0;
            }
            rhs[r] = w[3] - mean;
        }
        let sol = least_squares(&design, &rhs).unwrap_or_else(|| DVector::zeros(ncol));
        let coeffs = [sol[0], sol[1], sol[2]];
        let c0 = if intercept { sol[3] } else { 0.0 };
        let intercept_v = c0 + mean * (1.0 - coeffs.iter().sum::<f64>());
        Ok(Self {
            coeffs,
            intercept: intercept_v,
        })
    }

    /// Fits the backward model (on the time-reversed series).
    pub fn fit_backward(
        series: &[Option<f64>],
        intercept: bool,
        min_windows: usize,
    ) -> Result<Self, ArError> {
        let rev: Vec<Option<f64>> = series.iter().rev().copied().collect();
        Self::fit(&rev, intercept, min_windows)
    }

    /// The characteristic roots' largest modulus: the spectral radius of
    /// `z^3 - a1 z^2 - a2 z - a3`. Computed with bounded work (bisection for a real root, then
    /// the deflated quadratic), so it never hangs; non-finite coefficients give infinity.
    pub fn max_root_modulus(&self) -> f64 {
        let [a1, a2, a3] = self.coeffs;
        if !(a1.is_finite() && a2.is_finite() && a3.is_finite()) {
            return f64::INFINITY;
        }
        let p = |z: f64| ((z - a1) * z - a2) * z - a3;
        // Cauchy bound: every root has |z| <= 1 + max |a_i|; p(-R) < 0 < p(R).
        let bound = 1.0 + a1.abs().max(a2.abs()).max(a3.abs());
        let (mut lo, mut hi) = (-bound, bound);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if p(mid) > 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let r = 0.5 * (lo + hi);
        // p(z) = (z - r)(z^2 + b z + c).
        let b = r - a1;
        let c = r * b - a2;
        let disc = b * b - 4.0 * c;
        let quad = if disc >= 0.0 {
            let sq = disc.sqrt();
            (0.5 * (-b + sq)).abs().max((0.5 * (-b - sq)).abs())
        } else {
            c.max(0.0).sqrt()
        };
        r.abs().max(quad)
    }

    /// The stability guard: all characteristic roots within `max_modulus` (and finite).
    pub fn is_stable(&self, max_modulus: f64) -> bool {
        let r = self.max_root_modulus();
        r.is_finite() && r <= max_modulus && self.intercept.is_finite()
    }

    /// One-step prediction from the three previous values, oldest first: `[x_{t-3}, x_{t-2}, x_{t-1}]`.
    pub fn predict(&self, prev: [f64; 3]) -> f64 {
        self.intercept
            + self.coeffs[0] * prev[2]
            + self.coeffs[1] * prev[1]
            + self.coeffs[2] * prev[0]
    }

    /// `steps` iterated predictions continuing `history` (oldest first; its last three values
    /// are used). Fewer than three history values give an empty forecast.
    pub fn forecast(&self, history: &[f64], steps: usize) -> Vec<f64> {
        let n = history.len();
        if n < 3 {
            return Vec::new();
        }
        let mut prev = [history[n - 3], history[n - 2], history[n - 1]];
        let mut out = Vec::with_capacity(steps);
        for _ in 0..steps {
            let next = self.predict(prev);
            out.push(next);
            prev = [prev[1], prev[2], next];
        }
        out
    }
}

/// Minimum-norm least-squares solution of `A x = b` (columns scaled to unit norm, singular
/// values below `1e-10` of the largest dropped), by an SVD with a bounded iteration count so it
/// cannot hang. `None` when the SVD does not converge.
fn least_squares(a: &DMatrix<f64>, b: &DVector<f64>) -> Option<DVector<f64>> {
    // Column scaling for conditioning.
    let scale: Vec<f64> = a
        .column_iter()
        .map(|c| {
            let n = c.norm();
            if n > 0.0 {
                1.0 / n
            } else {
                1.0
            }
        })
        .collect();
    let mut a_s = a.clone();
    for (j, s) in scale.iter().enumerate() {
        a_s.column_mut(j).scale_mut(*s);
    }
    let svd = a_s.try_svd(true, true, 1e-15, 1000)?;
    let smax = svd.singular_values.iter().fold(0.0f64, |m, v| m.max(*v));
    let eps = (smax * 1e-10).max(f64::MIN_POSITIVE);
    let mut x = svd.solve(b, eps).ok()?;
    for (j, s) in scale.iter().enumerate() {
        x[j] *= s;
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Damped linear extrapolation continuing `history` (oldest first) by `steps` samples: the last
/// step's velocity is multiplied by `damping` (clamped to 0..=1) at every step, so the track
/// settles after about `1 / (1 - damping)` steps. One sample gives a constant.
pub fn damped_linear(history: &[f64], steps: usize, damping: f64) -> Vec<f64> {
    let d = if damping.is_finite() {
        damping.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let n = history.len();
    let (mut x, mut v) = match n {
        0 => return vec![0.0; steps],
        1 => (history[0], 0.0),
        _ => (history[n - 1], history[n - 1] - history[n - 2]),
    };
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        v *= d;
        x += v;
        out.push(x);
    }
    out
}

/// The models used by [`complete`] and why a side has none.
#[derive(Debug, Clone, PartialEq)]
pub struct Completion {
    /// The completed series (same length as the input, every sample finite).
    pub values: Vec<f64>,
    /// The forward model, if fitted and stable.
    pub forward: Option<Ar3>,
    /// The backward model, if fitted and stable.
    pub backward: Option<Ar3>,
    /// Whether the stability guard rejected a fitted model.
    pub guard_triggered: bool,
}

/// Fills every `None` of `series` (see the module doc). Errors when no sample is available or
/// a sample is non-finite. A single available sample gives a constant series.
pub fn complete(series: &[Option<f64>], cfg: &ArConfig) -> Result<Completion, ArError> {
    if let Some(i) = series
        .iter()
        .position(|v| v.is_some_and(|x| !x.is_finite()))
    {
        return Err(ArError::NonFinite(i));
    }
    let known: Vec<usize> = series
        .iter()
        .enumerate()
        .filter_map(|(i, v)| v.map(|_| i))
        .collect();
    let (Some(&first), Some(&last)) = (known.first(), known.last()) else {
        return Err(ArError::Empty);
    };
    let mut guard_triggered = false;
    let mut model = |m: Result<Ar3, ArError>| match m {
        Ok(ar) if ar.is_stable(cfg.max_root_modulus) => Some(ar),
        Ok(_) => {
            guard_triggered = true;
            None
        }
        Err(_) => None,
    };
    let forward = model(Ar3::fit(series, cfg.intercept, cfg.min_windows));
    let backward = model(Ar3::fit_backward(series, cfg.intercept, cfg.min_windows));

    // Placeholders: linear interpolation inside, the nearest sample outside.
    let mut vals: Vec<f64> = vec![0.0; series.len()];
    for pair in known.windows(2) {
        let (i0, i1) = (pair[0], pair[1]);
        let (y0, y1) = (series[i0].unwrap_or(0.0), series[i1].unwrap_or(0.0));
        for (i, v) in vals.iter_mut().enumerate().take(i1 + 1).skip(i0) {
            let f = (i - i0) as f64 / (i1 - i0) as f64;
            *v = y0 + f * (y1 - y0);
        }
    }
    if known.len() == 1 {
        vals[first] = series[first].unwrap_or(0.0);
    }
    let linear = vals.clone();

    // Interior gaps, left to right.
    for pair in known.windows(2) {
        let (i0, i1) = (pair[0] + 1, pair[1]);
        let len = i1 - i0;
        if len == 0 {
            continue;
        }
        let fwd = match forward {
            Some(ar) if i0 >= first + 3 => ar.forecast(&vals[i0 - 3..i0], len),
            _ => linear[i0..i1].to_vec(),
        };
        let bwd = match backward {
            Some(ar) if i1 + 3 <= last + 1 => {
                let hist: Vec<f64> = vals[i1..i1 + 3].iter().rev().copied().collect();
                let mut b = ar.forecast(&hist, len);
                b.reverse();
                b
            }
            _ => linear[i0..i1].to_vec(),
        };
        for j in 0..len {
            let wb = (j + 1) as f64 / (len + 1) as f64;
            vals[i0 + j] = (1.0 - wb) * fwd[j] + wb * bwd[j];
        }
    }

    // Ends.
    let tail = series.len() - 1 - last;
    if tail > 0 {
        let hist = &vals[first..=last];
        let ext = match forward {
            Some(ar) if hist.len() >= 3 => ar.forecast(hist, tail),
            _ => damped_linear(hist, tail, cfg.fallback_damping),
        };
        vals[last + 1..].copy_from_slice(&ext);
    }
    if first > 0 {
        let hist: Vec<f64> = vals[first..=last].iter().rev().copied().collect();
        let mut ext = match backward {
            Some(ar) if hist.len() >= 3 => ar.forecast(&hist, first),
            _ => damped_linear(&hist, first, cfg.fallback_damping),
        };
        ext.reverse();
        vals[..first].copy_from_slice(&ext);
    }
    Ok(Completion {
        values: vals,
        forward,
        backward,
        guard_triggered,
    })
}
