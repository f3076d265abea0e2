//! Tracker scenarios: gating, crossing targets, clutter, deletion, multi-sensor fusion, scan
//! formation, the original configuration, selection and stitching.
// Test and tool code: a panic is the report.
#![allow(clippy::unwrap_used, clippy::expect_used)]
// Tests tweak one or two fields of a default config at a time.
#![allow(clippy::field_reassign_with_default)]

mod common;

use common::{det, hit_measurements, noisy, normal, secs};
use mmuav_core::{Detection, Point, Sensor, Timestamp, Vec3};
use mmuav_track::{
    best_track, DeleteReason, Gate, SensorNoise, StepKind, TracePart, Track, TrackError,
    TrackStatus, Tracker, TrackerConfig,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DT: i64 = 100_000; // 10 Hz

fn line(t: f64) -> Point {
    Point::new(2.0 * t, 1.0 * t, 30.0)
}

/// A track's hit at time `t`, if any.
fn hit_at(track: &Track, t: i64) -> Option<Point> {
    track.steps().iter().find_map(|s| match s.kind {
        StepKind::Hit { measurement, .. } if s.t.micros() == t => Some(measurement),
        _ => None,
    })
}

#[test]
fn far_clutter_is_not_associated_by_mahalanobis_gate() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut dets = Vec::new();
    for k in 0..30 {
        let t = k * DT;
        let p = line(t as f64 / 1e6);
        if k == 20 {
            // The target is missed; a clutter return 2 m off appears instead.
            dets.push(det(
                t,
                p + mmuav_core::Vec3::new(0.0, 2.0, 0.0),
                Sensor::Avia,
            ));
        } else {
            dets.push(det(t, noisy(&mut rng, p, 0.05), Sensor::Avia));
        }
    }
    let mut cfg = TrackerConfig::default();
    cfg.sensors.avia = SensorNoise::isotropic(0.05);
    let tracks = mmuav_track::track_detections(cfg, &dets).unwrap();
    let main = tracks.iter().max_by_key(|t| t.hits()).unwrap();
    assert_eq!(main.id().0, 0);
    // Also after the miss: the vague track born from the clutter must not steal the next
    // target detections from the converged track.
    // Also after the miss: the vague track born from the clutter must not steal the next
    // target detections from the converged track.
    assert_eq!(main.hits(), 29, "every target detection, not the clutter");
    assert!(
        hit_at(main, 20 * DT).is_none(),
        "clutter taken by the track"
    );
    assert!(main
        .steps()
        .iter()
        .any(|s| s.t.micros() == 20 * DT && s.kind == StepKind::Miss));
    // The clutter started its own track, which never got confirmed (not kept).
    assert!(tracks
        .iter()
        .all(|t| t.id() == main.id() || !t.is_confirmed()));

    // The original's 3 m Euclidean gate takes the clutter into the track.
    let tracks = mmuav_track::track_detections(TrackerConfig::original(), &dets).unwrap();
    let main = tracks.iter().max_by_key(|t| t.hits()).unwrap();
    assert!(hit_at(main, 20 * DT).is_some());
}

#[test]
fn crossing_targets_keep_their_identities() {
    let dets = common::crossing_detections(5);
    let mut cfg = TrackerConfig::default();
    cfg.sensors.lidar360 = SensorNoise::isotropic(0.05);
    let tracks = mmuav_track::track_detections(cfg, &dets).unwrap();
    common::assert_crossing_identities(&tracks);
}

/// One target on a circle, uniform clutter in a big volume and persistent static clutter.
fn clutter_scene(seed: u64) -> (Vec<Detection>, impl Fn(f64) -> Point, Vec<Point>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let truth = |t: f64| {
        let w = 8.0 / 30.0; // 8 m/s on a 30 m circle
        Point::new(30.0 * (w * t).cos(), 30.0 * (w * t).sin(), 40.0 + 0.5 * t)
    };
    let statics = vec![
        Point::new(60.0, -20.0, 5.0),
        Point::new(-45.0, 35.0, 12.0),
        Point::new(10.0, 80.0, 2.0),
    ];
    let mut dets = Vec::new();
    for k in 0..200 {
        let t = k * DT;
        let mut scan = Vec::new();
        if rng.random_bool(0.9) {
            scan.push(det(
                t,
                noisy(&mut rng, truth(t as f64 / 1e6), 0.1),
                Sensor::Avia,
            ));
        }
        for s in &statics {
            if rng.random_bool(0.95) {
                scan.push(det(t, noisy(&mut rng, *s, 0.1), Sensor::Avia));
            }
        }
        for _ in 0..40 {
            let p = Point::new(
                rng.random_range(-150.0..150.0),
                rng.random_range(-150.0..150.0),
                rng.random_range(0.0..100.0),
            );
            scan.push(det(t, p, Sensor::Avia));
        }
        // A sensor message carries its returns in arbitrary order.
        let n = scan.len();
        for i in (1..n).rev() {
            scan.swap(i, rng.random_range(0..=i));
        }
        dets.extend(scan);
    }
    (dets, truth, statics)
}

#[test]
fn clutter_stays_tentative_and_best_track_is_the_target() {
    let (dets, truth, statics) = clutter_scene(9);
    let cfg = TrackerConfig::default();
    let mut tracker = Tracker::new(cfg.clone()).unwrap();
    tracker.process(&dets).unwrap();
    let started = tracker.stats().tracks_started;
    let tracks = tracker.into_tracks();
    assert!(
        started > 1000,
        "clutter starts many tentative tracks ({started})"
    );

    // Every confirmed track follows the target or a static clutter point: random clutter
    // never gets confirmed.
    let near_truth = |tr: &Track| {
        hit_measurements(tr)
            .iter()
            .all(|(t, p)| (p - truth(secs(*t))).norm() < 1.0)
    };
    let near_static = |tr: &Track| {
        statics.iter().any(|s| {
            hit_measurements(tr)
                .iter()
                .all(|(_, p)| (p - s).norm() < 1.0)
        })
    };
    let confirmed: Vec<&Track> = tracks.iter().filter(|t| t.is_confirmed()).collect();
    for tr in &confirmed {
        assert!(
            near_truth(tr) || near_static(tr),
            "confirmed clutter track {:?} with {} hits",
            tr.id(),
            tr.hits()
        );
    }
    assert!(confirmed.iter().filter(|t| near_static(t)).count() >= 3);

    // The pick is the target, and it holds most of the target's detections.
    let best = best_track(&tracks, &cfg.selection).unwrap();
    assert!(near_truth(best), "best track is not the target");
    assert!(
        best.hits() >= 150,
        "best track has only {} hits",
        best.hits()
    );
    assert_eq!(best.status(), TrackStatus::Confirmed);

    // The static points score as high as the target: only the extent rule rejects them.
    let best_static = confirmed
        .iter()
        .filter(|t| near_static(t))
        .map(|t| t.score())
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(best_static > 0.5 * best.score());

    // Same data through the original's settings: every clutter return is a confirmed track.
    // (The first 5 s are enough and keep the test fast.)
    let first: Vec<Detection> = dets
        .iter()
        .filter(|d| d.t.micros() < 5_000_000)
        .cloned()
        .collect();
    let orig = mmuav_track::track_detections(TrackerConfig::original(), &first).unwrap();
    let orig_confirmed_clutter = orig
        .iter()
        .filter(|t| t.is_confirmed() && !near_truth(t) && !near_static(t))
        .count();
    assert!(orig_confirmed_clutter > 500, "{orig_confirmed_clutter}");
}

#[test]
fn results_are_deterministic() {
    let (dets, _, _) = clutter_scene(21);
    let a = mmuav_track::track_detections(TrackerConfig::default(), &dets).unwrap();
    let b = mmuav_track::track_detections(TrackerConfig::default(), &dets).unwrap();
    assert_eq!(a, b);
}

/// Target for 1 s, then only a far static beacon keeps scans coming.
fn target_then_beacon() -> Vec<Detection> {
    let mut dets = Vec::new();
    for k in 0..150 {
        let t = k * DT;
        if k < 10 {
            dets.push(det(t, line(t as f64 / 1e6), Sensor::Avia));
        }
        dets.push(det(t, Point::new(500.0, 500.0, 10.0), Sensor::Avia));
    }
    dets
}

#[test]
fn deletion_after_consecutive_misses() {
    let mut cfg = TrackerConfig::default();
    cfg.deletion.max_covariance_trace = None;
    cfg.deletion.max_coast_s = None;
    cfg.deletion.max_consecutive_misses = Some(3);
    let tracks = mmuav_track::track_detections(cfg, &target_then_beacon()).unwrap();
    let tr = &tracks[0];
    assert!(tr.is_confirmed());
    let del = tr.deletion().unwrap();
    assert_eq!(del.reason, DeleteReason::ConsecutiveMisses);
    // Last hit at scan 9, misses at 10, 11, 12: deleted at the third.
    assert_eq!(del.t.micros(), 12 * DT);
    assert_eq!(tr.hits(), 10);
    assert_eq!(tr.misses(), 3);
    assert_eq!(tr.steps().len(), 13);
}

#[test]
fn deletion_by_coast_time() {
    let mut cfg = TrackerConfig::default();
    cfg.deletion.max_covariance_trace = None;
    cfg.deletion.max_coast_s = Some(1.0);
    let tracks = mmuav_track::track_detections(cfg, &target_then_beacon()).unwrap();
    let del = tracks[0].deletion().unwrap();
    assert_eq!(del.reason, DeleteReason::CoastTime);
    // Last hit at 0.9 s; first scan more than 1 s later is at 2.0 s.
    assert_eq!(del.t.micros(), 20 * DT);
}

#[test]
fn deletion_by_covariance_growth_in_original() {
    let tracks =
        mmuav_track::track_detections(TrackerConfig::original(), &target_then_beacon()).unwrap();
    let tr = &tracks[0];
    let del = tr.deletion().unwrap();
    assert_eq!(del.reason, DeleteReason::CovarianceTrace);
    let n = tr.steps().len();
    // The step at deletion has trace > 30, the one before does not.
    assert!(tr.steps()[n - 1].filtered.covariance.trace() > 30.0);
    assert!(tr.steps()[n - 2].filtered.covariance.trace() <= 30.0);
    assert_eq!(tr.steps()[n - 1].t, del.t);
    assert!(del.t.micros() > 10 * DT);
}

/// Truth of the fusion test: ~100 m out, moving across the radar's line of sight.
fn far_truth(t: f64) -> Point {
    Point::new(80.0 + 1.0 * t, -30.0 + 5.0 * t, 50.0 + 0.5 * t)
}

fn fusion_detections(seed: u64) -> Vec<Detection> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (sr, sa) = (0.3, 1.5_f64.to_radians());
    let mut dets = Vec::new();
    // Radar at 15 Hz, noise drawn in polar coordinates.
    for k in 0..150 {
        let t = k * 1_000_000 / 15;
        let p = far_truth(t as f64 / 1e6);
        let r = p.coords.norm() + sr * normal(&mut rng);
        let az = p.y.atan2(p.x) + sa * normal(&mut rng);
        let el = p.z.atan2((p.x * p.x + p.y * p.y).sqrt()) + sa * normal(&mut rng);
        let z = Point::new(
            r * el.cos() * az.cos(),
            r * el.cos() * az.sin(),
            r * el.sin(),
        );
        dets.push(det(t, z, Sensor::Radar));
    }
    // Sparse precise lidar: 2 Hz.
    for k in 0..20 {
        let t = k * 500_000;
        dets.push(det(
            t,
            noisy(&mut rng, far_truth(t as f64 / 1e6), 0.05),
            Sensor::Avia,
        ));
    }
    dets.sort_by_key(|d| d.t);
    dets
}

fn rmse_after(track: &Track, from_s: f64) -> f64 {
    let (mut e, mut n) = (0.0, 0.0);
    for s in track.steps() {
        if secs(s.t) >= from_s {
            e += (s.filtered.position() - far_truth(secs(s.t))).norm_squared();
            n += 1.0;
        }
    }
    (e / n).sqrt()
}

#[test]
fn radar_plus_sparse_lidar_beats_radar_alone() {
    let dets = fusion_detections(13);
    let mut cfg = TrackerConfig::default();
    cfg.sensors.avia = SensorNoise::isotropic(0.05);
    let fused = mmuav_track::track_detections(cfg.clone(), &dets).unwrap();
    let mut radar_cfg = cfg.clone();
    radar_cfg.use_sensors = vec![Sensor::Radar];
    let radar = mmuav_track::track_detections(radar_cfg, &dets).unwrap();

    let f = best_track(&fused, &cfg.selection).unwrap();
    let r = best_track(&radar, &cfg.selection).unwrap();
    assert_eq!(
        fused.iter().filter(|t| t.is_confirmed()).count(),
        1,
        "one fused track"
    );
    assert!(f.sensors().contains(Sensor::Radar) && f.sensors().contains(Sensor::Avia));
    assert!(!r.sensors().contains(Sensor::Avia));
    assert!(f.hits() >= 160, "fused track lost detections: {}", f.hits());
    let (ef, er) = (rmse_after(f, 2.0), rmse_after(r, 2.0));
    // Raw radar cross-range error at ~100 m is ~2.6 m.
    assert!(ef < 0.7 * er, "fused {ef} vs radar-only {er}");
    assert!(ef < 1.0, "fused error {ef}");
}

#[test]
fn scans_per_message_and_per_window() {
    let p = Point::new(10.0, 0.0, 20.0);
    let dets = vec![
        det(0, p, Sensor::Avia),
        det(0, p, Sensor::Radar),
        det(20_000, p, Sensor::Lidar360),
        det(100_000, p, Sensor::Avia),
    ];
    let mut t = Tracker::new(TrackerConfig::default()).unwrap();
    t.process(&dets).unwrap();
    assert_eq!(t.stats().scans, 4);
    // Same-time detections of two sensors both update the one track.
    assert_eq!(t.live_tracks().len(), 1);
    assert_eq!(t.live_tracks()[0].hits(), 4);

    let mut cfg = TrackerConfig::default();
    cfg.scans = mmuav_track::ScanPolicy::Window { micros: 50_000 };
    let mut t = Tracker::new(cfg).unwrap();
    t.process(&dets).unwrap();
    assert_eq!(t.stats().scans, 2);

    // Unsorted input is sorted; an older batch and an unsorted explicit scan are errors.
    let mut t = Tracker::new(TrackerConfig::default()).unwrap();
    let mut rev = dets.clone();
    rev.reverse();
    t.process(&rev).unwrap();
    assert_eq!(t.stats().scans, 4);
    assert!(matches!(
        t.process(&dets[..1]),
        Err(TrackError::OutOfOrder { .. })
    ));
    assert_eq!(t.process_scan(&rev), Err(TrackError::UnsortedScan));
}

#[test]
fn original_config_reproduces_documented_settings() {
    let c = TrackerConfig::original();
    assert_eq!(c.motion.q, 0.15);
    let p = Point::new(120.0, -40.0, 35.0);
    for s in Sensor::POINT_CLOUDS {
        assert_eq!(
            c.sensors.for_sensor(s).covariance(&p),
            mmuav_track::MeasMatrix::identity() * 0.001
        );
    }
    assert_eq!(c.gate, Gate::Euclidean { radius: 3.0 });
    assert_eq!(c.deletion.max_covariance_trace, Some(30.0));
    assert_eq!(c.deletion.trace_part, TracePart::Full);
    assert_eq!(c.deletion.max_consecutive_misses, None);
    assert_eq!(c.deletion.max_coast_s, None);
    assert_eq!(
        (c.initiation.confirm_hits, c.initiation.confirm_window),
        (1, 1)
    );
    assert!(!c.initiation.suppress_in_gates);
    assert!(c.use_sensors.contains(&Sensor::Avia) && c.use_sensors.contains(&Sensor::Lidar360));
    assert!(!c.use_sensors.contains(&Sensor::Radar));
    c.validate().unwrap();

    // Behaviour: radar ignored, every unassociated detection is a (confirmed) track.
    let dets = vec![
        det(0, Point::new(0.0, 0.0, 10.0), Sensor::Avia),
        det(0, Point::new(50.0, 0.0, 10.0), Sensor::Avia),
        det(0, Point::new(0.0, 50.0, 10.0), Sensor::Radar),
    ];
    let mut t = Tracker::new(c).unwrap();
    t.process(&dets).unwrap();
    assert_eq!(t.stats().filtered_out, 1);
    assert_eq!(t.live_tracks().len(), 2);
    assert!(t.live_tracks().iter().all(|t| t.is_confirmed()));
}

#[test]
fn config_serde_round_trip_and_partial() {
    for c in [TrackerConfig::default(), TrackerConfig::original()] {
        let s = serde_json::to_string(&c).unwrap();
        let back: TrackerConfig = serde_json::from_str(&s).unwrap();
        assert_eq!(back, c);
    }
    let partial: TrackerConfig = serde_json::from_str(r#"{"motion": {"q": 0.7}}"#).unwrap();
    assert_eq!(partial.motion.q, 0.7);
    assert_eq!(partial.gate, TrackerConfig::default().gate);
    let mut bad = TrackerConfig::default();
    bad.initiation.confirm_window = 1;
    assert!(matches!(
        Tracker::new(bad),
        Err(TrackError::InvalidConfig(_))
    ));
}

#[test]
fn fragments_are_stitched_and_decoys_are_not() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let truth = |t: f64| Point::new(-20.0 + 3.0 * t, 5.0 + 1.0 * t, 25.0 + 0.2 * t);
    let decoy = |t: f64| Point::new(40.0 - 2.0 * t, 60.0, 15.0);
    let mut dets = Vec::new();
    for k in 0..200 {
        let t = k * DT;
        let ts = t as f64 / 1e6;
        if !(80..100).contains(&k) {
            dets.push(det(t, noisy(&mut rng, truth(ts), 0.1), Sensor::Avia));
        }
        if k >= 105 {
            dets.push(det(t, noisy(&mut rng, decoy(ts), 0.1), Sensor::Avia));
        }
        // A static beacon keeps scans coming during the gap.
        dets.push(det(
            t,
            noisy(&mut rng, Point::new(-80.0, -80.0, 3.0), 0.1),
            Sensor::Avia,
        ));
    }
    let cfg = TrackerConfig::default();
    let tracks = mmuav_track::track_detections(cfg.clone(), &dets).unwrap();
    let stitched = common::picker(&cfg)
        .trajectory(&tracks, false)
        .unwrap()
        .unwrap();
    assert_eq!(stitched.track_ids.len(), 2, "{:?}", stitched.track_ids);
    let first = stitched.points.first().unwrap();
    let last = stitched.points.last().unwrap();
    assert_eq!(first.t, Timestamp::from_micros(0));
    assert_eq!(last.t, Timestamp::from_micros(199 * DT));
    assert!(stitched.points.windows(2).all(|w| w[0].t < w[1].t));
    for p in &stitched.points {
        assert!((p.position - truth(secs(p.t))).norm() < 1.0, "{p:?}");
    }
    // Smoothed stitching gives the same fragments and stays close to the truth.
    let smooth = common::picker(&cfg)
        .trajectory(&tracks, true)
        .unwrap()
        .unwrap();
    assert_eq!(smooth.track_ids, stitched.track_ids);
    assert_eq!(smooth.points.len(), stitched.points.len());
}

/// A take-off next to the rig: the Mid-360 follows a 1 m/s climb to 5.7 m (0-4.9 s), the UAV
/// then climbs at 6.5 m/s out of its view, and the Avia follows it from 10.4 m up (5.6-9.9 s).
/// The constant-velocity gate keeps the two fragments apart; the reach join (8 m/s times the
/// 0.7 s gap plus 1 m) puts them together. A bird that the Avia follows from 20 m away over
/// the same time is out of reach.
#[test]
fn a_sharp_climb_is_joined_within_a_uavs_reach() {
    let mut rng = ChaCha8Rng::seed_from_u64(29);
    let climb = |t: f64| Point::new(4.1, -5.6, 5.7 * t / 4.9);
    let fly = |t: f64| {
        Point::new(
            4.1 + 0.9 * (t - 5.6),
            -5.6 + 1.3 * (t - 5.6),
            10.4 + 1.4 * (t - 5.6),
        )
    };
    let bird = |t: f64| Point::new(-12.0 + 1.0 * (t - 5.6), 8.0, 14.0);
    let mut dets = Vec::new();
    for k in 0..100 {
        let t = k * DT;
        let ts = secs_of(t);
        if ts <= 4.9 {
            dets.push(det(t, noisy(&mut rng, climb(ts), 0.05), Sensor::Lidar360));
        } else if ts >= 5.6 {
            dets.push(det(
                t + 10_000,
                noisy(&mut rng, fly(ts), 0.05),
                Sensor::Avia,
            ));
        }
        // A static beacon keeps scans coming during the gap.
        dets.push(det(
            t + 20_000,
            noisy(&mut rng, Point::new(-80.0, -80.0, 3.0), 0.1),
            Sensor::Radar,
        ));
    }
    let birds: Vec<Detection> = (56..100)
        .map(|k| {
            let t = k * DT + 30_000;
            det(t, noisy(&mut rng, bird(secs_of(t)), 0.05), Sensor::Avia)
        })
        .collect();
    // The default selection sets the still beacon aside (it never moves 2 m).
    let mut cfg = TrackerConfig::default();
    let picked = |cfg: &TrackerConfig, dets: &[Detection]| {
        let tracks = mmuav_track::track_detections(cfg.clone(), dets).unwrap();
        common::picker(cfg)
            .trajectory(&tracks, false)
            .unwrap()
            .unwrap()
    };
    let gated = picked(&cfg, &dets);
    assert_eq!(
        gated.track_ids.len(),
        1,
        "the gate alone joins: {:?}",
        gated.track_ids
    );
    cfg.stitching.reach_mps = 8.0;
    cfg.stitching.reach_margin_m = 1.0;
    cfg.stitching.reach_min_score_ratio = 0.2;
    let joined = picked(&cfg, &dets);
    assert_eq!(joined.track_ids.len(), 2, "{:?}", joined.track_ids);
    let first = joined.points.first().unwrap();
    let last = joined.points.last().unwrap();
    assert!(
        secs(first.t) < 0.2 && secs(last.t) > 9.8,
        "{first:?} {last:?}"
    );
    // Only the bird after the Mid-360's fragment: out of reach, never joined.
    let mut with_bird: Vec<Detection> = dets
        .iter()
        .filter(|d| d.sensor != Sensor::Avia)
        .cloned()
        .collect();
    with_bird.extend(birds);
    with_bird.sort_by_key(|d| d.t);
    let alone = picked(&cfg, &with_bird);
    assert_eq!(alone.track_ids.len(), 1, "{:?}", alone.track_ids);
    assert!(alone
        .points
        .iter()
        .all(|p| (p.position - climb(secs(p.t))).norm() < 1.0));
}

/// A lidar target 30 m up at 10 Hz whose detector is sure for 2 s and then doubts (score 0.01)
/// for 3 s: with hysteresis its confirmed track lives on through the doubt; doubtful
/// detections alone start nothing; a doubtful detection of a sensor that never vouched for the
/// track does not extend it.
#[test]
fn score_hysteresis_keeps_confirmed_tracks_only() {
    let truth = |t: f64| Point::new(-4.0, 0.5 + 1.5 * t, 30.0);
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut dets = Vec::new();
    for k in 0..50 {
        let t = k * 100_000;
        let mut d = det(t, noisy(&mut rng, truth(secs_of(t)), 0.05), Sensor::Avia);
        d.score = if k < 20 { 0.99 } else { 0.01 };
        dets.push(d);
    }
    // A doubtful object elsewhere, seen all along.
    for k in 0..50 {
        let t = k * 100_000 + 5_000;
        let mut d = det(
            t,
            noisy(
                &mut rng,
                Point::new(20.0, -10.0 + 0.8 * secs_of(t), 1.0),
                0.05,
            ),
            Sensor::Lidar360,
        );
        d.score = 0.01;
        dets.push(d);
    }
    // Doubtful radar returns on the target (the radar never vouched for it).
    for k in 0..30 {
        let t = 2_000_000 + k * 100_000 + 50_000;
        let mut d = det(t, truth(secs_of(t)), Sensor::Radar);
        d.score = 0.01;
        dets.push(d);
    }
    dets.sort_by_key(|d| d.t);

    let mut cfg = TrackerConfig::default();
    cfg.sensors.avia = SensorNoise::isotropic(0.05);
    cfg.initiation.min_detection_score = 0.5;
    cfg.continuation_min_score = Some(0.0);
    let tracks = mmuav_track::track_detections(cfg.clone(), &dets).unwrap();
    let confirmed: Vec<_> = tracks.iter().filter(|t| t.is_confirmed()).collect();
    assert_eq!(
        confirmed.len(),
        1,
        "only the vouched-for target: {confirmed:?}"
    );
    let t = confirmed[0];
    assert_eq!(t.hits(), 50, "every Avia detection, none of the radar's");
    assert!(!t.sensors().contains(Sensor::Radar));
    assert_eq!(t.trusted(), t.sensors());

    // Without hysteresis (the birth threshold for everything) the track ends with the doubt.
    let mut strict = cfg.clone();
    strict.continuation_min_score = None;
    let kept: Vec<_> = dets.iter().filter(|d| d.score >= 0.5).cloned().collect();
    let tracks = mmuav_track::track_detections(strict, &kept).unwrap();
    assert!(tracks.iter().all(|t| t.hits() <= 20));
}

/// A radar-only track is judged on radar scans only: lidar frames of an unrelated object at
/// 10 Hz between its 2 Hz radar messages must not delete it mid-gap.
#[test]
fn deletion_ignores_scans_of_blind_sensors() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let far = |t: f64| Point::new(-120.0 + 2.0 * t, 40.0, 15.0);
    let mut dets = Vec::new();
    for k in 0..20 {
        let t = k * 500_000;
        dets.push(det(t, noisy(&mut rng, far(secs_of(t)), 1.0), Sensor::Radar));
    }
    for k in 0..100 {
        let t = k * 100_000 + 1_000;
        dets.push(det(
            t,
            noisy(&mut rng, Point::new(5.0, 5.0 + 0.5 * secs_of(t), 0.5), 0.05),
            Sensor::Lidar360,
        ));
    }
    dets.sort_by_key(|d| d.t);
    let tracks = mmuav_track::track_detections(TrackerConfig::default(), &dets).unwrap();
    let radar: Vec<_> = tracks
        .iter()
        .filter(|t| t.is_confirmed() && t.sensors().contains(Sensor::Radar))
        .collect();
    assert_eq!(radar.len(), 1, "{radar:?}");
    assert_eq!(radar[0].hits(), 20);
}

fn secs_of(t_us: i64) -> f64 {
    t_us as f64 / 1e6
}

/// A short fragment 57 m out ends at 0.8 s (clutter the tracker confirmed); a UAV the Avia
/// follows starts 2.5 s later 44 m away. With a motion noise as loose as a far, short
/// fragment's covariance after a gap of seconds, the gate holds the UAV, which would then
/// have flown 17 m/s; the speed cap (12 m/s times the gap plus 3 m) keeps the clutter out.
#[test]
fn no_join_implies_a_flight_faster_than_a_uav() {
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let clutter = |t: f64| Point::new(-56.8 + 7.1 * t, -13.0 + 8.5 * t, 6.1 + 8.9 * t);
    let uav = |t: f64| Point::new(-8.8 + 0.17 * (t - 3.3), -1.0 + 1.0 * (t - 3.3), 25.1);
    let mut dets = Vec::new();
    for k in 0..100 {
        let t = k * DT;
        let ts = secs_of(t);
        if ts <= 0.85 {
            dets.push(det(t, noisy(&mut rng, clutter(ts), 0.1), Sensor::Avia));
        }
        if ts >= 3.3 {
            dets.push(det(
                t + 10_000,
                noisy(&mut rng, uav(ts), 0.05),
                Sensor::Avia,
            ));
        }
        // A static beacon keeps scans coming during the gap.
        dets.push(det(
            t + 20_000,
            noisy(&mut rng, Point::new(-80.0, -80.0, 3.0), 0.1),
            Sensor::Radar,
        ));
    }
    let mut cfg = TrackerConfig::default();
    cfg.stitching.gate = 1e4;
    let picked = |cfg: &TrackerConfig| {
        let tracks = mmuav_track::track_detections(cfg.clone(), &dets).unwrap();
        common::picker(cfg)
            .trajectory(&tracks, false)
            .unwrap()
            .unwrap()
    };
    let loose = picked(&cfg);
    assert_eq!(
        loose.track_ids.len(),
        2,
        "without the cap the loose gate joins the clutter: {:?}",
        loose.track_ids
    );
    cfg.stitching.max_speed_mps = 12.0;
    cfg.stitching.max_speed_margin_m = 3.0;
    let capped = picked(&cfg);
    assert_eq!(capped.track_ids.len(), 1, "{:?}", capped.track_ids);
    assert!(capped
        .points
        .iter()
        .all(|p| (p.position - uav(secs(p.t))).norm() < 1.0));
    // A UAV's own pace across the same gap stays joinable under the cap.
    let near: Vec<Detection> = dets
        .iter()
        .map(|d| {
            let s = secs(d.t);
            let mut d = d.clone();
            if d.sensor == Sensor::Avia && s < 1.0 {
                d.position =
                    uav(3.3) + (d.position - clutter(s)) + Vec3::new(-2.0 * (3.3 - s), 0.0, 0.0);
            }
            d
        })
        .collect();
    let tracks = mmuav_track::track_detections(cfg.clone(), &near).unwrap();
    let joined = common::picker(&cfg)
        .trajectory(&tracks, false)
        .unwrap()
        .unwrap();
    let (first, last) = (
        joined.points.first().unwrap(),
        joined.points.last().unwrap(),
    );
    assert!(
        secs(first.t) < 0.1 && secs(last.t) > 9.8,
        "{:?}: {first:?} {last:?}",
        joined.track_ids
    );
}
