//! The last-resort pass: where the classifier doubted everything and no track was confirmed,
//! the fused method tracks every candidate and answers with a track in the air; walkers on the
//! ground do not qualify, and without the pass the answer is the rig's origin.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

use mmuav_core::{Detection, Point, Sensor, Timestamp};
use mmuav_pipeline::run::finish_scored;
use mmuav_pipeline::stage::Scored;
use mmuav_pipeline::{Method, PipelineConfig, PipelineModels};

mod common;

/// Ten seconds at 10 Hz of one object by `sensor` at `at(seconds)`, scored `score`.
fn object(sensor: Sensor, score: f64, at: impl Fn(f64) -> Point) -> Vec<Detection> {
    (0..100)
        .map(|k| {
            let s = f64::from(k) * 0.1;
            Detection {
                t: Timestamp::from_micros(1_000_000_000 + i64::from(k) * 100_000),
                position: at(s),
                sensor,
                score,
                n_points: 3,
            }
        })
        .collect()
}

/// A UAV 30 m up, crossing the Avia's view at 2 m/s, that the classifier scores 0.01, and a
/// walker 12 m out on the ground at 0.003 (the threshold keeps neither).
fn doubted(with_uav: bool) -> Scored {
    let mut detections = object(Sensor::Lidar360, 0.003, |s| {
        Point::new(-12.0 + 1.2 * s, 4.0, 0.0)
    });
    if with_uav {
        detections.extend(object(Sensor::Avia, 0.01, |s| {
            Point::new(-20.0 + 2.0 * s, -9.0, 30.0)
        }));
    }
    detections.sort_by_key(|d| d.t);
    let keep = vec![false; detections.len()];
    Scored { detections, keep }
}

fn queries() -> Vec<Timestamp> {
    (0..10)
        .map(|k| Timestamp::from_micros(1_000_000_000 + k * 1_000_000 + 50_000))
        .collect()
}

#[test]
fn with_no_confirmed_track_the_last_resort_answers_with_the_track_in_the_air() {
    let models = PipelineModels::default();
    let full = PipelineConfig::method(Method::Full);
    assert!(full.last_resort.is_some());
    let q = queries();
    let r = finish_scored("s", doubted(true), None, &q, &full, &models).unwrap();
    assert!(
        r.fallback
            .as_deref()
            .is_some_and(|f| f.contains("last-resort")),
        "{:?}",
        r.fallback
    );
    for (t, p) in q.iter().zip(&r.positions) {
        let s = t.secs_since(Timestamp::from_micros(1_000_000_000));
        let truth = Point::new(-20.0 + 2.0 * s, -9.0, 30.0);
        assert!((p - truth).norm() < 1.0, "at {s} s: {p} vs {truth}");
    }
    // Its detections count as used.
    assert!(r.used.iter().filter(|u| **u).count() >= 90);

    // Without the pass: the rig's origin.
    let off = PipelineConfig {
        last_resort: None,
        ..full.clone()
    };
    let r = finish_scored("s", doubted(true), None, &q, &off, &models).unwrap();
    assert!(
        r.positions.iter().all(|p| p.coords.norm() == 0.0),
        "{:?}",
        r.positions
    );

    // A bird 57 m up that the Avia glimpses at 2 Hz is no solid return: the origin.
    let mut glimpsed = doubted(false);
    glimpsed.detections.extend(
        object(Sensor::Avia, 0.01, |s| {
            Point::new(-4.0 + 5.0 * s, 1.8, 57.0)
        })
        .into_iter()
        .step_by(5),
    );
    glimpsed.detections.sort_by_key(|d| d.t);
    glimpsed.keep = vec![false; glimpsed.detections.len()];
    // (It is tracked: without the rate it would be the answer.)
    let any_rate = PipelineConfig {
        last_resort: full
            .last_resort
            .map(|lr| mmuav_pipeline::config::LastResort {
                min_hit_rate_hz: 0.0,
                ..lr
            }),
        ..full.clone()
    };
    let r = finish_scored("s", glimpsed.clone(), None, &q, &any_rate, &models).unwrap();
    assert!(r.positions.iter().all(|p| p.z > 50.0), "{:?}", r.positions);
    let r = finish_scored("s", glimpsed, None, &q, &full, &models).unwrap();
    assert!(
        r.positions.iter().all(|p| p.coords.norm() == 0.0),
        "{:?}",
        r.positions
    );

    // Only the walker: it is on the ground, so the pass finds nothing either.
    let r = finish_scored("s", doubted(false), None, &q, &full, &models).unwrap();
    assert!(
        r.positions.iter().all(|p| p.coords.norm() == 0.0),
        "{:?}",
        r.positions
    );
    assert!(r.fallback.as_deref().is_some_and(|f| f.contains("origin")));
}

/// A UAV 100 m out and 40 m up, crossing at 5 m/s, of which the radar gave one return in ten
/// frames, among 5 clutter returns a frame (a deterministic scatter, 5-300 m out, 0-60 m up).
fn sparse_radar() -> Scored {
    let mut detections = Vec::new();
    let mut state: u64 = 12345;
    let mut unit = move || {
        // A 64-bit linear congruential step; the top 53 bits as a unit float.
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for k in 0..100i64 {
        let t = Timestamp::from_micros(1_000_000_000 + k * 100_000);
        let radar = |position| Detection {
            t,
            position,
            sensor: Sensor::Radar,
            score: 0.5,
            n_points: 1,
        };
        for _ in 0..5 {
            let az = std::f64::consts::PI + (unit() - 0.5) * 2.1;
            let r = 5.0 + 295.0 * unit();
            detections.push(radar(Point::new(r * az.cos(), r * az.sin(), 60.0 * unit())));
        }
        if k % 10 == 3 {
            let s = k as f64 * 0.1;
            detections.push(radar(Point::new(-100.0, -20.0 + 5.0 * s, 40.0)));
        }
    }
    let keep = vec![true; detections.len()];
    Scored { detections, keep }
}

#[test]
fn with_no_track_at_all_a_sparse_radar_target_on_a_line_answers() {
    let models = PipelineModels::default();
    let full = PipelineConfig::method(Method::Full);
    assert!(full.radar_line.is_some());
    let q = queries();
    let r = finish_scored("s", sparse_radar(), None, &q, &full, &models).unwrap();
    assert!(
        r.fallback
            .as_deref()
            .is_some_and(|f| f.contains("constant-velocity line")),
        "{:?}",
        r.fallback
    );
    for (t, p) in q.iter().zip(&r.positions) {
        let s = t.secs_since(Timestamp::from_micros(1_000_000_000));
        let truth = Point::new(-100.0, -20.0 + 5.0 * s, 40.0);
        assert!((p - truth).norm() < 3.0, "at {s} s: {p} vs {truth}");
    }
    // Without the search: the rig's origin.
    let off = PipelineConfig {
        radar_line: None,
        ..full
    };
    let r = finish_scored("s", sparse_radar(), None, &q, &off, &models).unwrap();
    assert!(
        r.positions.iter().all(|p| p.coords.norm() < 1e-9),
        "{:?}",
        r.positions
    );
}

/// [`sparse_radar`] with a lidar glimpse of 1.4 s, scored 0.99 in every frame: of the UAV
/// itself at the end of the sequence (the Mid-360 at its place, from 8.5 s), or of a bird 10 m
/// over the rig from 4 s.
fn with_glimpse(of_uav: bool) -> Scored {
    let mut s = sparse_radar();
    let first = if of_uav { 85 } else { 40 };
    for k in first..first + 15i64 {
        let sec = k as f64 * 0.1;
        let position = if of_uav {
            Point::new(-100.0, -20.0 + 5.0 * sec, 40.0)
        } else {
            Point::new(-3.0 + 2.0 * sec, 2.0, 10.0)
        };
        s.detections.push(Detection {
            t: Timestamp::from_micros(1_000_000_000 + k * 100_000 + 20_000),
            position,
            sensor: if of_uav {
                Sensor::Lidar360
            } else {
                Sensor::Avia
            },
            score: 0.99,
            n_points: 4,
        });
        s.keep.push(true);
    }
    let mut both: Vec<(Detection, bool)> = s.detections.into_iter().zip(s.keep).collect();
    both.sort_by_key(|(d, _)| d.t);
    let (detections, keep) = both.into_iter().unzip();
    Scored { detections, keep }
}

#[test]
fn a_radar_line_far_longer_than_a_short_pick_answers() {
    let models = PipelineModels::default();
    let full = PipelineConfig::method(Method::Full);
    assert_eq!(full.radar_line_short_pick_s, Some(3.0));
    let q = queries();
    let truth = |t: &Timestamp| {
        let s = t.secs_since(Timestamp::from_micros(1_000_000_000));
        Point::new(-100.0, -20.0 + 5.0 * s, 40.0)
    };
    // A bird near the rig for 1.4 s: the line answers instead.
    let r = finish_scored("s", with_glimpse(false), None, &q, &full, &models).unwrap();
    let f = r.fallback.clone().unwrap_or_default();
    assert!(f.contains("instead"), "{f}");
    for (t, p) in q.iter().zip(&r.positions) {
        assert!((p - truth(t)).norm() < 3.0, "{t}: {p}");
    }
    // Without the rule the bird is the answer, tens of metres off.
    let off = PipelineConfig {
        radar_line_short_pick_s: None,
        ..full.clone()
    };
    let r = finish_scored("s", with_glimpse(false), None, &q, &off, &models).unwrap();
    assert!(r
        .positions
        .iter()
        .zip(&q)
        .all(|(p, t)| (p - truth(t)).norm() > 20.0));
    // The UAV itself for its last 1.4 s: the line before, the glimpse where it is.
    let r = finish_scored("s", with_glimpse(true), None, &q, &full, &models).unwrap();
    let f = r.fallback.clone().unwrap_or_default();
    assert!(f.contains("around it"), "{f}");
    for (t, p) in q.iter().zip(&r.positions) {
        assert!((p - truth(t)).norm() < 3.0, "{t}: {p}");
    }
}

/// A radar track (kept) from `from` s to `to` s of a bird 41-44 m out in the radar's view, 20 m up, flying 3 m/s, and the
/// UAV of [`doubted`] that only the Avia saw, for 10 s, scored 0.01 (no lidar detection kept).
fn radar_pick_against_doubted_uav(from: f64, to: f64) -> Scored {
    let mut detections: Vec<Detection> = object(Sensor::Radar, 0.9, |s| {
        Point::new(-40.0 + 3.0 * s, 10.0, 20.0)
    })
    .into_iter()
    .filter(|d| {
        let s = d.t.secs_since(Timestamp::from_micros(1_000_000_000));
        s >= from && s <= to
    })
    .collect();
    detections.extend(object(Sensor::Avia, 0.01, |s| {
        Point::new(-20.0 + 2.0 * s, -9.0, 30.0)
    }));
    detections.sort_by_key(|d| d.t);
    // The radar's returns are kept, the doubted Avia's are not.
    let keep = detections
        .iter()
        .map(|d| d.sensor == Sensor::Radar)
        .collect();
    Scored { detections, keep }
}

#[test]
fn a_short_pick_no_lidar_saw_gives_way_to_the_last_resorts_lidar_track() {
    let models = PipelineModels::default();
    let full = PipelineConfig::method(Method::Full);
    assert_eq!(full.last_resort_over_radar_pick, Some(2.0));
    let q = queries();
    let uav = |t: &Timestamp| {
        let s = t.secs_since(Timestamp::from_micros(1_000_000_000));
        Point::new(-20.0 + 2.0 * s, -9.0, 30.0)
    };
    // The radar track spans 3 s, the doubted UAV's Avia track 9.9 s: the UAV answers.
    let r = finish_scored(
        "s",
        radar_pick_against_doubted_uav(1.5, 4.5),
        None,
        &q,
        &full,
        &models,
    )
    .unwrap();
    assert!(
        r.fallback
            .as_deref()
            .is_some_and(|f| f.contains("lidar track")),
        "{:?}",
        r.fallback
    );
    for (t, p) in q.iter().zip(&r.positions) {
        assert!((p - uav(t)).norm() < 1.0, "{t:?}: {p}");
    }
    // Without the rule, the radar track answers.
    let off = PipelineConfig {
        last_resort_over_radar_pick: None,
        ..full.clone()
    };
    let r = finish_scored(
        "s",
        radar_pick_against_doubted_uav(1.5, 4.5),
        None,
        &q,
        &off,
        &models,
    )
    .unwrap();
    assert!(r.positions.iter().all(|p| p.y > 5.0), "{:?}", r.positions);
    // A radar track over 8 s is no short pick against 9.9 s: it stays.
    let r = finish_scored(
        "s",
        radar_pick_against_doubted_uav(1.0, 9.0),
        None,
        &q,
        &full,
        &models,
    )
    .unwrap();
    assert!(r.positions.iter().all(|p| p.y > 5.0), "{:?}", r.positions);
}

/// A judge that weighs only the radar's share of a track's hits (column 7), by `w` per unit,
/// never sure either way (at most σ(|w|/2)).
fn radar_share_judge(w: f64) -> mmuav_learn::TrackJudge {
    common::one_column_judge(7, w, 0.5)
}

#[test]
fn the_last_resorts_lidar_track_replaces_a_radar_pick_only_where_the_judge_finds_it_likelier() {
    let full = PipelineConfig::method(Method::Full);
    let q = queries();
    let with_judge = |w: f64| {
        let mut models = PipelineModels::default();
        models.full.judge = Some(radar_share_judge(w));
        finish_scored(
            "s",
            radar_pick_against_doubted_uav(1.5, 4.5),
            None,
            &q,
            &full,
            &models,
        )
        .unwrap()
    };
    // A judge that finds radar tracks likelier (0.73 against 0.27, sure of neither): the radar
    // pick stays.
    let r = with_judge(2.0);
    assert!(r.positions.iter().all(|p| p.y > 5.0), "{:?}", r.positions);
    // One that finds lidar tracks likelier: the doubted UAV's Avia track answers.
    let r = with_judge(-2.0);
    assert!(
        r.fallback
            .as_deref()
            .is_some_and(|f| f.contains("lidar track")),
        "{:?}",
        r.fallback
    );
    assert!(r.positions.iter().all(|p| p.y < -5.0), "{:?}", r.positions);
}
