//! Track coalescence: a radar-born duplicate that drifts onto a lidar-tracked target is merged
//! into the target's track; separate targets and crossing targets are not merged.
// Test and tool code: a panic is the report.
#![allow(clippy::unwrap_used, clippy::expect_used)]
// Tests tweak one or two fields of a default config at a time.
#![allow(clippy::field_reassign_with_default)]

mod common;

use common::{det, noisy, normal, secs};
use mmuav_core::{Detection, Point, Sensor, Timestamp, Vec3};
use mmuav_track::{
    best_track, track_detections, DeleteReason, Deletion, GaussianState, SensorSet, StateMatrix,
    StateVector, StepKind, Track, TrackId, TrackStep, TrackerConfig,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The target: hovers near the rig, drifting slowly (0.3 m/s).
fn target(t: f64) -> Point {
    Point::new(-1.0 + 0.1 * t, -1.0 + 0.3 * t, 1.7 + 0.02 * (2.0 * t).sin())
}

/// A radar return of `p` with polar noise (0.3 m range, 1.5 deg angles), radar at the origin.
fn radar_return(rng: &mut ChaCha8Rng, p: Point) -> Point {
    let (sr, sa) = (0.3, 1.5_f64.to_radians());
    let r = p.coords.norm() + sr * normal(rng);
    let az = p.y.atan2(p.x) + sa * normal(rng);
    let el = p.z.atan2((p.x * p.x + p.y * p.y).sqrt()) + sa * normal(rng);
    Point::new(
        r * el.cos() * az.cos(),
        r * el.cos() * az.sin(),
        r * el.sin(),
    )
}

const END_S: f64 = 8.0;

/// Two lidars at 10 Hz (Avia 14 ms after the Mid-360), precise; a radar at 15 Hz whose
/// returns sit 2.6 m above the target for 1 s (from 1.2 s), then move onto it within 1 s and
/// stay on it (radar noise) until the end.
fn duplicate_scene(seed: u64) -> Vec<Detection> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut dets = Vec::new();
    for k in 0..(END_S * 10.0) as i64 {
        let t = k * 100_000;
        let p = target(t as f64 / 1e6);
        dets.push(det(t, noisy(&mut rng, p, 0.03), Sensor::Lidar360));
        let ta = t + 14_000;
        let pa = target(ta as f64 / 1e6);
        dets.push(det(ta, noisy(&mut rng, pa, 0.05), Sensor::Avia));
    }
    let offset = Vec3::new(0.8, 0.9, 2.6);
    for k in 0..(END_S * 15.0) as i64 {
        let t = k * 1_000_000 / 15 + 11_000;
        let ts = t as f64 / 1e6;
        if ts < 1.2 {
            continue;
        }
        // 1 for t <= 2.2 s, 0 from 3.2 s.
        let w = (3.2 - ts).clamp(0.0, 1.0);
        let p = target(ts) + offset * w;
        dets.push(det(t, radar_return(&mut rng, p), Sensor::Radar));
    }
    dets.sort_by_key(|d| (d.t, d.sensor));
    dets
}

/// The lidar detections per track id that took them.
fn lidar_owners(tracks: &[Track]) -> Vec<(TrackId, usize)> {
    let mut v: Vec<(TrackId, usize)> = tracks
        .iter()
        .map(|t| {
            let n = t
                .steps()
                .iter()
                .filter(
                    |s| matches!(s.kind, StepKind::Hit { sensor, .. } if sensor != Sensor::Radar),
                )
                .count();
            (t.id(), n)
        })
        .collect();
    v.sort_by_key(|&(id, n)| (std::cmp::Reverse(n), id));
    v
}

#[test]
fn radar_duplicate_is_merged_into_the_lidar_track() {
    for seed in [1, 2, 3, 4] {
        let dets = duplicate_scene(seed);
        let n_lidar = dets.iter().filter(|d| d.sensor != Sensor::Radar).count();
        let cfg = TrackerConfig::default();
        let tracks = track_detections(cfg.clone(), &dets).unwrap();

        // One track holds (almost) every lidar detection, for the whole time.
        let owners = lidar_owners(&tracks);
        let (main_id, main_n) = owners[0];
        assert!(
            main_n as f64 >= 0.95 * n_lidar as f64,
            "seed {seed}: best track holds {main_n} of {n_lidar} lidar detections: {owners:?}"
        );
        let main = tracks.iter().find(|t| t.id() == main_id).unwrap();
        assert!(main.is_confirmed() && main.is_alive(), "seed {seed}");
        assert!(secs(main.start_time().unwrap()) < 0.05);

        // The radar-born duplicate was merged into it, after it reached the target.
        let merged: Vec<&Track> = tracks.iter().filter(|t| t.is_merged()).collect();
        assert!(!merged.is_empty(), "seed {seed}: no merge");
        for m in &merged {
            let del = m.deletion().unwrap();
            assert_eq!(
                del.reason,
                DeleteReason::Merged { into: main_id },
                "seed {seed}"
            );
            assert!(m.start_time().unwrap() > main.start_time().unwrap());
            assert!(secs(del.t) > 2.0, "seed {seed}: merged at {}", secs(del.t));
        }
        // No other confirmed track is alive at the end.
        let alive: Vec<TrackId> = tracks
            .iter()
            .filter(|t| t.is_confirmed() && t.is_alive())
            .map(|t| t.id())
            .collect();
        assert_eq!(alive, vec![main_id], "seed {seed}");

        // The pick and the trajectory: the lidar track, right over the whole span.
        assert_eq!(best_track(&tracks, &cfg.selection).unwrap().id(), main_id);
        let traj = common::picker(&cfg)
            .trajectory(&tracks, false)
            .unwrap()
            .unwrap();
        assert_eq!(traj.track_ids[0], main_id);
        let first = secs(traj.points[0].t);
        let last = secs(traj.points.last().unwrap().t);
        assert!(first < 0.05 && last > END_S - 0.2, "{first}..{last}");
        let se: f64 = traj
            .points
            .iter()
            .map(|p| (p.position - target(secs(p.t))).norm_squared())
            .sum();
        let rms = (se / traj.points.len() as f64).sqrt();
        assert!(rms < 0.3, "seed {seed}: trajectory rms {rms}");
    }
}

#[test]
fn without_merging_the_duplicate_lives_on() {
    // The same data with coalescence off: the duplicate is never deleted as merged (this is
    // what the merger is for; the test pins that `merging.enabled = false` switches it off).
    let dets = duplicate_scene(1);
    let mut cfg = TrackerConfig::default();
    cfg.merging.enabled = false;
    let tracks = track_detections(cfg, &dets).unwrap();
    assert!(tracks.iter().all(|t| !t.is_merged()));
    assert!(TrackerConfig::original().merging == mmuav_track::MergeConfig::disabled());
}

#[test]
fn separate_targets_three_metres_apart_are_not_merged() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let b = |t: f64| target(t) + Vec3::new(3.0, 0.0, 0.0);
    let mut dets = Vec::new();
    for k in 0..80 {
        let t = k * 100_000;
        let ts = t as f64 / 1e6;
        dets.push(det(t, noisy(&mut rng, target(ts), 0.05), Sensor::Lidar360));
        dets.push(det(t, noisy(&mut rng, b(ts), 0.05), Sensor::Lidar360));
        if k % 2 == 0 {
            // Coarse radar returns of both, between the two.
            let tr = t + 30_000;
            let trs = tr as f64 / 1e6;
            dets.push(det(tr, radar_return(&mut rng, target(trs)), Sensor::Radar));
            dets.push(det(tr, radar_return(&mut rng, b(trs)), Sensor::Radar));
        }
    }
    dets.sort_by_key(|d| (d.t, d.sensor));
    let tracks = track_detections(TrackerConfig::default(), &dets).unwrap();
    assert!(tracks.iter().all(|t| !t.is_merged()));
    let alive: Vec<&Track> = tracks
        .iter()
        .filter(|t| t.is_confirmed() && t.is_alive())
        .collect();
    assert_eq!(alive.len(), 2);
    for t in alive {
        assert!(t.hits() >= 75, "{:?} has {} hits", t.id(), t.hits());
    }
}

/// The real sample's failure, as tracks: the target passed a static radar reflector that
/// started answering just after, 0.3 m off, and pulled the lidar track (0) off the target
/// onto itself; a track (2) born from a radar return 2.6 m above coasted with a large
/// covariance, took the target's next lidar detections and kept them to the end. Track 2 is
/// the pick, but its first 1.6 s are at the wrong place.
fn hijacked_tracks() -> Vec<Track> {
    let truth = |t: f64| Point::new(-1.3, -0.6 + 0.3 * t, 1.75);
    let reflector = Point::new(-1.4, -0.1, 1.72);
    let high = Point::new(-0.2, -0.1, 4.35);
    let state = |t_us: i64, p: Point, var: f64| {
        let mut mean = StateVector::zeros();
        mean.fixed_rows_mut::<3>(0).copy_from(&p.coords);
        GaussianState::new(
            Timestamp::from_micros(t_us),
            mean,
            StateMatrix::identity() * var,
        )
    };
    let step = |t_us: i64, p: Point, var: f64, sensor: Option<Sensor>| TrackStep {
        t: Timestamp::from_micros(t_us),
        kind: match sensor {
            Some(sensor) => StepKind::Hit {
                sensor,
                measurement: p,
                detection_score: 1.0,
                mahalanobis_sq: 1.0,
            },
            None => StepKind::Miss,
        },
        predicted: Some(state(t_us, p, 2.0 * var)),
        filtered: state(t_us, p, var),
    };
    let track = |id: u64, steps: Vec<TrackStep>, score: f64, deleted: Option<Deletion>| {
        let confirmed_at = Some(steps[2].t);
        Track::from_history(TrackId(id), steps, score, confirmed_at, deleted).unwrap()
    };
    let mut a = Vec::new();
    for k in 0..=28 {
        let t = k * 100_000;
        a.push(step(
            t,
            truth(t as f64 / 1e6),
            0.004,
            Some(Sensor::Lidar360),
        ));
    }
    for k in 0..6 {
        let t = 2_850_000 + k * 66_667;
        a.push(step(t, reflector, 0.004, Some(Sensor::Radar)));
    }
    for k in 33..=48 {
        a.push(step(k * 100_000, reflector, 0.01 * (k - 31) as f64, None));
    }
    let mut b = Vec::new();
    for k in 0..3 {
        b.push(step(
            1_210_000 + k * 67_000,
            high,
            0.08,
            Some(Sensor::Radar),
        ));
    }
    for k in 14..=28 {
        b.push(step(k * 100_000, high, 0.1 * (k - 12) as f64, None));
    }
    // The first lidar hit lands on the target with a still large covariance.
    b.push(step(2_850_000, truth(2.85), 0.03, Some(Sensor::Avia)));
    for k in 29..=80 {
        let t = k * 100_000 + 14_000;
        b.push(step(
            t,
            truth(t as f64 / 1e6),
            0.004,
            Some(Sensor::Lidar360),
        ));
    }
    let deleted = Deletion {
        t: Timestamp::from_micros(4_800_000),
        reason: DeleteReason::CoastTime,
    };
    vec![track(0, a, 880.0, Some(deleted)), track(2, b, 900.0, None)]
}

#[test]
fn stitching_replaces_an_unsupported_head_by_the_lidar_track() {
    let truth = |t: f64| Point::new(-1.3, -0.6 + 0.3 * t, 1.75);
    let tracks = hijacked_tracks();
    let cfg = TrackerConfig::default();
    assert_eq!(
        best_track(&tracks, &cfg.selection).unwrap().id(),
        TrackId(2)
    );
    for smooth in [false, true] {
        let traj = common::picker(&cfg)
            .trajectory(&tracks, smooth)
            .unwrap()
            .unwrap();
        assert_eq!(
            traj.track_ids,
            vec![TrackId(0), TrackId(2)],
            "smooth {smooth}"
        );
        assert!(traj.points.windows(2).all(|w| w[0].t < w[1].t));
        assert_eq!(secs(traj.points[0].t), 0.0);
        assert!(secs(traj.points.last().unwrap().t) > 8.0);
        // Track 0 up to its last lidar hit, track 2 from its first one: no reflector, no
        // high radar return, every point on the target.
        for p in &traj.points {
            let e = (p.position - truth(secs(p.t))).norm();
            assert!(e < 0.05, "smooth {smooth}: {:.3} s off by {e}", secs(p.t));
        }
    }
    // Without anchor sensors fragments never overlap: the pick alone, wrong at its start.
    let mut old = cfg.clone();
    old.stitching.anchor_sensors = SensorSet::EMPTY;
    let traj = common::picker(&old)
        .trajectory(&tracks, false)
        .unwrap()
        .unwrap();
    assert_eq!(traj.track_ids, vec![TrackId(2)]);
    assert!(traj.points[0].position.z > 4.0);
}
