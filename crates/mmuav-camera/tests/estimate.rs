//! Calibration from data against hidden rigs: correspondences made from a rig the estimator is
//! not told (views turned 2–6°, focal lengths ±8 %, principal points ±15 px, centres ±5 cm),
//! UAV flights 5–60 m away, 1 px noise, misses and 20 % outliers (random pixels and swapped
//! views); the fit must find the hidden rig again, name what it cannot fit, and repeat itself.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

mod common;

use common::{detect, flights, hide, omni_lens, omni_rig};
use mmuav_camera::{estimate, fit_view, Correspondence, EstimateError, FitOptions, Free, Rig};
use mmuav_core::Point;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rotation_error_deg(a: &Rig, b: &Rig, view: usize) -> f64 {
    let ra = a.cameras[view].extrinsics.rotation();
    let rb = b.cameras[view].extrinsics.rotation();
    ra.angle_to(&rb).to_degrees()
}

/// Reprojection errors of `points` through `rig` against where `hidden` puts them.
fn held_out_errors(rig: &Rig, hidden: &Rig, points: &[Point]) -> Vec<f64> {
    let mut errors = Vec::new();
    for p in points {
        for (fit, truth) in rig.cameras.iter().zip(&hidden.cameras) {
            if let (Some(a), Some(b)) = (fit.project(p), truth.project(p)) {
                errors.push((a.u - b.u).hypot(a.v - b.v));
            }
        }
    }
    errors.sort_by(f64::total_cmp);
    errors
}

#[test]
fn recovers_a_hidden_equidistant_rig() {
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let initial = Rig::mmaud_default();
    for trial in 0..4 {
        let hidden = hide(&initial, &mut rng, true);
        let points = flights(&mut rng, 700);
        let data = detect(&hidden, &points, &mut rng);
        let est = estimate(&initial, &data, &FitOptions::default()).unwrap();
        for (view, fit) in est.fits.iter().enumerate() {
            let (got, want) = (&fit.camera.lens, &hidden.cameras[view].lens);
            let rot = rotation_error_deg(&est.rig, &hidden, view);
            let msg = format!("trial {trial} view {view}: {fit:?} vs {want:?}, rotation {rot}°");
            assert!(rot < 0.3, "{msg}");
            for axis in 0..2 {
                let (f, f0) = (
                    [got.focal().0, got.focal().1],
                    [want.focal().0, want.focal().1],
                );
                assert!((f[axis] / f0[axis] - 1.0).abs() < 0.01, "{msg}");
                let (c, c0) = (
                    [got.centre().0, got.centre().1],
                    [want.centre().0, want.centre().1],
                );
                assert!((c[axis] - c0[axis]).abs() < 3.0, "{msg}");
            }
            assert!(fit.median_px < 1.5 && fit.p90_px < 3.5, "{msg}");
            // 1 px per axis: the robust σ finds it.
            assert!((fit.sigma_px - 1.0).abs() < 0.25, "{msg}");
            // About 20 % outliers, some of which (swapped views) fall near the truth.
            assert!(fit.inlier_share > 0.72 && fit.inlier_share < 0.9, "{msg}");
            assert_eq!(fit.inliers, fit.inlier_indices.len());
            assert!(fit.inlier_indices.iter().all(|&i| data[i].view == view));
        }
        assert_eq!(est.rig.cameras[1].name, "right");
    }
}

#[test]
fn recovers_hidden_extrinsics_with_given_omni_intrinsics() {
    let mut rng = ChaCha8Rng::seed_from_u64(20);
    let initial = omni_rig();
    for trial in 0..4 {
        let hidden = hide(&initial, &mut rng, false);
        let points = flights(&mut rng, 700);
        let data = detect(&hidden, &points, &mut rng);
        let est = estimate(&initial, &data, &FitOptions::default()).unwrap();
        for (view, fit) in est.fits.iter().enumerate() {
            let rot = rotation_error_deg(&est.rig, &hidden, view);
            let msg = format!("trial {trial} view {view}: {fit:?}, rotation {rot}°");
            assert!(rot < 0.3, "{msg}");
            assert!(fit.median_px < 1.5, "{msg}");
            // Only the extrinsics were fitted: the given intrinsics come back untouched.
            assert_eq!(fit.camera.lens, omni_lens());
            assert!(fit
                .std_errors
                .iter()
                .all(|(n, _)| n.starts_with("rotation") || n.starts_with("position")));
        }
    }
}

#[test]
fn held_out_points_land_where_the_hidden_rig_puts_them() {
    let mut rng = ChaCha8Rng::seed_from_u64(30);
    let initial = Rig::mmaud_default();
    let hidden = hide(&initial, &mut rng, true);
    let data = detect(&hidden, &flights(&mut rng, 600), &mut rng);
    let est = estimate(&initial, &data, &FitOptions::default()).unwrap();
    let held_out = flights(&mut rng, 300);
    let fitted = held_out_errors(&est.rig, &hidden, &held_out);
    let default = held_out_errors(&initial, &hidden, &held_out);
    let pct = |e: &[f64], q: f64| e[((e.len() as f64 * q) as usize).min(e.len() - 1)];
    assert!(fitted.len() > 400 && default.len() > 400);
    assert!(
        pct(&fitted, 0.5) < 1.0 && pct(&fitted, 0.95) < 3.0,
        "{fitted:?}"
    );
    assert!(pct(&default, 0.5) > 15.0, "{:?}", pct(&default, 0.5));
}

#[test]
fn same_input_same_fit() {
    let mut rng = ChaCha8Rng::seed_from_u64(40);
    let initial = Rig::mmaud_default();
    let hidden = hide(&initial, &mut rng, true);
    let data = detect(&hidden, &flights(&mut rng, 400), &mut rng);
    let a = estimate(&initial, &data, &FitOptions::default()).unwrap();
    let b = estimate(&initial, &data, &FitOptions::default()).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.rig.to_json(), b.rig.to_json());
    // Another seed draws other samples but finds the same rig.
    let other = FitOptions {
        seed: 99,
        ..FitOptions::default()
    };
    let c = estimate(&initial, &data, &other).unwrap();
    for view in 0..2 {
        assert!(rotation_error_deg(&a.rig, &c.rig, view) < 0.01);
    }
}

/// Correspondences of `points`, seen without error through `rig`, in every view that sees them.
fn exact(rig: &Rig, points: &[Point]) -> Vec<Correspondence> {
    points
        .iter()
        .flat_map(|p| rig.project(p))
        .zip(
            points
                .iter()
                .flat_map(|p| std::iter::repeat_n(*p, rig.project(p).len())),
        )
        .map(|((view, pixel), point)| Correspondence {
            view,
            point,
            pixel,
            weight: None,
        })
        .collect()
}

#[test]
fn too_few_points_name_the_view() {
    let mut rng = ChaCha8Rng::seed_from_u64(50);
    let rig = Rig::mmaud_default();
    let points = flights(&mut rng, 12);
    let e = estimate(&rig, &exact(&rig, &points), &FitOptions::default()).unwrap_err();
    assert!(
        matches!(
            e,
            EstimateError::TooFew {
                view: 0,
                found: 12,
                needed: 30,
                ..
            }
        ),
        "{e}"
    );
    assert!(
        e.to_string().contains("left") && e.to_string().contains("30 needed"),
        "{e}"
    );
}

/// `n` points spread over the parallelogram `centre ± a/2 ± b/2`.
fn patch(centre: [f64; 3], a: Vector3<f64>, b: Vector3<f64>, n: usize) -> Vec<Point> {
    (0..n)
        .map(|i| {
            let s = i as f64 / n as f64 - 0.5;
            let t = ((i * 7919) % n) as f64 / n as f64 - 0.5;
            Point::from(Vector3::from(centre) + a * s + b * t)
        })
        .collect()
}

/// Fits the default rig's left view to exact views of `points`.
fn fit_left(points: &[Point], free: Option<Free>) -> Result<mmuav_camera::Fit, EstimateError> {
    let rig = Rig::mmaud_default();
    let options = FitOptions {
        free,
        ..FitOptions::default()
    };
    fit_view(&rig, 0, &exact(&rig, points), &options)
}

#[test]
fn rays_near_one_direction_are_degenerate() {
    // Hovering in one spot 40 m away, within half a metre (under a degree): no sample of
    // three spans two directions.
    let (x, y) = (Vector3::x(), Vector3::y());
    let e = fit_left(&patch([20.0, 5.0, 34.0], x * 0.5, y * 0.5, 80), None).unwrap_err();
    assert!(
        matches!(e, EstimateError::Degenerate { view: 0, .. }),
        "{e}"
    );
    let text = e.to_string();
    assert!(text.contains("collinear") && text.contains("left"), "{e}");
    // Within two metres: samples span, but the rays lie within 2° (RMS) of one; the square's
    // 0.82 m RMS offset is 0.76 m across the line of sight, 1.1° at 40 m.
    let hover = patch([20.0, 5.0, 34.0], x * 2.0, y * 2.0, 80);
    let e = fit_left(&hover, Some(Free::EXTRINSICS)).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("within 1.1") && text.contains("collinear"),
        "{e}"
    );
}

#[test]
fn intrinsics_need_points_across_the_view() {
    let (x, y) = (Vector3::x(), Vector3::y());
    // A patch of sky some 12° across: enough for the rotation, not for focal and centre.
    let sky = patch([10.0, 5.0, 30.0], x * 6.0, y * 6.0, 80);
    assert!(fit_left(&sky, Some(Free::EXTRINSICS)).is_ok());
    let e = fit_left(&sky, None).unwrap_err();
    assert!(e.to_string().contains("small part of the view"), "{e}");
    // Straight across overhead: a line through the image.
    let line = patch([0.0, 0.0, 20.0], x * 60.0, y * 0.01, 80);
    let e = fit_left(&line, None).unwrap_err();
    assert!(e.to_string().contains("along a line"), "{e}");
}

#[test]
fn bad_input_is_named_or_counted() {
    let mut rng = ChaCha8Rng::seed_from_u64(60);
    let rig = Rig::mmaud_default();
    let mut data = exact(&rig, &flights(&mut rng, 400));
    let good = data.len();
    let mut junk = data[0];
    junk.point.x = f64::NAN;
    data.push(junk);
    let mut junk = data[0];
    junk.weight = Some(0.0);
    data.push(junk);
    let mut junk = data[0];
    junk.pixel.u = 2000.0; // in the right view's columns, labelled left
    data.push(junk);
    let est = estimate(&rig, &data, &FitOptions::default()).unwrap();
    let left = &est.fits[0];
    assert_eq!(left.skipped, 3);
    assert_eq!(left.correspondences + est.fits[1].correspondences, good);
    // Exact data through the initial rig: the fit is the initial rig.
    assert!(left.median_px < 1e-3, "{left:?}");
    assert!(
        rotation_error_deg(&est.rig, &rig, 0) < 1e-4,
        "{left:?} {}",
        rotation_error_deg(&est.rig, &rig, 0)
    );

    let mut wrong = data[0];
    wrong.view = 2;
    data.push(wrong);
    let e = estimate(&rig, &data, &FitOptions::default()).unwrap_err();
    assert!(
        e.to_string().contains("view 2") && e.to_string().contains("2 views"),
        "{e}"
    );

    let options = FitOptions {
        free: Some(Free {
            xi: true,
            ..Free::EXTRINSICS
        }),
        ..FitOptions::default()
    };
    let e = fit_view(&rig, 0, &data, &options).unwrap_err();
    assert!(
        e.to_string()
            .contains("equidistant lens has no parameter xi"),
        "{e}"
    );
    let e = fit_view(&rig, 3, &data, &FitOptions::default()).unwrap_err();
    assert_eq!(e, EstimateError::NoView { view: 3, views: 2 });
    let options = FitOptions {
        inlier_sigmas: f64::NAN,
        ..FitOptions::default()
    };
    let e = fit_view(&rig, 0, &data, &options).unwrap_err();
    assert!(e.to_string().contains("inlier_sigmas"), "{e}");
}

#[test]
fn an_iteration_cap_reports_no_convergence() {
    let mut rng = ChaCha8Rng::seed_from_u64(70);
    let initial = Rig::mmaud_default();
    let hidden = hide(&initial, &mut rng, true);
    let data = detect(&hidden, &flights(&mut rng, 300), &mut rng);
    let options = FitOptions {
        max_iterations: 1,
        ..FitOptions::default()
    };
    let e = estimate(&initial, &data, &options).unwrap_err();
    assert!(
        matches!(
            e,
            EstimateError::NoConvergence {
                view: 0,
                iterations: 1,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("no convergence"), "{e}");
}

/// The omni rig with its intrinsics moved too: focal ±8 %, principal point ±15 px, `xi` ±5 %,
/// `k1`, `k2` ±20 %.
fn hide_omni_intrinsics(rng: &mut ChaCha8Rng) -> Rig {
    let mut hidden = hide(&omni_rig(), rng, true);
    for cam in &mut hidden.cameras {
        for (name, v) in cam.lens.parameters_mut() {
            match name {
                "xi" => *v *= 1.0 + rng.random_range(-0.05..0.05),
                "k1" | "k2" => *v *= 1.0 + rng.random_range(-0.2..0.2),
                _ => {}
            }
        }
    }
    hidden
}

#[test]
fn fits_omni_intrinsics_when_asked() {
    let mut rng = ChaCha8Rng::seed_from_u64(80);
    for (xi, distortion) in [(true, false), (false, true)] {
        let hidden = hide_omni_intrinsics(&mut rng);
        let data = detect(&hidden, &flights(&mut rng, 1000), &mut rng);
        let free = Free {
            focal: true,
            centre: true,
            xi,
            distortion,
            ..Free::EXTRINSICS
        };
        let options = FitOptions {
            free: Some(free),
            ..FitOptions::default()
        };
        let est = estimate(&omni_rig(), &data, &options).unwrap();
        for fit in &est.fits {
            assert!(fit.median_px < 1.5, "{fit:?}");
            assert!(
                rotation_error_deg(&est.rig, &hidden, fit.view) < 0.3,
                "{fit:?}"
            );
        }
        // The lens is not the hidden one parameter by parameter (xi, focal length and
        // distortion trade against each other), but the image is.
        let held = held_out_errors(&est.rig, &hidden, &flights(&mut rng, 300));
        assert!(held[held.len() / 2] < 0.5 && held[held.len() * 95 / 100] < 1.5);
    }
    // Everything free at once: the unified model's trade-off is named.
    let hidden = hide_omni_intrinsics(&mut rng);
    let data = detect(&hidden, &flights(&mut rng, 1000), &mut rng);
    let all = Free {
        focal: true,
        centre: true,
        position: true,
        xi: true,
        distortion: true,
    };
    let options = FitOptions {
        free: Some(all),
        ..FitOptions::default()
    };
    let e = estimate(&omni_rig(), &data, &options).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("cannot be told apart") && text.contains("xi"),
        "{e}"
    );
}
