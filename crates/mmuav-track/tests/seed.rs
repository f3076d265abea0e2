//! The public code's tracker loop ([`SeedTracker`]): birth in one frame and a live track from
//! the next, the 3 m missed distance, deletion when the covariance trace passes 30, and the
//! live tracks' priority over holding ones.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

use mmuav_core::{Point, Timestamp};
use mmuav_track::{SeedTracker, SeedTrackerConfig};

fn t(frame: i64) -> Timestamp {
    Timestamp::from_micros(1_000_000_000 + frame * 100_000)
}

#[test]
fn a_target_is_born_then_tracked_from_the_next_frame() {
    let mut tr = SeedTracker::new(SeedTrackerConfig::default()).unwrap();
    let at = |k: i64| Point::new(10.0 + 0.5 * k as f64, 2.0, 5.0);
    tr.step(t(0), &[at(0)]).unwrap();
    assert!(
        tr.live_tracks().is_empty(),
        "a holding track is not live yet"
    );
    tr.step(t(1), &[at(1)]).unwrap();
    assert_eq!(tr.live_tracks().len(), 1);
    for k in 2..30 {
        tr.step(t(k), &[at(k)]).unwrap();
    }
    let live = tr.live_tracks();
    assert_eq!(live.len(), 1);
    let track = &live[0];
    // Its birth state and one state per frame, every one an update.
    assert_eq!(track.states.len(), 30);
    assert_eq!(track.updates, 30);
    assert_eq!(track.states[0].t, t(0));
    assert_eq!(track.states[0].position(), at(0));
    // R = 0.001 m²: the states follow the detections closely, and the velocity is learnt.
    let last = track.states.last().unwrap();
    assert!((last.position() - at(29)).norm() < 0.05);
    assert!((last.velocity().x - 5.0).abs() < 0.5, "{}", last.velocity());
}

#[test]
fn a_detection_beyond_the_missed_distance_starts_another_track() {
    let mut tr = SeedTracker::new(SeedTrackerConfig::default()).unwrap();
    let p = Point::new(0.0, 0.0, 10.0);
    tr.step(t(0), &[p]).unwrap();
    tr.step(t(1), &[p]).unwrap();
    // 3.2 m away: not a hypothesis for the track (which predicts itself), a new holding track.
    let far = Point::new(3.2, 0.0, 10.0);
    tr.step(t(2), &[far]).unwrap();
    assert_eq!(tr.live_tracks().len(), 1);
    assert_eq!(
        tr.live_tracks()[0].updates,
        2,
        "the far detection did not update it"
    );
    tr.step(t(3), &[far]).unwrap();
    assert_eq!(tr.live_tracks().len(), 2);
    // 2.9 m away: taken.
    let mut tr = SeedTracker::new(SeedTrackerConfig::default()).unwrap();
    tr.step(t(0), &[p]).unwrap();
    tr.step(t(1), &[p]).unwrap();
    tr.step(t(2), &[Point::new(2.9, 0.0, 10.0)]).unwrap();
    assert_eq!(tr.live_tracks()[0].updates, 3);
}

/// The covariance trace of a state that started as the tracker's birth state and was
/// predicted `n` times by `dt`, by the constant-velocity formulas written out per axis.
fn coasted_trace(cfg: &SeedTrackerConfig, n: usize, dt: f64) -> f64 {
    // Per axis [[p, c], [c, v]].
    let (mut p, mut c, mut v) = (cfg.noise_variance, 0.0, cfg.prior_velocity_variance);
    for _ in 0..n {
        let (p0, c0, v0) = (p, c, v);
        p = p0 + 2.0 * dt * c0 + dt * dt * v0 + cfg.q * dt.powi(3) / 3.0;
        c = c0 + dt * v0 + cfg.q * dt * dt / 2.0;
        v = v0 + cfg.q * dt;
    }
    3.0 * (p + v)
}

#[test]
fn a_track_without_detections_is_deleted_when_its_trace_passes_30() {
    let cfg = SeedTrackerConfig::default();
    // A track born at frame 0, then only a far detection every frame (which keeps the frames
    // coming and starts tracks of its own far away).
    let mut tr = SeedTracker::new(cfg).unwrap();
    let p = Point::new(0.0, 0.0, 10.0);
    let far = Point::new(100.0, 0.0, 10.0);
    tr.step(t(0), &[p]).unwrap();
    // The first frame after the birth it joins the live tracks (with a prediction).
    let first_over = (1..1000)
        .find(|&n| coasted_trace(&cfg, n, 0.1) > cfg.max_covariance_trace)
        .unwrap();
    assert!(first_over > 20, "{first_over}");
    let near_alive = |tr: &SeedTracker| {
        tr.live_tracks()
            .iter()
            .any(|x| (x.states[0].position() - p).norm() < 1.0)
    };
    for k in 1..=first_over as i64 {
        tr.step(t(k), &[far]).unwrap();
        if (k as usize) < first_over {
            assert!(near_alive(&tr), "deleted early, at frame {k}");
        }
    }
    assert!(
        !near_alive(&tr),
        "still alive after {first_over} predictions"
    );
}

#[test]
fn live_tracks_take_detections_before_holding_tracks() {
    let mut tr = SeedTracker::new(SeedTrackerConfig::default()).unwrap();
    let a = Point::new(0.0, 0.0, 10.0);
    tr.step(t(0), &[a]).unwrap();
    tr.step(t(1), &[a]).unwrap();
    // A holding track 1 m from the live one.
    let b = Point::new(1.0, 0.0, 10.0);
    tr.step(t(2), &[a, b]).unwrap();
    // One detection between them, nearer the holding track: the live track takes it (the
    // holding track only sees what the live ones left) and the holding one coasts.
    let m = Point::new(0.9, 0.0, 10.0);
    tr.step(t(3), &[m]).unwrap();
    let live = tr.live_tracks();
    assert_eq!(live.len(), 2);
    let old = live.iter().find(|x| x.states[0].t == t(0)).unwrap();
    let young = live.iter().find(|x| x.states[0].t == t(2)).unwrap();
    assert_eq!(old.updates, 4);
    assert_eq!(young.updates, 1);
    // A frame without detections changes nothing.
    let before: Vec<usize> = live.iter().map(|x| x.states.len()).collect();
    tr.step(t(4), &[]).unwrap();
    let after: Vec<usize> = tr.live_tracks().iter().map(|x| x.states.len()).collect();
    assert_eq!(before, after);
    assert!(tr.step(t(5), &[Point::new(f64::NAN, 0.0, 0.0)]).is_err());
    assert!(SeedTracker::new(SeedTrackerConfig {
        min_points: 0,
        ..SeedTrackerConfig::default()
    })
    .is_err());
}
