//! The polynomial bias model against known cubic biases.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_core::{Point, Vec3};
use mmuav_learn::{BiasModel, LearnError};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn cubic(p: &Point) -> Vec3 {
    let (x, y, z) = (p.x, p.y, p.z);
    Vec3::new(
        0.3 + 0.01 * x - 0.002 * x * y + 1e-4 * x * x * x,
        -0.1 + 0.02 * z + 3e-4 * y * y * z - 1e-5 * x * y * z,
        0.05 * y - 0.001 * z * z + 2e-5 * z * z * z + 1e-4 * x * x,
    )
}

fn positions(seed: u64, n: usize) -> Vec<Point> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            Point::new(
                rng.random_range(-40.0..40.0),
                rng.random_range(-40.0..40.0),
                rng.random_range(0.0..30.0),
            )
        })
        .collect()
}

#[test]
fn recovers_cubic_exactly_without_noise() {
    let train: Vec<(Point, Vec3)> = positions(1, 400)
        .into_iter()
        .map(|p| (p, cubic(&p)))
        .collect();
    let m = BiasModel::fit(&train).unwrap();
    assert_eq!(m.coef.len(), 20);
    // Inside the training box (outside it the model clamps its input on purpose).
    let inside = |p: &Point| (0..3).all(|a| m.lo[a] <= p[a] && p[a] <= m.hi[a]);
    for p in positions(2, 200).into_iter().filter(inside) {
        let err = (m.predict(p) - cubic(&p)).norm();
        assert!(err < 1e-6, "error {err} at {p}");
    }
}

#[test]
fn approximately_recovers_with_noise() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let sigma = 0.05;
    let train: Vec<(Point, Vec3)> = positions(3, 3000)
        .into_iter()
        .map(|p| {
            let n = Vec3::new(
                rng.random_range(-sigma..sigma),
                rng.random_range(-sigma..sigma),
                rng.random_range(-sigma..sigma),
            );
            (p, cubic(&p) + n)
        })
        .collect();
    let m = BiasModel::fit_with(&train, 1e-6).unwrap();
    let test = positions(4, 500);
    let rms = (test
        .iter()
        .map(|p| (m.predict(*p) - cubic(p)).norm_squared())
        .sum::<f64>()
        / test.len() as f64)
        .sqrt();
    // Noise std per axis is 0.05/sqrt(3) ≈ 0.029; the fit of 20 parameters from 3000 samples
    // must be far better than that.
    assert!(rms < 0.01, "rms {rms}");
}

#[test]
fn zero_bias_predicts_zero() {
    let train: Vec<(Point, Vec3)> = positions(6, 100)
        .into_iter()
        .map(|p| (p, Vec3::zeros()))
        .collect();
    let m = BiasModel::fit(&train).unwrap();
    for p in positions(7, 50) {
        assert!(m.predict(p).norm() < 1e-12);
    }
    assert_eq!(
        BiasModel::zero().predict(Point::new(1.0, 2.0, 3.0)),
        Vec3::zeros()
    );
}

#[test]
fn save_load_and_errors() {
    let dir = tempfile::tempdir().unwrap();
    let train: Vec<(Point, Vec3)> = positions(8, 100)
        .into_iter()
        .map(|p| (p, cubic(&p)))
        .collect();
    let m = BiasModel::fit(&train).unwrap();
    m.save(dir.path()).unwrap();
    let back = BiasModel::load(dir.path()).unwrap();
    assert_eq!(back, m);
    let p = Point::new(3.0, -4.0, 12.0);
    assert_eq!(back.predict(p), m.predict(p));

    let path = dir.path().join("bias.json");
    std::fs::write(&path, b"{ not json").unwrap();
    let e = BiasModel::load(dir.path()).unwrap_err();
    assert!(matches!(e, LearnError::Json { .. }));
    assert!(e.to_string().contains("bias.json"), "{e}");

    let empty = tempfile::tempdir().unwrap();
    let e = BiasModel::load(empty.path()).unwrap_err();
    assert!(matches!(e, LearnError::Io { .. }));
    assert!(e.to_string().contains("bias.json"), "{e}");

    assert!(BiasModel::fit(&[]).is_err());
}

#[test]
fn no_runaway_outside_the_training_box() {
    // Fitted on positions inside the generator's box, the cubic would explode far outside it;
    // inputs are clamped to the box and outputs capped to the largest training bias.
    let pts = positions(3, 400);
    let samples: Vec<(Point, Vec3)> = pts.iter().map(|p| (*p, cubic(p))).collect();
    let max = samples.iter().map(|(_, b)| b.norm()).fold(0.0, f64::max);
    let m = BiasModel::fit(&samples).unwrap();
    let lo = pts.iter().fold([f64::INFINITY; 3], |a, p| {
        [a[0].min(p.x), a[1].min(p.y), a[2].min(p.z)]
    });
    let far = Point::new(lo[0] - 1e4, lo[1] - 1e4, lo[2] - 1e4);
    let edge = Point::new(lo[0], lo[1], lo[2]);
    let (pf, pe) = (m.predict(far), m.predict(edge));
    assert!(pf.norm() <= 1.5 * max + 1e-9, "{} > {max}", pf.norm());
    assert!(
        (pf - pe).norm() < 1e-9,
        "far input evaluates as the box corner"
    );
}
