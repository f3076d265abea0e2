//! The radar stage: ghosts, static clutter, repeats, merging.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_core::{Point, Sensor, Stamped, Timestamp};
use mmuav_detect::{radar_candidates, GroundMap, RadarConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const GROUND: f64 = -1.5;

/// 40 radar clouds at 15 Hz: a UAV (2 noisy points) flying, its multipath ghost mirrored
/// below the ground, a static clutter point every cloud, random clutter, each cloud repeated
/// once by the driver.
fn clouds() -> (Vec<Stamped<Vec<Point>>>, Vec<Point>) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut out = Vec::new();
    let mut truth = Vec::new();
    for k in 0..40 {
        let uav = Point::new(-20.0 + 0.5 * k as f64, 15.0, 8.0);
        truth.push(uav);
        let mut v = Vec::new();
        for _ in 0..2 {
            v.push(
                uav + mmuav_core::Vec3::new(
                    rng.random_range(-0.2..0.2),
                    rng.random_range(-0.2..0.2),
                    rng.random_range(-0.2..0.2),
                ),
            );
        }
        // ghost: mirror about the ground plane
        v.push(Point::new(uav.x, uav.y, 2.0 * GROUND - uav.z));
        // static clutter (a lamp post head) with radar noise
        v.push(Point::new(
            30.0 + rng.random_range(-0.2..0.2),
            -5.0 + rng.random_range(-0.2..0.2),
            3.0 + rng.random_range(-0.1..0.1),
        ));
        // random clutter
        v.push(Point::new(
            rng.random_range(-60.0..60.0),
            rng.random_range(-60.0..60.0),
            rng.random_range(0.0..20.0),
        ));
        let t = 1_706_255_621_000_000 + k * 133_333;
        out.push(Stamped::new(Timestamp::from_micros(t), v.clone()));
        out.push(Stamped::new(Timestamp::from_micros(t + 66_666), v));
    }
    (out, truth)
}

#[test]
fn ghosts_static_clutter_and_repeats_are_dropped() {
    let (frames, truth) = clouds();
    let ground = GroundMap::flat(GROUND);
    let (cands, stats) = radar_candidates(&frames, &RadarConfig::default(), Some(&ground)).unwrap();
    assert_eq!(stats.frames, 80);
    assert_eq!(stats.distinct_frames, 40, "every second cloud is a repeat");
    assert_eq!(stats.ghosts, 40);
    assert!(stats.static_points >= 38, "static {}", stats.static_points);
    assert!(cands.iter().all(|c| c.sensor == Sensor::Radar));
    // No ghost, no clutter at the lamp post.
    assert!(cands.iter().all(|c| c.centroid.z > GROUND));
    assert!(!cands
        .iter()
        .any(|c| (c.centroid - Point::new(30.0, -5.0, 3.0)).norm() < 1.5));
    // The UAV: one merged candidate per distinct cloud, at that cloud's first time.
    for (k, uav) in truth.iter().enumerate() {
        let t = frames[2 * k].t;
        let here: Vec<_> = cands
            .iter()
            .filter(|c| c.t == t && (c.centroid - uav).norm() < 0.5)
            .collect();
        assert_eq!(here.len(), 1, "cloud {k}");
        assert_eq!(here[0].points.len(), 2, "the UAV's two returns merge");
        assert!(!cands.iter().any(|c| c.t == frames[2 * k + 1].t));
        // sequence over neighbouring distinct clouds, holding the UAV near its centroid
        let seq = &here[0].seq;
        assert!(seq.len() >= 4 && seq.len() <= 7);
        assert!(seq.times.windows(2).all(|w| w[0] < w[1]));
        assert!(seq.frames.iter().all(|f| !f.is_empty()));
    }
}

#[test]
fn without_the_static_map_the_clutter_stays() {
    let (frames, _) = clouds();
    let cfg = RadarConfig {
        static_map: None,
        ..RadarConfig::default()
    };
    let (cands, stats) = radar_candidates(&frames, &cfg, Some(&GroundMap::flat(GROUND))).unwrap();
    assert_eq!(stats.static_points, 0);
    let lamp = cands
        .iter()
        .filter(|c| (c.centroid - Point::new(30.0, -5.0, 3.0)).norm() < 1.0)
        .count();
    assert_eq!(lamp, 40);
    // Deterministic.
    let (again, _) = radar_candidates(&frames, &cfg, Some(&GroundMap::flat(GROUND))).unwrap();
    assert_eq!(cands, again);
}

#[test]
fn empty_and_invalid_input() {
    let (c, s) = radar_candidates(&[], &RadarConfig::default(), None).unwrap();
    assert!(c.is_empty() && s.frames == 0);
    let frames = vec![
        Stamped::new(
            Timestamp::from_micros(0),
            vec![Point::new(f64::NAN, 1.0, 1.0)],
        ),
        Stamped::new(Timestamp::from_micros(1), vec![]),
    ];
    let (c, _) = radar_candidates(&frames, &RadarConfig::default(), None).unwrap();
    assert!(c.is_empty());
    let bad = RadarConfig {
        merge_radius_m: 0.0,
        ..RadarConfig::default()
    };
    assert!(radar_candidates(&frames, &bad, None).is_err());
}

/// Far away one target's returns lie metres apart across the line of sight (1.5 deg of
/// angular noise is 3 m at 120 m): they merge into one candidate, while two targets far apart
/// at the same range, and two returns 2 m apart near the rig, stay separate.
#[test]
fn merging_reach_grows_with_range() {
    let t = Timestamp::from_micros(1_706_255_621_000_000);
    let far = Point::new(-100.0, 60.0, 30.0);
    let across = mmuav_core::Vec3::new(0.6, 1.0, 0.0).normalize();
    let cloud = vec![
        far + across * 3.0,
        far - across * 2.5,
        far + mmuav_core::Vec3::new(0.0, 0.0, 3.2),
        // another target 30 m away at the same range
        Point::new(-60.0, 100.0, 30.0),
        // two returns 2 m apart, 10 m from the rig
        Point::new(8.0, 6.0, 1.0),
        Point::new(8.0, 8.0, 1.0),
    ];
    let cfg = RadarConfig {
        static_map: None,
        ..RadarConfig::default()
    };
    let (cands, _) = radar_candidates(
        &[Stamped::new(t, cloud.clone())],
        &cfg,
        Some(&GroundMap::flat(GROUND)),
    )
    .unwrap();
    let mut sizes: Vec<usize> = cands.iter().map(|c| c.points.len()).collect();
    sizes.sort_unstable();
    assert_eq!(sizes, vec![1, 1, 1, 3], "{cands:?}");
    let merged = cands.iter().find(|c| c.points.len() == 3).unwrap();
    let mean = Point::from((cloud[0].coords + cloud[1].coords + cloud[2].coords) / 3.0);
    assert!((merged.centroid - mean).norm() < 1e-9);

    // Without the range term the far returns stay apart, as before.
    let fixed = RadarConfig {
        merge_per_m: 0.0,
        ..cfg
    };
    let (cands, _) = radar_candidates(
        &[Stamped::new(t, cloud)],
        &fixed,
        Some(&GroundMap::flat(GROUND)),
    )
    .unwrap();
    assert_eq!(cands.len(), 6);
}
