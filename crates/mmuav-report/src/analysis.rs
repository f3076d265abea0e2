//! The numbers behind the plots: the 3-D error of an estimate against a linearly interpolated
//! truth, its summary statistics, and the worst stretches (runs where the error stays high).
//! Non-finite points, and points beyond the plausibility bound [`crate::PLAUSIBLE_M`], are
//! skipped everywhere.

use crate::model::TimedPoint;

/// The 3-D error of the estimate at one of its times.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorSample {
    pub t_us: i64,
    /// |estimate - truth|, metres.
    pub error: f64,
}

/// Summary of an error series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorStats {
    /// Samples scored.
    pub n: usize,
    /// Mean squared 3-D error, m².
    pub mse: f64,
    pub rmse: f64,
    pub max: f64,
    pub mean: f64,
}

impl ErrorStats {
    /// Statistics of a series; `None` when it is empty.
    pub fn from_series(series: &[ErrorSample]) -> Option<Self> {
        if series.is_empty() {
            return None;
        }
        let n = series.len();
        let sum_sq: f64 = series.iter().map(|s| s.error * s.error).sum();
        let sum: f64 = series.iter().map(|s| s.error).sum();
        let max = series.iter().map(|s| s.error).fold(0.0_f64, f64::max);
        let mse = sum_sq / n as f64;
        Some(Self {
            n,
            mse,
            rmse: mse.sqrt(),
            max,
            mean: sum / n as f64,
        })
    }
}

/// A run of consecutive samples whose error stays above a threshold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stretch {
    pub start_us: i64,
    pub end_us: i64,
    /// Samples in the run.
    pub n: usize,
    pub mean_error: f64,
    pub max_error: f64,
}

impl Stretch {
    fn weight(&self) -> f64 {
        self.mean_error * self.n as f64
    }
}

/// The plausible points (finite, within ±[`crate::PLAUSIBLE_M`]), sorted by time (stable, so
/// equal times keep their order).
pub fn clean_points(points: &[TimedPoint]) -> Vec<TimedPoint> {
    let mut out: Vec<TimedPoint> = points
        .iter()
        .copied()
        .filter(TimedPoint::is_plausible)
        .collect();
    out.sort_by_key(|p| p.t_us);
    out
}

/// The position of a time-sorted, finite trajectory at `t_us`, linearly interpolated between
/// the neighbouring samples. `None` outside the trajectory's time span (no extrapolation).
/// Where several samples share `t_us` exactly, the first is used.
pub fn interpolate_at(sorted: &[TimedPoint], t_us: i64) -> Option<[f64; 3]> {
    let idx = sorted.partition_point(|p| p.t_us < t_us);
    if let Some(p) = sorted.get(idx) {
        if p.t_us == t_us {
            return Some([p.x, p.y, p.z]);
        }
    }
    if idx == 0 || idx >= sorted.len() {
        return None;
    }
    let a = sorted[idx - 1];
    let b = sorted[idx];
    let span = b.t_us as f64 - a.t_us as f64;
    if span <= 0.0 {
        return Some([a.x, a.y, a.z]);
    }
    let f = (t_us as f64 - a.t_us as f64) / span;
    Some([
        a.x + (b.x - a.x) * f,
        a.y + (b.y - a.y) * f,
        a.z + (b.z - a.z) * f,
    ])
}

/// The 3-D error of every plausible estimate point against the truth interpolated at its time,
/// sorted by time. Estimate points outside the truth's time span are not scored.
pub fn error_series(estimate: &[TimedPoint], truth: &[TimedPoint]) -> Vec<ErrorSample> {
    let truth = clean_points(truth);
    if truth.is_empty() {
        return Vec::new();
    }
    clean_points(estimate)
        .iter()
        .filter_map(|e| {
            let [x, y, z] = interpolate_at(&truth, e.t_us)?;
            let (dx, dy, dz) = (e.x - x, e.y - y, e.z - z);
            let error = (dx * dx + dy * dy + dz * dz).sqrt();
            error.is_finite().then_some(ErrorSample {
                t_us: e.t_us,
                error,
            })
        })
        .collect()
}

/// The error above which a sample counts towards a worst stretch: twice the RMSE, but never
/// less than [`MIN_STRETCH_ERROR_M`], so that a good track shows no stretches of noise.
pub fn stretch_threshold(rmse: f64) -> f64 {
    let t = STRETCH_RMSE_FACTOR * rmse;
    if t.is_finite() {
        t.max(MIN_STRETCH_ERROR_M)
    } else {
        MIN_STRETCH_ERROR_M
    }
}

/// Factor on the RMSE in [`stretch_threshold`].
pub const STRETCH_RMSE_FACTOR: f64 = 2.0;
/// Floor of [`stretch_threshold`], metres.
pub const MIN_STRETCH_ERROR_M: f64 = 1.0;

/// The `k` worst runs of consecutive samples with an error above `threshold`, worst first.
///
/// A run also ends where the series has a time gap of more than five times its median step
/// (the estimate has no answer there, so the run is not known to continue). Runs are ranked by
/// their summed error (mean error × samples: long and high first), ties by earlier start.
pub fn worst_stretches(series: &[ErrorSample], threshold: f64, k: usize) -> Vec<Stretch> {
    let max_gap = max_gap_us(series);
    let mut runs: Vec<Stretch> = Vec::new();
    let mut current: Option<(Stretch, f64)> = None;
    let mut prev_t: Option<i64> = None;
    for s in series {
        let gap_break = match (prev_t, max_gap) {
            (Some(p), Some(g)) => s.t_us.saturating_sub(p) > g,
            _ => false,
        };
        prev_t = Some(s.t_us);
        if gap_break || s.error <= threshold || !s.error.is_finite() {
            if let Some((run, sum)) = current.take() {
                runs.push(finish(run, sum));
            }
        }
        if s.error > threshold && s.error.is_finite() {
            match current.as_mut() {
                Some((run, sum)) => {
                    run.end_us = s.t_us;
                    run.n += 1;
                    run.max_error = run.max_error.max(s.error);
                    *sum += s.error;
                }
                None => {
                    current = Some((
                        Stretch {
                            start_us: s.t_us,
                            end_us: s.t_us,
                            n: 1,
                            mean_error: 0.0,
                            max_error: s.error,
                        },
                        s.error,
                    ));
                }
            }
        }
    }
    if let Some((run, sum)) = current.take() {
        runs.push(finish(run, sum));
    }
    runs.sort_by(|a, b| {
        b.weight()
            .total_cmp(&a.weight())
            .then(a.start_us.cmp(&b.start_us))
    });
    runs.truncate(k);
    runs
}

fn finish(mut run: Stretch, sum: f64) -> Stretch {
    run.mean_error = sum / run.n as f64;
    run
}

/// Five times the median step of a time-sorted series; `None` when it has no positive step.
fn max_gap_us(series: &[ErrorSample]) -> Option<i64> {
    let mut steps: Vec<i64> = series
        .windows(2)
        .map(|w| w[1].t_us.saturating_sub(w[0].t_us))
        .filter(|&d| d > 0)
        .collect();
    if steps.is_empty() {
        return None;
    }
    steps.sort_unstable();
    Some(steps[steps.len() / 2].saturating_mul(5))
}

/// Smallest and largest finite value, padded so the range is never empty: 5 % of the span on
/// each side, or ±max(1, 5 % of |value|) when all values are equal; `(-1, 1)` with no value.
pub fn padded_range(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for v in values {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() || !hi.is_finite() {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    if !span.is_finite() {
        // Beyond f64: halve the ends so the span is finite again.
        return (lo / 2.0, hi / 2.0);
    }
    if span <= f64::EPSILON * hi.abs().max(1.0) {
        let pad = (0.05 * hi.abs()).max(1.0);
        return (lo - pad, hi + pad);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(t: i64, x: f64, y: f64, z: f64) -> TimedPoint {
        TimedPoint::new(t, x, y, z)
    }

    fn series(errors: &[f64]) -> Vec<ErrorSample> {
        errors
            .iter()
            .enumerate()
            .map(|(i, &e)| ErrorSample {
                t_us: i as i64 * 100_000,
                error: e,
            })
            .collect()
    }

    #[test]
    fn interpolation_hand_computed() {
        // Truth moves from (0,0,0) at t=0 to (10,0,20) at t=1 s.
        let truth = vec![p(1_000_000, 10.0, 0.0, 20.0), p(0, 0.0, 0.0, 0.0)];
        // At 0.25 s the truth is (2.5, 0, 5); the estimate is (2.5, 3, 9) -> error sqrt(9+16)=5.
        // At 1 s exactly the truth is (10,0,20); the estimate (10,0,20) -> error 0.
        // At 2 s the truth is unknown -> not scored. A NaN point is skipped.
        let estimate = vec![
            p(250_000, 2.5, 3.0, 9.0),
            p(1_000_000, 10.0, 0.0, 20.0),
            p(2_000_000, 0.0, 0.0, 0.0),
            p(500_000, f64::NAN, 0.0, 0.0),
        ];
        let s = error_series(&estimate, &truth);
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].t_us, 250_000);
        assert!((s[0].error - 5.0).abs() < 1e-12);
        assert_eq!(s[1].t_us, 1_000_000);
        assert!(s[1].error.abs() < 1e-12);
        let stats = ErrorStats::from_series(&s).unwrap();
        assert!((stats.mse - 12.5).abs() < 1e-12);
        assert!((stats.max - 5.0).abs() < 1e-12);
    }

    #[test]
    fn interpolation_edges() {
        let truth = clean_points(&[p(10, 1.0, 2.0, 3.0)]);
        assert_eq!(interpolate_at(&truth, 10), Some([1.0, 2.0, 3.0]));
        assert_eq!(interpolate_at(&truth, 9), None);
        assert_eq!(interpolate_at(&truth, 11), None);
        assert_eq!(interpolate_at(&[], 0), None);
        assert!(error_series(&[p(10, 0.0, 0.0, 0.0)], &[]).is_empty());
        let truth = clean_points(&[
            p(0, 0.0, 0.0, 0.0),
            p(0, 5.0, 5.0, 5.0),
            p(4, 4.0, 0.0, 0.0),
        ]);
        assert_eq!(interpolate_at(&truth, 0), Some([0.0, 0.0, 0.0]));
        assert_eq!(interpolate_at(&truth, 2), Some([4.5, 2.5, 2.5]));
    }

    #[test]
    fn worst_stretches_synthetic() {
        //             0    1    2    3    4    5    6    7    8    9   10   11
        let s = series(&[0.1, 3.0, 3.0, 0.2, 5.0, 0.1, 2.5, 2.5, 2.5, 2.5, 0.3, 9.0]);
        let w = worst_stretches(&s, 2.0, 3);
        assert_eq!(w.len(), 3);
        // Samples 6..=9: 4 × 2.5 = 10 -> worst.
        assert_eq!((w[0].start_us, w[0].end_us, w[0].n), (600_000, 900_000, 4));
        assert!((w[0].mean_error - 2.5).abs() < 1e-12);
        // Sample 11: 9.0; samples 1..=2: 6.0; sample 4: 5.0 (dropped, k = 3).
        assert_eq!((w[1].start_us, w[1].end_us), (1_100_000, 1_100_000));
        assert_eq!((w[2].start_us, w[2].end_us), (100_000, 200_000));
        assert!((w[2].mean_error - 3.0).abs() < 1e-12);
        assert!((w[2].max_error - 3.0).abs() < 1e-12);
        assert!(worst_stretches(&s, 100.0, 3).is_empty());
        assert!(worst_stretches(&[], 1.0, 3).is_empty());
    }

    #[test]
    fn worst_stretch_splits_at_gaps() {
        let mut s = series(&[3.0, 3.0, 3.0, 3.0]);
        // A 10 s hole between samples 1 and 2.
        s[2].t_us += 10_000_000;
        s[3].t_us += 10_000_000;
        let w = worst_stretches(&s, 1.0, 3);
        assert_eq!(w.len(), 2);
        assert_eq!((w[0].start_us, w[0].end_us), (0, 100_000));
        assert_eq!(w[1].n, 2);
    }

    #[test]
    fn threshold_floor() {
        assert_eq!(stretch_threshold(0.1), 1.0);
        assert_eq!(stretch_threshold(3.0), 6.0);
        assert_eq!(stretch_threshold(f64::NAN), 1.0);
    }

    #[test]
    fn ranges_are_padded() {
        assert_eq!(padded_range([]), (-1.0, 1.0));
        assert_eq!(padded_range([f64::NAN, f64::INFINITY]), (-1.0, 1.0));
        assert_eq!(padded_range([3.0, 3.0]), (2.0, 4.0));
        assert_eq!(padded_range([100.0]), (95.0, 105.0));
        let (lo, hi) = padded_range([0.0, 10.0, f64::NAN]);
        assert!((lo + 0.5).abs() < 1e-12 && (hi - 10.5).abs() < 1e-12);
    }
}
