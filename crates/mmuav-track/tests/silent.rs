//! A track whose sensor went silent: a spurious return the Avia gave once, 49 m up, then nothing
//! more from the Avia. Its tentative track makes no scans of its own, so it is never judged
//! (neither confirmed, rejected nor deleted); it must not claim, with its ever wider gate (its
//! velocity unknown), the Mid-360's detections of a UAV that rises 14 m from the rig 2.5 s
//! later, so that they start no track.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

mod common;

use common::det;
use mmuav_core::{Detection, Point, Sensor};
use mmuav_track::{track_detections, TrackerConfig};

fn scene() -> Vec<Detection> {
    let mut d = Vec::new();
    for k in 0..1 {
        let s = f64::from(k) * 0.1;
        d.push(det(
            i64::from(k) * 100_000 + 20_000,
            Point::new(-9.0 - 1.5 * s, 6.0 - 1.5 * s, 49.0),
            Sensor::Avia,
        ));
    }
    for k in 30..60 {
        let s = f64::from(k) * 0.1;
        d.push(det(
            i64::from(k) * 100_000,
            Point::new(-14.0, 3.4, 1.0 + 0.7 * (s - 3.0)),
            Sensor::Lidar360,
        ));
    }
    d.sort_by_key(|x| x.t);
    d
}

#[test]
fn a_track_of_a_silent_sensor_does_not_stop_other_sensors_births() {
    let cfg = TrackerConfig {
        keep_unconfirmed: true,
        ..TrackerConfig::default()
    };
    let tracks = track_detections(cfg, &scene()).unwrap();
    let uav = tracks
        .iter()
        .find(|t| t.is_confirmed() && t.sensors().contains(Sensor::Lidar360) && t.hits() >= 25);
    assert!(
        uav.is_some(),
        "{:?}",
        tracks
            .iter()
            .map(|t| (t.id(), t.hits(), t.sensors()))
            .collect::<Vec<_>>()
    );
    // The spurious track is still alive and tentative (nothing judged it), and took none of
    // the UAV's detections.
    let spurious = tracks
        .iter()
        .find(|t| t.sensors().contains(Sensor::Avia))
        .unwrap();
    assert!(spurious.is_alive() && !spurious.is_confirmed());
    assert!(!spurious.sensors().contains(Sensor::Lidar360));
}
