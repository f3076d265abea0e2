//! AR(3) fitting, stability guard and gap completion.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_smooth::ar::{complete, damped_linear, Ar3, ArConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn simulate(a: [f64; 3], c: f64, n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 1.0).unwrap();
    let mean = c / (1.0 - a.iter().sum::<f64>());
    let mut x = vec![mean; 3];
    for _ in 0..n + 200 {
        let k = x.len();
        let next = c + a[0] * x[k - 1] + a[1] * x[k - 2] + a[2] * x[k - 3] + noise.sample(&mut rng);
        x.push(next);
    }
    x.split_off(203)
}

#[test]
fn recovers_known_coefficients() {
    for (a, c) in [([0.6, -0.25, 0.15], 0.0), ([0.5, 0.3, -0.2], 40.0)] {
        let x = simulate(a, c, 20000, 7);
        let series: Vec<Option<f64>> = x.iter().map(|&v| Some(v)).collect();
        let ar = Ar3::fit(&series, true, 6).unwrap();
        for (got, want) in ar.coeffs.iter().zip(a) {
            assert!((got - want).abs() < 0.04, "coeffs {:?} vs {a:?}", ar.coeffs);
        }
        // Intercept implies the process mean.
        let mean_hat = ar.intercept / (1.0 - ar.coeffs.iter().sum::<f64>());
        let mean = c / (1.0 - a.iter().sum::<f64>());
        assert!((mean_hat - mean).abs() < 0.2, "mean {mean_hat} vs {mean}");
        // The true model is stationary; the fitted one passes the guard.
        assert!(ar.max_root_modulus() < 0.75);
        assert!(ar.is_stable(1.0));
    }
}

#[test]
fn fits_with_missing_samples() {
    let a = [0.6, -0.25, 0.15];
    let x = simulate(a, 0.0, 6000, 11);
    // Drop every 9th sample: only complete 4-windows are used, the estimate stays unbiased.
    let series: Vec<Option<f64>> = x
        .iter()
        .enumerate()
        .map(|(i, &v)| if i % 9 == 4 { None } else { Some(v) })
        .collect();
    let ar = Ar3::fit(&series, false, 6).unwrap();
    for (got, want) in ar.coeffs.iter().zip(a) {
        assert!((got - want).abs() < 0.05, "{:?}", ar.coeffs);
    }
}

#[test]
fn roots_of_known_polynomial() {
    // (z - 0.5)(z - 0.8)(z + 0.9) = z^3 - 0.4 z^2 - 0.77 z + 0.36
    let ar = Ar3 {
        coeffs: [0.4, 0.77, -0.36],
        intercept: 0.0,
    };
    assert!((ar.max_root_modulus() - 0.9).abs() < 1e-9);
    let explosive = Ar3 {
        coeffs: [1.2, 0.0, 0.0],
        intercept: 0.0,
    };
    assert!((explosive.max_root_modulus() - 1.2).abs() < 1e-12);
    assert!(!explosive.is_stable(1.01));
}

fn curved(t: f64) -> f64 {
    10.0 * (0.5 * t).sin() + 0.3 * t * t
}

#[test]
#[allow(clippy::needless_range_loop)]
fn gap_fill_beats_linear_interpolation_on_a_curve() {
    let dt = 0.1;
    let n = 200;
    let truth: Vec<f64> = (0..n).map(|i| curved(i as f64 * dt)).collect();
    let (g0, g1) = (90, 105); // 1.5 s gap
    let series: Vec<Option<f64>> = truth
        .iter()
        .enumerate()
        .map(|(i, &v)| if (g0..g1).contains(&i) { None } else { Some(v) })
        .collect();
    let out = complete(&series, &ArConfig::default()).unwrap();
    assert!(
        out.forward.is_some() && out.backward.is_some(),
        "models used"
    );
    let (y0, y1) = (truth[g0 - 1], truth[g1]);
    let mut err_ar = 0.0f64;
    let mut err_lin = 0.0f64;
    for i in g0..g1 {
        let f = (i - (g0 - 1)) as f64 / (g1 - (g0 - 1)) as f64;
        let lin = y0 + f * (y1 - y0);
        err_ar = err_ar.max((out.values[i] - truth[i]).abs());
        err_lin = err_lin.max((lin - truth[i]).abs());
    }
    assert!(
        err_ar < 0.5 * err_lin,
        "AR max error {err_ar} vs linear {err_lin}"
    );
    // Known samples untouched.
    for (i, v) in series.iter().enumerate() {
        if let Some(v) = v {
            assert_eq!(out.values[i], *v);
        }
    }
}

#[test]
#[allow(clippy::needless_range_loop)]
fn noisy_gap_fill_has_bounded_error_and_ends_are_extended() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let noise = Normal::new(0.0, 0.1).unwrap();
    let n = 150;
    let truth: Vec<f64> = (0..n).map(|i| curved(i as f64 * 0.1)).collect();
    let series: Vec<Option<f64>> = truth
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            if i < 5 || (60..80).contains(&i) || i >= 140 {
                None
            } else {
                Some(v + noise.sample(&mut rng))
            }
        })
        .collect();
    let out = complete(&series, &ArConfig::default()).unwrap();
    assert_eq!(out.values.len(), n);
    assert!(out.values.iter().all(|v| v.is_finite()));
    for i in 60..80 {
        assert!(
            (out.values[i] - truth[i]).abs() < 2.0,
            "gap sample {i}: {} vs {}",
            out.values[i],
            truth[i]
        );
    }
    // This accelerating (12 m/s, 0.6 m/s^2) series fits a slightly explosive forward model
    // (root 1.02), which the guard rejects: the 1 s tail is the damped linear fallback, which
    // settles and undershoots; the error stays bounded.
    assert!(out.guard_triggered);
    for i in (0..5).chain(140..n) {
        assert!(
            (out.values[i] - truth[i]).abs() < 6.0,
            "end sample {i}: {} vs {}",
            out.values[i],
            truth[i]
        );
    }
}

#[test]
fn stability_guard_triggers_on_explosive_series() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let noise = Normal::new(0.0, 0.01).unwrap();
    let mut x = vec![1.0f64];
    for _ in 0..40 {
        let last = x[x.len() - 1];
        x.push(1.15 * last + noise.sample(&mut rng));
    }
    let mut series: Vec<Option<f64>> = x.iter().map(|&v| Some(v)).collect();
    let fitted = Ar3::fit(&series, true, 6).unwrap();
    assert!(fitted.max_root_modulus() > 1.1, "{:?}", fitted);
    series.extend(std::iter::repeat_n(None, 30));
    let out = complete(&series, &ArConfig::default()).unwrap();
    assert!(out.guard_triggered);
    assert!(out.forward.is_none());
    // The fallback is the damped linear extrapolation: bounded by v d / (1 - d).
    let last = x[x.len() - 1];
    let v = last - x[x.len() - 2];
    let bound = last + v * 0.9 / (1.0 - 0.9) + 1e-9;
    let expected = damped_linear(&x, 30, 0.9);
    for (got, want) in out.values[x.len()..].iter().zip(&expected) {
        assert!(*got <= bound);
        assert!((got - want).abs() < 1e-9);
    }
}

#[test]
fn degenerate_series() {
    assert!(complete(&[], &ArConfig::default()).is_err());
    assert!(complete(&[None, None], &ArConfig::default()).is_err());
    assert!(complete(&[Some(f64::NAN)], &ArConfig::default()).is_err());
    let one = complete(&[None, Some(2.5), None], &ArConfig::default()).unwrap();
    assert_eq!(one.values, vec![2.5, 2.5, 2.5]);
    let two = complete(&[Some(0.0), None, Some(2.0), None], &ArConfig::default()).unwrap();
    assert!((two.values[1] - 1.0).abs() < 1e-12);
    assert!(two.values[3].is_finite());
    assert!(Ar3::fit(&[Some(1.0); 5], true, 6).is_err());
}
