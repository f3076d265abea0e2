//! What `splinefit` 0.4.1 (a pure-Rust translation of Dierckx' FITPACK) does on the scipy
//! fixtures of `splrep_parity.rs`, and where it falls short of this crate's `splrep`, which is
//! why `spline.rs` keeps its own implementation (see its module doc).
//!
//! These tests assert the known outcome, so that one fails when a future splinefit changes it:
//! * the fits agree with scipy on all 24 fixtures (knots, coefficients, values inside the data,
//!   `fp`), with the tolerances of `splrep_parity.rs`;
//! * its `evaluate` clamps to the data range (scipy's `ext = 3`) where `splev` extrapolates
//!   (`ext = 0`), so every fixture's points 5 % beyond the data come out wrong;
//! * degree 1: it sizes its knot array `m k + 1 = m + 1`, one short of the `m + 2` knots of an
//!   interpolating or a two-point fit, and refuses both;
//! * where FITPACK ends with `ier = 3` (scipy warns and returns the last iterate) it returns no
//!   spline;
//! * on a noisy 10 Hz track (`fixtures/splinefit_hang.json`) it does not return at all.
//!
//! splinefit's `smoothing_spline(rms)` runs `curfit` with `s = m rms²`; scipy's `s` is passed
//! as `rms = sqrt(s / m)`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::sync::mpsc;
use std::thread;
use std::time::Duration;

use mmuav_smooth::spline::{splrep, FitStatus};
mod common;

use common::Case;
use serde::Deserialize;
use splinefit::{evaluate::evaluate, SplineCurveFit};

fn cases() -> Vec<Case> {
    let fx = common::fixture();
    assert_eq!(fx.cases.len(), 24);
    fx.cases
}

/// splinefit's fit of degree `K` (knots, coefficients), or its error message.
fn fit_k<const K: usize>(x: &[f64], y: &[f64], w: &[f64], s: f64) -> Result<Fitted, String> {
    let fit = SplineCurveFit::<K>::new(x.to_vec(), y.to_vec())
        .set_weights(w.to_vec())
        .map_err(|e| e.to_string())?;
    let curve = if s == 0.0 {
        fit.interpolating_spline()
    } else {
        fit.smoothing_spline((s / x.len() as f64).sqrt())
    }
    .map_err(|e| e.to_string())?;
    let (t, c) = (curve.t.clone(), curve.c.clone());
    // splinefit's evaluate needs ascending points: one call per point.
    let eval = move |v: f64| evaluate(&curve, &[v]).expect("evaluate")[0];
    Ok(Fitted {
        t,
        c,
        eval: Box::new(eval),
    })
}

/// A splinefit fit: knots, coefficients and its `evaluate`.
struct Fitted {
    t: Vec<f64>,
    c: Vec<f64>,
    eval: Box<dyn Fn(f64) -> f64 + Send>,
}

fn fit(x: &[f64], y: &[f64], w: Option<&[f64]>, k: usize, s: f64) -> Result<Fitted, String> {
    let ones = vec![1.0; x.len()];
    let w = w.unwrap_or(&ones);
    match k {
        1 => fit_k::<1>(x, y, w, s),
        2 => fit_k::<2>(x, y, w, s),
        3 => fit_k::<3>(x, y, w, s),
        4 => fit_k::<4>(x, y, w, s),
        5 => fit_k::<5>(x, y, w, s),
        _ => panic!("degree {k}"),
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300)
}

#[test]
fn fits_agree_with_scipy_on_every_fixture() {
    let mut worst_coef: f64 = 0.0;
    let mut worst_val: f64 = 0.0;
    for case in &cases() {
        let f = fit(&case.x, &case.y, case.w.as_deref(), case.k, case.s)
            .unwrap_or_else(|e| panic!("{}: {e}", case.name));
        assert_eq!(f.t.len(), case.t.len(), "{}: knot count", case.name);
        let span = case.x[case.x.len() - 1] - case.x[0];
        for (a, b) in f.t.iter().zip(&case.t) {
            assert!(
                (a - b).abs() / span <= 1e-12,
                "{}: knot {a} vs {b}",
                case.name
            );
        }
        assert_eq!(f.c.len(), case.c.len(), "{}: coefficient count", case.name);
        let cscale = max_abs(&case.c);
        for (a, b) in f.c.iter().zip(&case.c) {
            let d = (a - b).abs() / cscale;
            worst_coef = worst_coef.max(d);
            assert!(d <= 1e-6, "{}: coefficient {a} vs {b}", case.name);
        }
        let (x0, x1) = (case.x[0], case.x[case.x.len() - 1]);
        let scale = max_abs(&case.ye);
        for (&x, &want) in case.xe.iter().zip(&case.ye) {
            if (x0..=x1).contains(&x) {
                let d = ((f.eval)(x) - want).abs() / scale;
                worst_val = worst_val.max(d);
                assert!(d <= 1e-6, "{}: value at {x}", case.name);
            }
        }
        let ones = vec![1.0; case.x.len()];
        let w = case.w.as_deref().unwrap_or(&ones);
        let fp: f64 = (case.x.iter().zip(&case.y).zip(w))
            .map(|((&x, &y), &w)| (w * (y - (f.eval)(x))).powi(2))
            .sum();
        let tol = (1e-6 * case.fp.max(1e-9)).max(1e-12);
        assert!(
            (fp - case.fp).abs() <= tol,
            "{}: fp {fp} vs {}",
            case.name,
            case.fp
        );
    }
    // Observed: 1.2e-14 and 2.8e-15.
    println!("worst relative coefficient {worst_coef:.1e}, value {worst_val:.1e}");
}

#[test]
fn evaluation_clamps_to_the_data_range_instead_of_extrapolating() {
    for case in &cases() {
        let f = fit(&case.x, &case.y, case.w.as_deref(), case.k, case.s).expect("fit");
        let (x0, x1) = (case.x[0], case.x[case.x.len() - 1]);
        let (at0, at1) = ((f.eval)(x0), (f.eval)(x1));
        let scale = max_abs(&case.ye);
        let mut worst: f64 = 0.0;
        for (&x, &want) in case.xe.iter().zip(&case.ye) {
            let end = if x < x0 {
                at0
            } else if x > x1 {
                at1
            } else {
                continue;
            };
            assert_eq!((f.eval)(x), end, "{}: value at {x}", case.name);
            worst = worst.max((end - want).abs() / scale);
        }
        // Observed: from 1.1e-2 (uneven_s40) to 1.0 relative to the largest |value|.
        assert!(worst > 1e-3, "{}: splinefit extrapolates now", case.name);
    }
}

#[test]
fn degree_one_interpolation_and_two_point_fits_are_refused() {
    let sine = cases()
        .into_iter()
        .find(|c| c.name == "sine_s0")
        .expect("sine_s0");
    let err = fit(&sine.x, &sine.y, None, 1, 0.0).err();
    assert!(err.is_some(), "splinefit interpolates with k = 1 now");
    let ours = splrep(&sine.x, &sine.y, None, 1, 0.0).expect("splrep k = 1");
    assert_eq!(ours.status, FitStatus::Interpolating);
    for (x, y) in sine.x.iter().zip(&sine.y) {
        assert!((ours.spline.eval(*x) - y).abs() < 1e-12);
    }
    // A two-node grid: the pipeline's smoothing degree drops to k = 1 there.
    let (x, y) = ([0.0, 0.1], [1.0, 2.0]);
    assert!(
        fit(&x, &y, None, 1, 0.5).is_err(),
        "splinefit fits m = 2, k = 1 now"
    );
    let line = splrep(&x, &y, None, 1, 0.5).expect("splrep m = 2");
    assert_eq!(line.status, FitStatus::Polynomial);
    assert!((line.spline.eval(0.05) - 1.5).abs() < 1e-12);
}

#[test]
fn no_spline_where_fitpack_runs_out_of_iterations() {
    let sine = cases()
        .into_iter()
        .find(|c| c.name == "sine_s0")
        .expect("sine_s0");
    let s = 1e-6;
    let ours = splrep(&sine.x, &sine.y, None, 3, s).expect("splrep");
    assert_eq!(ours.status, FitStatus::MaxIterations);
    assert!(ours.fp < 1e-6);
    let err = fit(&sine.x, &sine.y, None, 3, s)
        .err()
        .expect("splinefit fits now");
    assert!(err.contains("iteration limit"), "{err}");
}

#[derive(Deserialize)]
struct Hang {
    k: usize,
    s: f64,
    x: Vec<f64>,
    y: Vec<f64>,
    w: Vec<f64>,
}

#[test]
fn does_not_return_on_a_noisy_track() {
    let h: Hang = serde_json::from_str(include_str!("fixtures/splinefit_hang.json"))
        .expect("hang fixture parses");
    let ours = splrep(&h.x, &h.y, Some(&h.w), h.k, h.s).expect("splrep");
    assert_eq!(ours.status, FitStatus::Smoothing);
    assert_eq!(ours.spline.knots().len(), h.x.len() + h.k + 1);
    let (tx, rx) = mpsc::channel();
    // The thread spins until the test binary exits.
    thread::spawn(move || {
        let done = fit(&h.x, &h.y, Some(&h.w), h.k, h.s).is_ok();
        let _ = tx.send(done);
    });
    let answer = rx.recv_timeout(Duration::from_secs(3));
    assert!(answer.is_err(), "splinefit returns now: {answer:?}");
}
