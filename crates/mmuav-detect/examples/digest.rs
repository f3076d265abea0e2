//! Prints a digest of every candidate (time, sensor, points, centroid, sequence, bit for bit)
//! and of the counts, on the real sample and on the synthetic test scenes: run it before and
//! after a change to check that the outputs are identical.
//!
//! `cargo run --release -p mmuav-detect --example digest`
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

#[path = "../tests/common/mod.rs"]
mod common;

use std::hash::{DefaultHasher, Hash, Hasher};

use mmuav_core::{Point, Stamped};
use mmuav_detect::{detect_candidates, Candidate, DetectConfig, Detections};

fn hash_point(h: &mut DefaultHasher, p: &Point) {
    p.x.to_bits().hash(h);
    p.y.to_bits().hash(h);
    p.z.to_bits().hash(h);
}

fn hash_candidate(h: &mut DefaultHasher, c: &Candidate) {
    c.t.hash(h);
    format!("{:?}", c.sensor).hash(h);
    hash_point(h, &c.centroid);
    c.points.len().hash(h);
    for p in &c.points {
        hash_point(h, p);
    }
    c.seq.times.hash(h);
    c.seq.frames.len().hash(h);
    for f in &c.seq.frames {
        f.len().hash(h);
        for p in f {
            hash_point(h, p);
        }
    }
}

fn digest(d: &Detections) -> u64 {
    let mut h = DefaultHasher::new();
    d.candidates.len().hash(&mut h);
    for c in &d.candidates {
        hash_candidate(&mut h, c);
    }
    let mut s = d.stats;
    s.mid360_us = 0;
    s.avia_us = 0;
    s.radar_us = 0;
    format!("{s:?}").hash(&mut h);
    h.finish()
}

fn report(
    name: &str,
    mid: &[Stamped<Vec<Point>>],
    avia: &[Stamped<Vec<Point>>],
    radar: &[Stamped<Vec<Point>>],
) {
    for (mode, cfg) in [
        ("improved", DetectConfig::default()),
        ("original", DetectConfig::original()),
    ] {
        match detect_candidates(mid, avia, radar, &cfg) {
            Ok(d) => println!(
                "{name} {mode}: {} candidates, digest {:016x}",
                d.candidates.len(),
                digest(&d)
            ),
            Err(e) => println!("{name} {mode}: error {e}"),
        }
    }
}

fn main() {
    match common::real_sensor("lidar_360") {
        Some(mid) => {
            let avia = common::real_sensor("livox_avia").unwrap_or_default();
            let radar = common::real_sensor("radar_enhance_pcl").unwrap_or_default();
            report("real", &mid, &avia, &radar);
        }
        None => println!("real sample missing"),
    }
    for (seed, n_frames, hover_until) in [
        (1, 80, 50),
        (2, 60, 60),
        (3, 30, 10),
        (4, 100, 0),
        (5, 7, 3),
    ] {
        let mut s = common::scene(&common::SceneSpec {
            n_frames,
            hover_until,
            seed,
            hover_base: common::HOVER_BASE,
            hover_shift: None,
        });
        let name = format!("scene{seed}");
        report(&name, &s.frames, &s.frames, &s.frames);
        report(&format!("{name}-midonly"), &s.frames, &[], &[]);
        for f in s.frames.iter_mut() {
            f.value.push(Point::new(f64::NAN, 1.0, 2.0));
            f.value.push(Point::new(0.0, 0.0, 0.0));
            f.value.push(Point::new(1.0, f64::INFINITY, 2.0));
        }
        report(&format!("{name}-nan"), &s.frames, &s.frames, &s.frames);
    }
}
