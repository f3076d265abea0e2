//! Fields of view as negative information: a track outside a sensor's view does not take that
//! sensor's detections.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

use mmuav_core::{Point, Sensor, Timestamp};

/// A track just above the radar's view (32° elevation, its top is 30°), seen by the Mid-360,
/// and one radar detection 0.6 m below it, inside the radar's view: with the fields of view
/// the detection cannot be the track's.
#[test]
fn a_track_outside_the_radar_view_does_not_take_a_radar_detection() {
    use mmuav_core::Detection;
    use mmuav_track::{fov::FieldsOfView, Tracker, TrackerConfig};
    let det = |k: i64, z: f64, sensor: Sensor| Detection {
        t: Timestamp::from_micros(k * 100_000),
        position: Point::new(-10.0, 0.0, z),
        sensor,
        score: 0.9,
        n_points: 5,
    };
    let mut dets: Vec<Detection> = (0..10).map(|k| det(k, 6.3, Sensor::Lidar360)).collect();
    dets.push(det(10, 5.7, Sensor::Radar));
    let radar_hit = |fov: Option<FieldsOfView>| {
        let cfg = TrackerConfig {
            fields_of_view: fov,
            ..TrackerConfig::default()
        };
        let mut tr = Tracker::new(cfg).unwrap();
        tr.process(&dets).unwrap();
        let tracks = tr.into_tracks();
        let t = tracks.iter().max_by_key(|t| t.hits()).unwrap();
        t.sensors().contains(Sensor::Radar)
    };
    assert!(
        radar_hit(None),
        "without views the radar detection updates the track"
    );
    assert!(!radar_hit(Some(FieldsOfView::mmaud())));
}
