//! Synthetic data for the tests: UAV-like and clutter-like cluster sequences, hemisphere
//! clusters, all from seeded RNGs.
#![allow(dead_code)]

use mmuav_core::features::ClusterSeq;
use mmuav_core::{Point, Timestamp, Vec3};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

pub const FRAMES: usize = 20;
pub const DT_US: i64 = 100_000;

fn times(n: usize) -> Vec<Timestamp> {
    (0..n as i64)
        .map(|i| Timestamp::from_micros(1_700_000_000_000_000 + i * DT_US))
        .collect()
}

fn blob(rng: &mut ChaCha8Rng, c: Point, half: Vec3, n: usize) -> Vec<Point> {
    (0..n)
        .map(|_| {
            Point::new(
                c.x + rng.random_range(-half.x..=half.x),
                c.y + rng.random_range(-half.y..=half.y),
                c.z + rng.random_range(-half.z..=half.z),
            )
        })
        .collect()
}

/// A drone: small, in the sky, moving smoothly; some frames missed.
pub fn uav(rng: &mut ChaCha8Rng) -> ClusterSeq {
    let az = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let r = rng.random_range(8.0..50.0);
    let mut p = Point::new(r * az.cos(), r * az.sin(), rng.random_range(3.0..30.0));
    let speed = rng.random_range(1.0..8.0);
    let head = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let mut v = Vec3::new(
        speed * head.cos(),
        speed * head.sin(),
        rng.random_range(-1.0..1.0),
    );
    let turn = rng.random_range(-0.3..0.3);
    let size = rng.random_range(0.1..0.3);
    let mut frames = Vec::with_capacity(FRAMES);
    for _ in 0..FRAMES {
        if rng.random_bool(0.2) {
            frames.push(Vec::new());
        } else {
            let n = rng.random_range(1..8);
            frames.push(blob(rng, p, Vec3::new(size, size, size * 0.6), n));
        }
        let (s, c) = (turn * 0.1f64).sin_cos();
        v = Vec3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z);
        p += v * 0.1;
    }
    ClusterSeq {
        times: times(FRAMES),
        frames,
    }
}

/// A walker: on the ground, tall, slow.
pub fn walker(rng: &mut ChaCha8Rng) -> ClusterSeq {
    let az = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let r = rng.random_range(3.0..25.0);
    let mut p = Point::new(r * az.cos(), r * az.sin(), -0.65);
    let speed = rng.random_range(0.3..1.8);
    let head = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let v = Vec3::new(speed * head.cos(), speed * head.sin(), 0.0);
    let mut frames = Vec::with_capacity(FRAMES);
    for _ in 0..FRAMES {
        let n = rng.random_range(8..40);
        frames.push(blob(rng, p, Vec3::new(0.3, 0.3, 0.85), n));
        p += v * 0.1;
    }
    ClusterSeq {
        times: times(FRAMES),
        frames,
    }
}

/// A static-ish blob (tree, pole, building edge), possibly above ground.
pub fn static_blob(rng: &mut ChaCha8Rng) -> ClusterSeq {
    let az = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let r = rng.random_range(3.0..60.0);
    let c = Point::new(r * az.cos(), r * az.sin(), rng.random_range(-1.5..6.0));
    let half = Vec3::new(
        rng.random_range(0.4..1.5),
        rng.random_range(0.4..1.5),
        rng.random_range(0.4..1.5),
    );
    let mut frames = Vec::with_capacity(FRAMES);
    for _ in 0..FRAMES {
        let jitter = Vec3::new(
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
        );
        let n = rng.random_range(5..30);
        frames.push(blob(rng, c + jitter, half, n));
    }
    ClusterSeq {
        times: times(FRAMES),
        frames,
    }
}

/// Random single far points: at most one per frame, uncorrelated.
pub fn far_noise(rng: &mut ChaCha8Rng) -> ClusterSeq {
    let mut frames = Vec::with_capacity(FRAMES);
    for _ in 0..FRAMES {
        if rng.random_bool(0.5) {
            let az = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let r = rng.random_range(50.0..100.0);
            frames.push(vec![Point::new(
                r * az.cos(),
                r * az.sin(),
                rng.random_range(-2.0..40.0),
            )]);
        } else {
            frames.push(Vec::new());
        }
    }
    if frames.iter().all(Vec::is_empty) {
        frames[0].push(Point::new(70.0, 0.0, 5.0));
    }
    ClusterSeq {
        times: times(FRAMES),
        frames,
    }
}

/// `n` labelled sequences, about one UAV in four.
pub fn cluster_dataset(seed: u64, n: usize) -> Vec<(ClusterSeq, bool)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|i| match i % 8 {
            0 | 4 => (uav(&mut rng), true),
            1 | 5 => (walker(&mut rng), false),
            2 | 6 => (static_blob(&mut rng), false),
            _ => (far_noise(&mut rng), false),
        })
        .collect()
}

/// A cluster seen from the origin: points on the sensor-facing hemisphere of a sphere of
/// radius r around the true centre. Returns (points, true centre).
pub fn hemisphere_cluster(rng: &mut ChaCha8Rng) -> (Vec<Point>, Point) {
    let az = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let el = rng.random_range(0.1..1.2f64);
    let range = rng.random_range(10.0..60.0);
    let centre = Point::new(
        range * el.cos() * az.cos(),
        range * el.cos() * az.sin(),
        range * el.sin(),
    );
    let radius = rng.random_range(0.3..1.0);
    let towards_sensor = -centre.coords.normalize();
    let n = rng.random_range(6..48);
    let mut pts = Vec::with_capacity(n);
    while pts.len() < n {
        let d = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let len = d.norm();
        if !(0.05..=1.0).contains(&len) {
            continue;
        }
        let d = d / len;
        if d.dot(&towards_sensor) <= 0.0 {
            continue;
        }
        let noise = Vec3::new(
            rng.random_range(-0.01..0.01),
            rng.random_range(-0.01..0.01),
            rng.random_range(-0.01..0.01),
        );
        pts.push(centre + d * radius + noise);
    }
    (pts, centre)
}

pub fn mean(pts: &[Point]) -> Point {
    let s: Vec3 = pts.iter().map(|p| p.coords).sum();
    Point::from(s / pts.len() as f64)
}

/// `n` (points, true centre − mean) samples.
pub fn centre_dataset(seed: u64, n: usize) -> Vec<(Vec<Point>, Vec3)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let (pts, c) = hemisphere_cluster(&mut rng);
            let m = mean(&pts);
            (pts, c - m)
        })
        .collect()
}
