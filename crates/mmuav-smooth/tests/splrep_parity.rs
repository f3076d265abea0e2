//! Parity of `splrep` / `splev` with scipy on the fixture cases of `fixtures/gen_splrep.py`
//! (24 cases: noisy sine, a UAV-like coordinate, uneven spacing with and without weights, tiny
//! inputs; k = 1, 2, 3, 5; s = 0, 0.2..1.35, len(x), 1e6).
//!
//! Asserted: knot count equal and every knot within 1e-12 of the x span (observed: identical),
//! fit status equal to scipy's `ier`, coefficients and splev values (inside and 5 % beyond the
//! data, i.e. extrapolated) within 1e-6 relative to the largest |value| (observed worst:
//! 6e-15), and fp within 1e-6 relative.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_smooth::spline::{splrep, FitStatus};
mod common;

use common::fixture as load;

fn status_of(ier: i32) -> FitStatus {
    match ier {
        0 => FitStatus::Smoothing,
        -1 => FitStatus::Interpolating,
        -2 => FitStatus::Polynomial,
        2 => FitStatus::Irregular,
        3 => FitStatus::MaxIterations,
        other => panic!("unexpected ier {other}"),
    }
}

#[test]
fn splrep_matches_scipy() {
    let fx = load();
    assert!(fx.cases.len() >= 20, "fixture from scipy {}", fx.scipy);
    let mut worst_val: f64 = 0.0;
    let mut worst_knot: f64 = 0.0;
    for case in &fx.cases {
        let fit = splrep(&case.x, &case.y, case.w.as_deref(), case.k, case.s)
            .unwrap_or_else(|e| panic!("{}: {e}", case.name));
        let sp = &fit.spline;
        assert_eq!(sp.knots().len(), case.t.len(), "{}: knot count", case.name);
        let span = case.x[case.x.len() - 1] - case.x[0];
        for (a, b) in sp.knots().iter().zip(&case.t) {
            let d = (a - b).abs() / span;
            worst_knot = worst_knot.max(d);
            assert!(d <= 1e-12, "{}: knot {a} vs scipy {b}", case.name);
        }
        assert_eq!(fit.status, status_of(case.ier), "{}: status", case.name);
        let scale = case
            .ye
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()))
            .max(1e-300);
        for (&x, &want) in case.xe.iter().zip(&case.ye) {
            let got = sp.eval(x);
            let rel = (got - want).abs() / scale;
            worst_val = worst_val.max(rel);
            assert!(
                rel <= 1e-6,
                "{}: splev({x}) = {got}, scipy {want}",
                case.name
            );
        }
        let cscale = case
            .c
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()))
            .max(1e-300);
        for (a, b) in sp.coefficients().iter().zip(&case.c) {
            assert!(
                (a - b).abs() / cscale <= 1e-6,
                "{}: coef {a} vs {b}",
                case.name
            );
        }
        let fp_tol = 1e-6 * case.fp.max(1e-9);
        assert!(
            (fit.fp - case.fp).abs() <= fp_tol.max(1e-12),
            "{}: fp {} vs {}",
            case.name,
            fit.fp,
            case.fp
        );
        println!(
            "{:<20} n={:>3} fp={:.9e} ok",
            case.name,
            case.t.len(),
            fit.fp
        );
    }
    println!(
        "worst relative splev deviation {worst_val:.3e}, worst knot deviation {worst_knot:.3e}"
    );
}
