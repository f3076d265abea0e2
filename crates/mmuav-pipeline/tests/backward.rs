//! The backward pass and the hysteresis's height rule, through the full method's tracker: a UAV
//! the classifier doubts while it flies and accepts only from 6 s on is tracked from 0 s once
//! the tracker also runs in reversed time; a silence in its detections ends that head; doubted
//! lidar detections near the ground never reach the tracker.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

use mmuav_core::{Detection, Point, Sensor, Timestamp};
use mmuav_pipeline::run::{track_stage, tracker_input};
use mmuav_pipeline::stage::Scored;
use mmuav_pipeline::{Method, PipelineConfig};

const T0: i64 = 1_000_000_000;

fn truth(s: f64) -> Point {
    Point::new(-6.0 + 1.2 * s, 3.0, 25.0)
}

/// The Avia sees the UAV 25 m overhead every 0.1 s for 10 s, except in `gap` (seconds); the
/// classifier scores it 0.02 before 6 s and 0.99 after.
fn flight(gap: Option<(f64, f64)>) -> Vec<Detection> {
    (0..100)
        .filter_map(|k| {
            let s = k as f64 * 0.1;
            if gap.is_some_and(|(a, b)| s >= a && s < b) {
                return None;
            }
            let wobble = 0.03 * ((k as f64) * 1.3).sin();
            Some(Detection {
                t: Timestamp::from_micros(T0 + k * 100_000),
                position: truth(s) + mmuav_core::Vec3::new(wobble, -wobble, wobble),
                sensor: Sensor::Avia,
                score: if s < 6.0 { 0.02 } else { 0.99 },
                n_points: 3,
            })
        })
        .collect()
}

fn secs(t: Timestamp) -> f64 {
    t.secs_since(Timestamp::from_micros(T0))
}

#[test]
fn the_backward_pass_carries_the_track_back_through_the_doubted_flight() {
    let full = PipelineConfig::method(Method::Full);
    assert!(full.backward.is_some() && full.continuation_threshold.is_some());
    let forward_only = PipelineConfig {
        backward: None,
        ..full.clone()
    };
    let dets = flight(None);
    // Forward only: the track starts where the classifier first vouches, at 6 s.
    let (_, fwd) = track_stage(&dets, &forward_only).unwrap();
    let fwd = fwd.unwrap();
    assert!(secs(fwd.points[0].t) >= 5.9, "{}", secs(fwd.points[0].t));
    // With the backward pass: from the first detection, on the flight all along.
    let (_, both) = track_stage(&dets, &full).unwrap();
    let both = both.unwrap();
    assert!(secs(both.points[0].t) < 0.15, "{}", secs(both.points[0].t));
    assert!(both.points.windows(2).all(|w| w[0].t < w[1].t));
    for p in &both.points {
        let e = (p.position - truth(secs(p.t))).norm();
        assert!(e < 0.5, "at {} s: {e} m off", secs(p.t));
        // Forward-time velocity: the UAV flies +x at 1.2 m/s.
        assert!(
            (p.velocity.x - 1.2).abs() < 0.5,
            "at {} s: {}",
            secs(p.t),
            p.velocity
        );
    }
    // The part after the start is the forward trajectory's, unchanged.
    let tail = &both.points[both.points.len() - fwd.points.len()..];
    assert_eq!(tail, &fwd.points[..]);
}

#[test]
fn a_silence_ends_the_backward_head() {
    let full = PipelineConfig::method(Method::Full);
    // Nothing from 2.5 s to 4.5 s: the head reaches back to 4.5 s and no further.
    let (_, both) = track_stage(&flight(Some((2.5, 4.5))), &full).unwrap();
    let first = secs(both.unwrap().points[0].t);
    assert!((4.45..4.65).contains(&first), "{first}");
}

#[test]
fn doubted_lidar_detections_near_the_ground_stay_out_of_the_tracker() {
    let det = |sensor, z: f64, score| Detection {
        t: Timestamp::from_micros(T0),
        position: Point::new(10.0, 0.0, z),
        sensor,
        score,
        n_points: 3,
    };
    let scored = Scored {
        detections: vec![
            det(Sensor::Avia, 1.0, 0.1),     // doubted, near the ground: out
            det(Sensor::Lidar360, 4.9, 0.1), // doubted, under 5 m: out
            det(Sensor::Avia, 10.0, 0.1),    // doubted, in the air: in
            det(Sensor::Lidar360, 1.0, 0.9), // vouched: in
            det(Sensor::Radar, 1.0, 0.5),    // radar: in
            det(Sensor::Avia, 30.0, 0.9),    // not kept by the threshold rule: out
        ],
        keep: vec![true, true, true, true, true, false],
    };
    let full = PipelineConfig::method(Method::Full);
    let zs: Vec<f64> = tracker_input(&scored, None, &full)
        .iter()
        .map(|d| d.position.z)
        .collect();
    assert_eq!(zs, vec![10.0, 1.0, 1.0]);
    // Without the hysteresis nothing is doubted: the keep marks alone decide.
    let plain = PipelineConfig {
        continuation_threshold: None,
        ..full
    };
    assert_eq!(tracker_input(&scored, None, &plain).len(), 5);
}
