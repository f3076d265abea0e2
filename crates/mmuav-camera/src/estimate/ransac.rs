//! The rotation start: RANSAC over three correspondences at a time.
//!
//! Each correspondence gives two unit directions: towards the point from the camera's initial
//! centre, in rig axes, and the ray of the observed pixel through the initial lens, in camera
//! axes. With points metres to tens of metres away the rotation alone carries them onto each
//! other, up to the errors of the initial intrinsics and centre, so three of them fix it
//! (the least-squares rotation of a few direction pairs, by SVD) and the one that the most
//! correspondences agree with (truncated quadratic score) wins. The winner is then re-solved
//! on all that agree with it, twice.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::model::{Model, Obs};

/// A direction pair: the point's direction in rig axes, the pixel's ray in camera axes, the
/// weight, and the index into the view's correspondences.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pair {
    a: Vector3<f64>,
    b: Vector3<f64>,
    w: f64,
    i: usize,
}

/// The pairs of the correspondences whose pixel the initial lens can unproject.
pub(super) fn pairs(obs: &[Obs], start: &Model) -> Vec<Pair> {
    obs.iter()
        .enumerate()
        .filter_map(|(i, o)| {
            let a = (o.p - start.pos).try_normalize(1e-9)?;
            let b = start.lens.unproject(o.px)?;
            Some(Pair { a, b, w: o.w, i })
        })
        .collect()
}

/// The best rotation and the correspondences (view indices) within `tolerance_rad` of it;
/// `None` with fewer than three pairs or when no sample spans two directions 1° apart.
pub(super) fn rotation(
    pairs: &[Pair],
    iterations: usize,
    tolerance_rad: f64,
    rng: &mut ChaCha8Rng,
) -> Option<(Rotation3<f64>, Vec<usize>)> {
    let n = pairs.len();
    if n < 3 {
        return None;
    }
    // Squared chord of the tolerance angle.
    let t2 = (2.0 * (0.5 * tolerance_rad).sin()).powi(2);
    let min_cross = 1f64.to_radians().sin();
    let mut best: Option<(f64, Rotation3<f64>)> = None;
    for _ in 0..iterations {
        let s = sample3(rng, n);
        let sample = s.map(|k| pairs.get(k).copied());
        let [Some(p0), Some(p1), Some(p2)] = sample else {
            continue;
        };
        let spread = [(p0, p1), (p0, p2), (p1, p2)]
            .iter()
            .map(|(x, y)| x.a.cross(&y.a).norm())
            .fold(0.0, f64::max);
        if spread < min_cross {
            continue;
        }
        let Some(r) = kabsch(&[p0, p1, p2], false) else {
            continue;
        };
        let score: f64 = pairs
            .iter()
            .map(|p| (p.b - r * p.a).norm_squared().min(t2))
            .sum();
        if best.as_ref().is_none_or(|(b, _)| score < *b) {
            best = Some((score, r));
        }
    }
    let (_, mut r) = best?;
    let agree = |r: &Rotation3<f64>| -> Vec<Pair> {
        pairs
            .iter()
            .filter(|p| (p.b - r * p.a).norm_squared() < t2)
            .copied()
            .collect()
    };
    for _ in 0..2 {
        match kabsch(&agree(&r), true) {
            Some(better) => r = better,
            None => break,
        }
    }
    let inliers = agree(&r).iter().map(|p| p.i).collect();
    Some((r, inliers))
}

/// Three distinct indices below `n` (n ≥ 3).
fn sample3(rng: &mut ChaCha8Rng, n: usize) -> [usize; 3] {
    let a = rng.random_range(0..n);
    let mut b = rng.random_range(0..n - 1);
    if b >= a {
        b += 1;
    }
    let (lo, hi) = (a.min(b), a.max(b));
    let mut c = rng.random_range(0..n - 2);
    if c >= lo {
        c += 1;
    }
    if c >= hi {
        c += 1;
    }
    [a, b, c]
}

/// The rotation that carries the `a` directions onto the `b` ones best in least squares
/// (Kabsch's SVD solution), weighted or not; `None` for fewer than two pairs or a failed SVD.
fn kabsch(pairs: &[Pair], weighted: bool) -> Option<Rotation3<f64>> {
    if pairs.len() < 2 {
        return None;
    }
    let h: Matrix3<f64> = pairs
        .iter()
        .map(|p| p.b * p.a.transpose() * if weighted { p.w } else { 1.0 })
        .sum();
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let d = (u * v_t).determinant().signum();
    let r = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t;
    // Through a unit quaternion: exactly orthonormal, whatever the rounding of the product.
    r.iter().all(|x| x.is_finite()).then(|| {
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r))
            .to_rotation_matrix()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn samples_are_distinct_and_in_range() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for n in [3, 4, 10] {
            for _ in 0..200 {
                let [a, b, c] = sample3(&mut rng, n);
                assert!(a < n && b < n && c < n);
                assert!(a != b && a != c && b != c, "{a} {b} {c}");
            }
        }
    }

    #[test]
    fn kabsch_recovers_a_known_rotation() {
        let truth = Rotation3::new(Vector3::new(0.3, -0.2, 1.1));
        let dirs = [
            Vector3::new(1.0, 0.0, 0.2),
            Vector3::new(0.0, 1.0, 0.5),
            Vector3::new(-0.3, 0.2, 1.0),
        ];
        let pairs: Vec<Pair> = dirs
            .iter()
            .enumerate()
            .map(|(i, d)| {
                let a = d.normalize();
                Pair {
                    a,
                    b: truth * a,
                    w: 1.0,
                    i,
                }
            })
            .collect();
        let r = kabsch(&pairs, true).unwrap();
        assert!(r.angle_to(&truth) < 1e-12);
    }
}
