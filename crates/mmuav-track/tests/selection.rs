//! The picker's fixed-reflector rule: a still radar-only track gives way to a moving track a
//! lidar saw, else to a long moving radar-only track, and to nothing else (a far UAV hovering
//! in the radar's view looks the same as a reflector; a short radar clutter track or a lidar
//! track that never moved is no better a guess).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

use mmuav_core::{Point, Sensor, Timestamp};
use mmuav_track::{
    best_track, GaussianState, SelectionConfig, StateMatrix, StateVector, StepKind, Track, TrackId,
    TrackStep,
};

/// A confirmed track of `n` hits by `sensor`, 100 ms apart, at `at(k)`, with `score`.
fn track(id: u64, sensor: Sensor, n: usize, score: f64, at: impl Fn(usize) -> Point) -> Track {
    let steps = (0..n)
        .map(|k| {
            let t = Timestamp::from_micros(k as i64 * 100_000);
            let mut mean = StateVector::zeros();
            mean.fixed_rows_mut::<3>(0).copy_from(&at(k).coords);
            let s = GaussianState::new(t, mean, StateMatrix::identity() * 0.1);
            TrackStep {
                t,
                kind: StepKind::Hit {
                    sensor,
                    measurement: at(k),
                    detection_score: 0.9,
                    mahalanobis_sq: 1.0,
                },
                predicted: Some(s.clone()),
                filtered: s,
            }
        })
        .collect::<Vec<_>>();
    let confirmed = Some(steps[2].t);
    Track::from_history(TrackId(id), steps, score, confirmed, None).unwrap()
}

/// A fixed reflector 60 m out, wandering ±1.5 m with the radar's noise (an RMS spread under 4 % of 60 m).
fn reflector(score: f64) -> Track {
    track(1, Sensor::Radar, 80, score, |k| {
        Point::new(-60.0, 1.5 * ((k as f64) * 1.7).sin(), 6.0)
    })
}

fn rule(on: bool) -> SelectionConfig {
    SelectionConfig {
        min_hits: 3,
        min_extent_m: 0.0,
        radar_still_per_m: if on { 0.04 } else { 0.0 },
        radar_moving_rival_min_hits: if on { 15 } else { 0 },
        radar_moving_rival_min_s: if on { 2.0 } else { 0.0 },
        ..SelectionConfig::default()
    }
}

/// [`rule`] with the range-drift test (t 6, 1 m) and the height rule (15 m).
fn full_rule() -> SelectionConfig {
    SelectionConfig {
        radar_trend_t: 6.0,
        radar_trend_min_m: 1.0,
        airborne_min_z_m: 15.0,
        ..rule(true)
    }
}

/// A point `range` m from the rig towards azimuth `az` (radians), at height `z`, with the
/// radar's angle noise of about 1.5 degrees as a deterministic wobble across the line of
/// sight (and 0.3 m along it) at step `k`.
fn radar_at(range: f64, az: f64, z: f64, k: usize) -> Point {
    let kf = k as f64;
    let r = range + 0.3 * (kf * 2.3).sin();
    let a = az + 0.026 * (kf * 1.7).sin();
    Point::new(r * a.cos(), r * a.sin(), z + 0.026 * r * (kf * 0.9).cos())
}

#[test]
fn a_still_radar_only_track_gives_way_to_a_moving_lidar_track() {
    // The UAV, seen by the Avia, climbing 10 m; it scores less than the reflector.
    let uav = track(2, Sensor::Avia, 30, 50.0, |k| {
        Point::new(-3.0, -10.0, 15.0 + 0.33 * k as f64)
    });
    let tracks = vec![reflector(300.0), uav];
    assert_eq!(best_track(&tracks, &rule(false)).unwrap().id(), TrackId(1));
    assert_eq!(best_track(&tracks, &rule(true)).unwrap().id(), TrackId(2));
    assert!(rule(true).is_still_radar(&tracks[0]));
    assert!(!rule(true).is_still_radar(&tracks[1]));
}

#[test]
fn a_still_radar_only_track_keeps_its_place_against_radar_only_tracks() {
    // A far UAV hovering 145 m out is as still as a reflector; a radar clutter track that
    // wanders 24 m must not take its place, nor a lidar track that never moved.
    let far_uav = track(1, Sensor::Radar, 13, 120.0, |k| {
        Point::new(-112.0, -57.0 + 0.2 * (k as f64).sin(), 69.0)
    });
    let clutter = track(2, Sensor::Radar, 14, 90.0, |k| {
        Point::new(-40.0, 17.8 - 1.8 * k as f64, 10.0)
    });
    let still_lidar = track(3, Sensor::Lidar360, 20, 80.0, |_| Point::new(5.0, 0.0, 0.0));
    let picker = rule(true);
    let tracks = vec![far_uav, clutter, still_lidar];
    assert_eq!(best_track(&tracks, &picker).unwrap().id(), TrackId(1));
    // The rule is about radar-only tracks: a still radar track the Mid-360 also hit is not
    // one.
    let mixed = track(4, Sensor::Radar, 10, 10.0, |_| Point::new(-20.0, 0.0, 2.0));
    assert!(picker.is_still_radar(&mixed));
    let mut with_lidar = mixed.steps().to_vec();
    if let Some(StepKind::Hit { sensor, .. }) = with_lidar.last_mut().map(|s| &mut s.kind) {
        *sensor = Sensor::Lidar360;
    }
    let confirmed = Some(with_lidar[2].t);
    let mixed = Track::from_history(TrackId(4), with_lidar, 10.0, confirmed, None).unwrap();
    assert!(!picker.is_still_radar(&mixed));
}

#[test]
fn a_still_radar_only_track_gives_way_to_a_long_moving_radar_only_track() {
    // A UAV only the radar sees, flying 13 m away from a reflector over 4 s (40 hits); it
    // scores less than the reflector, which was in view all along.
    let uav = track(2, Sensor::Radar, 40, 60.0, |k| {
        Point::new(-14.0 - 0.33 * k as f64, -15.0, 12.0 + 0.1 * k as f64)
    });
    let tracks = vec![reflector(300.0), uav.clone()];
    assert_eq!(best_track(&tracks, &rule(false)).unwrap().id(), TrackId(1));
    assert_eq!(best_track(&tracks, &rule(true)).unwrap().id(), TrackId(2));
    // The same flight cut to 19 hits (1.8 s) is too short a rival.
    let short: Vec<_> = uav.steps()[..19].to_vec();
    let confirmed = Some(short[2].t);
    let short = Track::from_history(TrackId(2), short, 60.0, confirmed, None).unwrap();
    let tracks = vec![reflector(300.0), short];
    assert_eq!(best_track(&tracks, &rule(true)).unwrap().id(), TrackId(1));
    // A moving lidar track still comes first.
    let lidar = track(3, Sensor::Avia, 30, 20.0, |k| {
        Point::new(-3.0, -10.0, 15.0 + 0.33 * k as f64)
    });
    let tracks = vec![reflector(300.0), uav, lidar];
    assert_eq!(best_track(&tracks, &rule(true)).unwrap().id(), TrackId(3));
}

#[test]
fn a_far_uav_drifting_along_the_line_of_sight_is_not_still() {
    // A UAV hovering 130 m out drifts 2.5 m closer over 8 s (80 hits): its positions spread
    // less than 4 % of the range (the angle noise), but the range falls far beyond its 0.3 m
    // noise. A bird crosses the Avia's cone overhead meanwhile, scoring a little less.
    let uav = track(1, Sensor::Radar, 80, 200.0, |k| {
        radar_at(130.0 - 0.031 * k as f64, 2.8, 11.0, k)
    });
    let bird = track(2, Sensor::Avia, 40, 170.0, |k| {
        Point::new(-5.0 + 0.3 * k as f64, 0.1, 41.0 + 0.1 * k as f64)
    });
    let tracks = vec![uav, bird];
    // By the spread alone the UAV is a still reflector and the bird takes its place.
    assert!(rule(true).is_still_radar(&tracks[0]));
    assert_eq!(best_track(&tracks, &rule(true)).unwrap().id(), TrackId(2));
    let trend = tracks[0].range_trend().unwrap();
    assert!(
        trend.slope_mps < -0.25 && trend.slope_mps > -0.4,
        "{trend:?}"
    );
    assert!(!full_rule().is_still_radar(&tracks[0]));
    assert_eq!(best_track(&tracks, &full_rule()).unwrap().id(), TrackId(1));
}

#[test]
fn a_low_far_uav_drifting_along_the_line_of_sight_keeps_its_place_against_a_lidar_track_in_the_air()
{
    // The UAV of the test above, 11 m up (low by the height rule), against the bird the Avia
    // followed 41 m up for 4 s, with the rule that lets a low still pick give way to a moving
    // lidar track in the air: the range drift says the UAV is not still, so it stays.
    let uav = track(1, Sensor::Radar, 80, 200.0, |k| {
        radar_at(130.0 - 0.031 * k as f64, 2.8, 11.0, k)
    });
    let bird = track(2, Sensor::Avia, 40, 170.0, |k| {
        Point::new(-5.0 + 0.3 * k as f64, 0.1, 41.0 + 0.1 * k as f64)
    });
    let asked = SelectionConfig {
        low_still_gives_way_to_airborne_lidar: true,
        ..full_rule()
    };
    assert!(asked.low(&uav) && !asked.moves_by_share(&uav) && asked.radar_moves(&uav));
    assert_eq!(
        best_track(&[uav, bird.clone()], &asked).unwrap().id(),
        TrackId(1)
    );
    // A reflector there, 11 m up, that neither spreads nor drifts, gives way to the bird.
    let refl = track(1, Sensor::Radar, 80, 200.0, |k| {
        radar_at(130.0, 2.8, 11.0, k)
    });
    assert!(!asked.radar_moves(&refl));
    assert_eq!(best_track(&[refl, bird], &asked).unwrap().id(), TrackId(2));
}

#[test]
fn a_fixed_reflector_stays_still_under_the_range_drift_test() {
    for az in [0.3, 1.9, 3.0, -2.2] {
        let refl = track(1, Sensor::Radar, 80, 300.0, |k| radar_at(60.0, az, 4.0, k));
        let t = refl.range_trend().unwrap();
        assert!(
            t.t_stat.abs() < 6.0 && t.change_m < 1.0,
            "azimuth {az}: {t:?}"
        );
        assert!(full_rule().is_still_radar(&refl));
    }
    // A real drift that is too small (0.5 m) is no drift either.
    let slow = track(1, Sensor::Radar, 80, 300.0, |k| {
        radar_at(60.0 - 0.00625 * k as f64, 1.0, 4.0, k)
    });
    assert!(full_rule().is_still_radar(&slow));
}

#[test]
fn a_low_still_radar_pick_gives_way_to_a_still_radar_track_in_the_air() {
    // A reflector 3 m up, in view all along, against a UAV hovering 26 m up, 53 m out, seen
    // for 4 s (41 hits) without a drift.
    let low = track(1, Sensor::Radar, 80, 380.0, |k| radar_at(60.0, 0.1, 3.0, k));
    let hover = track(2, Sensor::Radar, 41, 140.0, |k| {
        radar_at(53.0, 2.5, 26.0, k)
    });
    let tracks = vec![low.clone(), hover.clone()];
    assert!(full_rule().is_still_radar(&tracks[1]));
    assert_eq!(best_track(&tracks, &rule(true)).unwrap().id(), TrackId(1));
    assert_eq!(best_track(&tracks, &full_rule()).unwrap().id(), TrackId(2));
    // A still pick in the air keeps its place against one lower down.
    let high = track(1, Sensor::Radar, 80, 380.0, |k| {
        radar_at(60.0, 0.1, 20.0, k)
    });
    let low_rival = track(2, Sensor::Radar, 41, 140.0, |k| radar_at(53.0, 2.5, 3.0, k));
    assert_eq!(
        best_track(&[high, low_rival], &full_rule()).unwrap().id(),
        TrackId(1)
    );
    // The rival needs the sustained rival's hits and span: 14 hits (1.3 s) are not enough.
    let short: Vec<_> = hover.steps()[..14].to_vec();
    let confirmed = Some(short[2].t);
    let short = Track::from_history(TrackId(2), short, 140.0, confirmed, None).unwrap();
    assert_eq!(
        best_track(&[low, short], &full_rule()).unwrap().id(),
        TrackId(1)
    );
}

#[test]
fn a_low_still_radar_track_without_a_rival_is_no_pick_when_asked() {
    // A reflector 3 m up, in view all along, and a radar clutter track that wandered 24 m in
    // 1.4 s: no rival stands against the reflector.
    let low = track(1, Sensor::Radar, 80, 380.0, |k| radar_at(60.0, 0.1, 3.0, k));
    let clutter = track(2, Sensor::Radar, 14, 90.0, |k| {
        Point::new(-40.0, 17.8 - 1.8 * k as f64, 10.0)
    });
    let tracks = vec![low.clone(), clutter];
    let no_pick = SelectionConfig {
        low_still_radar_is_no_pick: true,
        ..full_rule()
    };
    assert_eq!(best_track(&tracks, &full_rule()).unwrap().id(), TrackId(1));
    assert!(best_track(&tracks, &no_pick).is_none());
    // A rival still wins where there is one: a moving lidar track ...
    let lidar = track(3, Sensor::Avia, 30, 20.0, |k| {
        Point::new(-3.0, -10.0, 15.0 + 0.33 * k as f64)
    });
    let with_lidar = vec![low.clone(), lidar];
    assert_eq!(best_track(&with_lidar, &no_pick).unwrap().id(), TrackId(3));
    // ... and the reflector's height decides: the same still track 20 m up stays the pick.
    let high = track(1, Sensor::Radar, 80, 380.0, |k| {
        radar_at(60.0, 0.1, 20.0, k)
    });
    assert_eq!(best_track(&[high], &no_pick).unwrap().id(), TrackId(1));
    // The rule needs the height rule's threshold: with it off, nothing is low.
    let no_height = SelectionConfig {
        airborne_min_z_m: 0.0,
        ..no_pick
    };
    assert_eq!(best_track(&[low], &no_height).unwrap().id(), TrackId(1));
}

#[test]
fn a_lidar_rival_carried_by_doubted_hits_is_no_rival_when_asked() {
    // A bird the classifier vouched for in its first three Avia frames, standing still, then
    // doubted while it flew 9 m (carried on by the hysteresis), against a reflector.
    let bird = track(2, Sensor::Avia, 30, 50.0, |k| {
        let s = k.saturating_sub(3) as f64;
        Point::new(-3.0 + 0.33 * s, -10.0, 20.0)
    });
    let mut steps = bird.steps().to_vec();
    for s in steps.iter_mut().skip(3) {
        if let StepKind::Hit {
            detection_score, ..
        } = &mut s.kind
        {
            *detection_score = 0.01;
        }
    }
    let confirmed = Some(steps[2].t);
    let bird = Track::from_history(TrackId(2), steps, 50.0, confirmed, None).unwrap();
    let tracks = vec![reflector(300.0), bird];
    // Every hit counts: the bird moved, and takes the reflector's place.
    assert!(rule(true).lidar_moves(&tracks[1]));
    assert_eq!(best_track(&tracks, &rule(true)).unwrap().id(), TrackId(2));
    // Only the hits that scored 0.5 count: three, at one place; the reflector stays.
    let vouched = SelectionConfig {
        lidar_rival_min_score: 0.5,
        ..rule(true)
    };
    assert!(!vouched.lidar_moves(&tracks[1]));
    assert_eq!(best_track(&tracks, &vouched).unwrap().id(), TrackId(1));
}

#[test]
fn a_low_still_lidar_pick_gives_way_to_a_moving_lidar_track_in_the_air_when_asked() {
    // A post 9 m from the rig at the Mid-360's height that the classifier took for a UAV all
    // sequence long (98 hits, capped score), against the UAV the Avia followed 21 m overhead
    // (33 hits over 3.2 s, moving 8 m), scoring less.
    let post = track(1, Sensor::Lidar360, 98, 400.0, |k| {
        Point::new(3.8, 8.4 + 0.02 * ((k as f64) * 1.3).sin(), -0.5)
    });
    let uav = track(2, Sensor::Avia, 33, 324.0, |k| {
        Point::new(0.4, -4.8 - 0.22 * k as f64, 21.3 - 0.1 * k as f64)
    });
    let asked = SelectionConfig {
        low_still_gives_way_to_airborne_lidar: true,
        lidar_rival_min_score: 0.5,
        ..full_rule()
    };
    let tracks = vec![post.clone(), uav.clone()];
    assert_eq!(best_track(&tracks, &full_rule()).unwrap().id(), TrackId(1));
    assert_eq!(best_track(&tracks, &asked).unwrap().id(), TrackId(2));
    // A UAV hovering low near the rig keeps its place against a bird overhead that the
    // classifier vouched for in 14 frames only (fewer than the sustained rival's 15) ...
    let bird: Vec<_> = uav.steps()[..14].to_vec();
    let confirmed = Some(bird[2].t);
    let bird = Track::from_history(TrackId(2), bird, 324.0, confirmed, None).unwrap();
    assert_eq!(
        best_track(&[post.clone(), bird], &asked).unwrap().id(),
        TrackId(1)
    );
    // ... and against one that flies low (8 m up: not in the air by the height rule).
    let low_flier = track(2, Sensor::Avia, 33, 324.0, |k| {
        Point::new(0.4, -4.8 - 0.22 * k as f64, 8.0)
    });
    assert_eq!(
        best_track(&[post.clone(), low_flier], &asked).unwrap().id(),
        TrackId(1)
    );
    // A still pick in the air keeps its place: the rule is about structures on the ground.
    let high_hover = track(1, Sensor::Lidar360, 98, 400.0, |k| {
        Point::new(3.8, 8.4 + 0.02 * ((k as f64) * 1.3).sin(), 18.0)
    });
    assert_eq!(
        best_track(&[high_hover, uav], &asked).unwrap().id(),
        TrackId(1)
    );
}

#[test]
fn a_low_short_pick_gives_way_to_a_lidar_track_in_the_air_twice_as_long_when_asked() {
    // A bird 7 m from the rig, 6.6 m up, that the Mid-360 saw up close for 3.2 s (33 hits,
    // flying 7 m), against the UAV the Avia followed 25 m up for 8.2 s (83 hits), scoring a
    // little less.
    let bird = |z: f64| {
        track(1, Sensor::Lidar360, 33, 227.0, move |k| {
            Point::new(4.5 - 0.2 * k as f64, -0.8 - 0.1 * k as f64, z)
        })
    };
    let uav = |n: usize| {
        track(2, Sensor::Avia, n, 216.0, |k| {
            Point::new(-10.2 + 0.13 * k as f64, 7.5 + 0.07 * k as f64, 25.0)
        })
    };
    let asked = SelectionConfig {
        low_short_gives_way_ratio: 2.0,
        lidar_rival_min_score: 0.5,
        ..full_rule()
    };
    let tracks = vec![bird(6.6), uav(83)];
    assert_eq!(best_track(&tracks, &full_rule()).unwrap().id(), TrackId(1));
    assert_eq!(best_track(&tracks, &asked).unwrap().id(), TrackId(2));
    // A UAV track over 5 s is not twice the bird's 3.2 s: the bird stays.
    assert_eq!(
        best_track(&[bird(6.6), uav(51)], &asked).unwrap().id(),
        TrackId(1)
    );
    // A pick in the air (18 m up) is no low pick: it stays.
    assert_eq!(
        best_track(&[bird(18.0), uav(83)], &asked).unwrap().id(),
        TrackId(1)
    );
}
