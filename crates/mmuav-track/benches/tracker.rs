//! The tracker on a scan of dense clutter: 2000 radar returns spread over the radar's sector
//! out to 80 m arrive in one scan while three confirmed tracks (a UAV and two clutter tracks)
//! are alive. The figure is the whole `process` call: 30 warm-up scans of a few detections
//! (microseconds) and the clutter scan.
#![allow(clippy::unwrap_used, clippy::expect_used)] // bench code: a panic is the report

use criterion::{criterion_group, criterion_main, Criterion};
use mmuav_core::{Detection, Point, Sensor, Timestamp};
use mmuav_track::{Tracker, TrackerConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn det(t_us: i64, p: Point, sensor: Sensor) -> Detection {
    Detection {
        t: Timestamp::from_micros(t_us),
        position: p,
        sensor,
        score: 0.9,
        n_points: 1,
    }
}

/// 30 scans of three targets 100 ms apart, then one scan of `clutter` radar returns.
fn scenario(clutter: usize) -> Vec<Detection> {
    let mut rng = ChaCha8Rng::seed_from_u64(2000);
    let mut dets = Vec::new();
    for k in 0..30i64 {
        let s = k as f64 * 0.1;
        let t = k * 100_000;
        dets.push(det(
            t,
            Point::new(-20.0 + 2.0 * s, 5.0, 10.0),
            Sensor::Lidar360,
        ));
        dets.push(det(t, Point::new(-35.0, -8.0, 2.0), Sensor::Radar));
        dets.push(det(t, Point::new(-50.0, 20.0 - s, 3.0), Sensor::Radar));
    }
    let t = 30 * 100_000;
    for _ in 0..clutter {
        let az = std::f64::consts::PI + rng.random_range(-1.05..1.05);
        let el = rng.random_range(0.0..0.5f64);
        let r = rng.random_range(1.0..80.0);
        let p = Point::new(
            r * el.cos() * az.cos(),
            r * el.cos() * az.sin(),
            r * el.sin(),
        );
        dets.push(det(t, p, Sensor::Radar));
    }
    dets
}

fn bench(c: &mut Criterion) {
    let dets = scenario(2000);
    c.bench_function(
        "tracker: 3 tracks, then a scan of 2000 clutter returns",
        |b| {
            b.iter(|| {
                let mut tr = Tracker::new(TrackerConfig::default()).unwrap();
                tr.process(&dets).unwrap();
                tr.into_tracks().len()
            })
        },
    );
    let quiet = scenario(0);
    c.bench_function("tracker: the same 30 scans without the clutter scan", |b| {
        b.iter(|| {
            let mut tr = Tracker::new(TrackerConfig::default()).unwrap();
            tr.process(&quiet).unwrap();
            tr.into_tracks().len()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
