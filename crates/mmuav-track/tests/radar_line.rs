//! The sequence-wide search for a sparse radar target: a UAV 100 m out that the radar saw in
//! one frame of ten, among 8 clutter returns a frame and a fixed reflector, is found on its
//! line; clutter alone, the reflector, the same flight near the ground, or a hover are not.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

use mmuav_core::{Detection, Point, Sensor, Timestamp};
use mmuav_track::{find_radar_line, RadarLineConfig};
use rand::{Rng, SeedableRng};

const T0: i64 = 1_000_000_000;

fn cfg() -> RadarLineConfig {
    RadarLineConfig {
        samples: 10000,
        pair_min_s: 1.0,
        pair_max_s: 4.0,
        min_speed_mps: 0.5,
        max_speed_mps: 20.0,
        gate_m: 2.0,
        gate_per_m: 0.06,
        min_z_m: 15.0,
        min_inliers: 8,
        max_chance_log10: -7.0,
        min_span_s: 4.0,
        seed: 2026,
    }
}

fn radar(t: i64, p: Point) -> Detection {
    Detection {
        t: Timestamp::from_micros(t),
        position: p,
        sensor: Sensor::Radar,
        score: 0.5,
        n_points: 1,
    }
}

/// The UAV at `s` seconds: 100 m out behind the rig, flying 5 m/s across, at `z`.
fn uav(s: f64, z: f64, speed: f64) -> Point {
    Point::new(-100.0, -20.0 + speed * s, z)
}

/// 100 radar frames (10 Hz): 8 clutter returns each, uniform over 120 degrees of azimuth
/// behind the rig, 5-300 m, 0-60 m up; a reflector 60 m out, 5 m up, with 1.5 m of noise;
/// and the UAV in every tenth frame (with 1 m of noise) when `flight` gives its height and
/// speed.
fn scene(flight: Option<(f64, f64)>) -> Vec<Detection> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut d = Vec::new();
    for k in 0..100i64 {
        let t = T0 + k * 100_000;
        for _ in 0..8 {
            let az = std::f64::consts::PI + rng.random_range(-1.05..1.05);
            let r = rng.random_range(5.0..300.0);
            d.push(radar(
                t,
                Point::new(r * az.cos(), r * az.sin(), rng.random_range(0.0..60.0)),
            ));
        }
        let n = |rng: &mut rand_chacha::ChaCha8Rng, s: f64| rng.random_range(-s..s);
        d.push(radar(
            t,
            Point::new(
                -60.0 + n(&mut rng, 1.5),
                n(&mut rng, 1.5),
                5.0 + n(&mut rng, 1.5),
            ),
        ));
        if let (Some((z, speed)), true) = (flight, k % 10 == 3) {
            let p = uav(k as f64 * 0.1, z, speed);
            d.push(radar(
                t,
                Point::new(
                    p.x + n(&mut rng, 1.0),
                    p.y + n(&mut rng, 1.0),
                    p.z + n(&mut rng, 1.0),
                ),
            ));
        }
    }
    d
}

#[test]
fn a_sparse_uav_on_its_line_is_found_among_clutter() {
    let dets = scene(Some((40.0, 5.0)));
    let line = find_radar_line(&dets, &cfg()).expect("the UAV's line");
    // The inliers are the UAV's returns (every tenth frame), at least 8 of its 10.
    let on_uav = line
        .inliers
        .iter()
        .filter(|&&i| {
            let d = &dets[i];
            let s = d.t.secs_since(Timestamp::from_micros(T0));
            (d.position - uav(s, 40.0, 5.0)).norm() < 3.0
        })
        .count();
    assert!(on_uav >= 8, "{on_uav} of {}", line.inliers.len());
    assert!(line.inliers.len() <= on_uav + 1, "{:?}", line.inliers);
    // On the flight within the radar's noise: closest mid-way, within the 6 m gate at the ends.
    for (s, within) in [(5.0, 1.0), (0.3, 4.0), (9.3, 4.0)] {
        let t = Timestamp::from_micros(T0 + (s * 1e6) as i64);
        let e = (line.position(t) - uav(s, 40.0, 5.0)).norm();
        assert!(e < within, "at {s} s: {e} m");
    }
    assert!((line.velocity.y - 5.0).abs() < 1.0, "{}", line.velocity);
    // The same search twice gives the same line.
    assert_eq!(find_radar_line(&dets, &cfg()), Some(line));
}

#[test]
fn clutter_a_reflector_a_low_flight_or_a_hover_is_no_line() {
    assert_eq!(find_radar_line(&scene(None), &cfg()), None);
    // The same flight 8 m up lies where reflectors do.
    assert_eq!(find_radar_line(&scene(Some((8.0, 5.0))), &cfg()), None);
    // A hover has no speed.
    assert_eq!(find_radar_line(&scene(Some((40.0, 0.0))), &cfg()), None);
    // Nor do lidar detections count.
    let lidar: Vec<Detection> = scene(Some((40.0, 5.0)))
        .into_iter()
        .map(|d| Detection {
            sensor: Sensor::Avia,
            ..d
        })
        .collect();
    assert_eq!(find_radar_line(&lidar, &cfg()), None);
}
