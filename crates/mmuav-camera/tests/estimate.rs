//! Calibration from data against hidden rigs: correspondences made from a rig the estimator is
//! not told (views turned 2–6°, focal lengths ±8 %, principal points ±15 px, centres ±5 cm),
//! UAV flights 5–60 m away, 1 px noise, misses and 20 % outliers (random pixels and swapped
//! views); the fit must find the hidden rig again, name what it cannot fit, and repeat itself.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

use mmuav_camera::{
    estimate, fit_view, Correspondence, EstimateError, FitOptions, Free, Lens, Pixel, Rig,
};
use mmuav_core::Point;
use nalgebra::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, UnitSphere};

/// A rotation of 2–6° about a random axis.
fn small_turn(rng: &mut ChaCha8Rng) -> Rotation3<f64> {
    let axis: [f64; 3] = UnitSphere.sample(rng);
    let angle = rng.random_range(2.0f64..6.0).to_radians();
    Rotation3::new(Vector3::from(axis) * angle)
}

/// `rig` with each view's extrinsics moved (and, if asked, its focal lengths and principal
/// point).
fn hide(rig: &Rig, rng: &mut ChaCha8Rng, intrinsics: bool) -> Rig {
    let mut hidden = rig.clone();
    for cam in &mut hidden.cameras {
        let e = &mut cam.extrinsics;
        e.rotation_vector_rad = (small_turn(rng) * e.rotation()).scaled_axis().into();
        for x in &mut e.position_m {
            *x += rng.random_range(-0.05..0.05);
        }
        if intrinsics {
            for (name, v) in cam.lens.parameters_mut() {
                match name {
                    "fx" | "fy" => *v *= 1.0 + rng.random_range(-0.08..0.08),
                    "cx" | "cy" => *v += rng.random_range(-15.0..15.0),
                    _ => {}
                }
            }
        }
    }
    hidden
}

/// Points along UAV flights: straight or gently turning, 2–10 m/s, sampled at 10 Hz, kept
/// while 5–60 m away and at least 3° above the horizon.
fn flights(rng: &mut ChaCha8Rng, count: usize) -> Vec<Point> {
    let mut points = Vec::new();
    while points.len() < count {
        let az = rng.random_range(0.0..std::f64::consts::TAU);
        let el = rng.random_range(10.0f64..85.0).to_radians();
        let range = rng.random_range(8.0..55.0);
        let mut p = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * range;
        let heading = rng.random_range(0.0..std::f64::consts::TAU);
        let speed = rng.random_range(2.0..10.0);
        let mut v = Vector3::new(heading.cos() * speed, heading.sin() * speed, 0.0);
        v.z = rng.random_range(-1.0..1.0);
        let rate = rng.random_range(-0.2..0.2) * 0.1;
        for _ in 0..150 {
            p += v * 0.1;
            v = Rotation3::new(Vector3::z() * rate) * v;
            let r = p.norm();
            if (5.0..=60.0).contains(&r) && p.z / r > 3f64.to_radians().sin() {
                points.push(Point::from(p));
            }
        }
    }
    points.truncate(count);
    points
}

/// Detections of the points in every view of the hidden rig: 10 % missed, 20 % wrong (half a
/// random pixel of the view, half where the other view sees the point), the rest with
/// σ = 1 px of noise.
fn detect(hidden: &Rig, points: &[Point], rng: &mut ChaCha8Rng) -> Vec<Correspondence> {
    let noise = Normal::new(0.0, 1.0).unwrap();
    let mut out = Vec::new();
    for p in points {
        for (view, cam) in hidden.cameras.iter().enumerate() {
            let Some(truth) = cam.project(p) else {
                continue;
            };
            if rng.random_bool(0.1) {
                continue;
            }
            let x0 = f64::from(cam.offset_x);
            let pixel = if rng.random_bool(0.2) {
                let other = &hidden.cameras[1 - view];
                match other.project(p).filter(|_| rng.random_bool(0.5)) {
                    Some(q) => Pixel {
                        u: q.u - f64::from(other.offset_x) + x0,
                        v: q.v,
                    },
                    None => Pixel {
                        u: x0 + rng.random_range(0.0..f64::from(cam.width) - 1.0),
                        v: rng.random_range(0.0..f64::from(cam.height) - 1.0),
                    },
                }
            } else {
                Pixel {
                    u: truth.u + noise.sample(rng),
                    v: truth.v + noise.sample(rng),
                }
            };
            out.push(Correspondence {
                view,
                point: *p,
                pixel,
                weight: None,
            });
        }
    }
    out
}

fn omni_lens() -> Lens {
    Lens::OmniRadtan {
        xi: 1.6,
        fx: 780.0,
        fy: 777.0,
        cx: 640.3,
        cy: 478.9,
        k1: -0.12,
        k2: 0.03,
        p1: 2e-4,
        p2: -1e-4,
    }
}

/// The default rig with the omni lens given as a user's intrinsics.
fn omni_rig() -> Rig {
    let mut rig = Rig::mmaud_default();
    for cam in &mut rig.cameras {
        cam.lens = omni_lens();
    }
    rig
}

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

#[test]
fn degenerate_data_say_why() {
    let rig = Rig::mmaud_default();
    let around = |centre: Vector3<f64>, a: Vector3<f64>, b: Vector3<f64>, n: usize| -> Vec<Point> {
        (0..n)
            .map(|i| {
                let s = i as f64 / n as f64 - 0.5;
                let t = ((i * 7919) % n) as f64 / n as f64 - 0.5;
                Point::from(centre + a * s + b * t)
            })
            .collect()
    };
    let fit = |points: &[Point], free: Option<Free>| {
        let options = FitOptions {
            free,
            ..FitOptions::default()
        };
        fit_view(&rig, 0, &exact(&rig, points), &options).unwrap_err()
    };
    // Hovering in one spot 40 m away: the rays are nearly one.
    let hover = around(
        Vector3::new(20.0, 5.0, 34.0),
        Vector3::x() * 0.5,
        Vector3::y() * 0.5,
        80,
    );
    let e = fit(&hover, Some(Free::EXTRINSICS));
    assert!(
        matches!(e, EstimateError::Degenerate { view: 0, .. }),
        "{e}"
    );
    assert!(
        e.to_string().contains("collinear") && e.to_string().contains("left"),
        "{e}"
    );
    // A patch of sky some 12° across: enough for the rotation, not for focal and centre.
    let patch = around(
        Vector3::new(10.0, 5.0, 30.0),
        Vector3::x() * 6.0,
        Vector3::y() * 6.0,
        80,
    );
    assert!(fit_view(
        &rig,
        0,
        &exact(&rig, &patch),
        &FitOptions {
            free: Some(Free::EXTRINSICS),
            ..FitOptions::default()
        }
    )
    .is_ok());
    let e = fit(&patch, None);
    assert!(e.to_string().contains("small part of the view"), "{e}");
    // Straight across overhead: a line through the image.
    let line = around(
        Vector3::new(0.0, 0.0, 20.0),
        Vector3::x() * 60.0,
        Vector3::y() * 0.01,
        80,
    );
    let e = fit(&line, None);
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
