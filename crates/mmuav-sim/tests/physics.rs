//! Physical sanity of the simulation: Avia returns on the UAV thin out with range, flights
//! respect the altitude and speed limits, ground truth ticks at ~10 Hz, the radar never
//! exceeds 20 points, the lidar bias is small near the rig and large high up, and the
//! returns on the UAV lie on its sensor-facing side.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_core::{Point, UavType};
use mmuav_sim::{lidar_bias, plan_sequence, sensor_models, FlightProfile, SimConfig, Split};

/// Points within this distance of the true centre count as UAV returns (size + bias).
const UAV_RADIUS_M: f64 = 1.5;
/// Ceiling and speed limit of the flights (the simulator's 10 m/s plus a numerical margin).
const MAX_ALTITUDE_M: f64 = 100.0;
const MAX_SPEED_MPS: f64 = 10.5;
/// Ground-truth rate, Hz, and its tolerance.
const TRUTH_RATE: (f64, f64) = (10.0, 0.05);

fn cfg(profile: FlightProfile, uav: Option<UavType>, seed: u64, seconds: f64) -> SimConfig {
    SimConfig {
        seconds,
        seed,
        flight: profile,
        uav,
        ..SimConfig::default()
    }
}

#[test]
fn avia_uav_returns_fall_with_range() {
    // (range, count) of every Avia frame where the UAV is in the cone.
    let mut samples: Vec<(f64, f64)> = Vec::new();
    for seed in 0..3 {
        let c = cfg(FlightProfile::Overhead, Some(UavType::M30), seed, 12.0);
        let seq = plan_sequence(&c, Split::Train, 0);
        for f in &seq.observe(&sensor_models(&c).1) {
            let p = seq.truth_at(f.t.offset(50_000));
            let r = p.coords.norm();
            let off_axis = (p.z / r).acos().to_degrees();
            if off_axis > 30.0 || r < 1.0 {
                continue;
            }
            let n = f
                .points
                .iter()
                .filter(|q| (*q - p).norm() < UAV_RADIUS_M)
                .count();
            samples.push((r, n as f64));
        }
    }
    let mean_in = |lo: f64, hi: f64| {
        let v: Vec<f64> = samples
            .iter()
            .filter(|s| s.0 >= lo && s.0 < hi)
            .map(|s| s.1)
            .collect();
        assert!(v.len() >= 5, "only {} frames in {lo}..{hi} m", v.len());
        v.iter().sum::<f64>() / v.len() as f64
    };
    let near = mean_in(2.0, 12.0);
    let mid = mean_in(12.0, 30.0);
    let far = mean_in(30.0, 100.0);
    assert!(
        near > 2.0 * mid && mid > far,
        "counts near/mid/far {near:.1}/{mid:.1}/{far:.1}"
    );
    // Log-log slope ~ -2 (range²), fitted on frames with returns.
    let pts: Vec<(f64, f64)> = samples
        .iter()
        .filter(|s| s.1 >= 3.0)
        .map(|s| (s.0.ln(), s.1.ln()))
        .collect();
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let slope = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    assert!((-2.8..=-1.2).contains(&slope), "log-log slope {slope}");
}

#[test]
fn bigger_uavs_give_more_avia_returns() {
    let count = |uav| {
        let c = cfg(FlightProfile::Easy, Some(uav), 4, 2.0);
        let avia = plan_sequence(&c, Split::Train, 0).observe(&sensor_models(&c).1);
        avia.iter().map(|f| f.points.len()).sum::<usize>()
    };
    let small = count(UavType::Phantom4);
    let big = count(UavType::M300);
    assert!(
        big as f64 > 3.0 * small as f64,
        "Phantom 4 {small}, M300 {big}"
    );
}

#[test]
fn flights_respect_limits_and_truth_ticks_at_10_hz() {
    for seed in 0..6 {
        for profile in [
            FlightProfile::Mixed,
            FlightProfile::Far,
            FlightProfile::Local,
            FlightProfile::Overhead,
        ] {
            let c = cfg(profile, None, seed, 10.0);
            let seq = plan_sequence(&c, Split::Test, 0);
            let truth = &seq.truth;
            let span = truth.last().unwrap().t.secs_since(truth[0].t);
            let rate = (truth.len() - 1) as f64 / span;
            assert!(
                (rate - TRUTH_RATE.0).abs() <= TRUTH_RATE.0 * TRUTH_RATE.1,
                "truth rate {rate}"
            );
            for w in truth.windows(2) {
                let dt = w[1].t.secs_since(w[0].t);
                assert!(dt > 0.09 && dt < 0.11, "truth step {dt}");
                let v = (w[1].value - w[0].value).norm() / dt;
                assert!(v <= MAX_SPEED_MPS, "{profile:?} seed {seed}: speed {v}");
                assert!(w[1].value.z <= MAX_ALTITUDE_M);
            }
            // The continuous flight, finely sampled.
            let mut prev = seq.truth_at(seq.start);
            for k in 1..=1000 {
                let p = seq.truth_at(seq.start.offset(k * 10_000));
                assert!(p.z <= MAX_ALTITUDE_M);
                assert!(
                    (p - prev).norm() / 0.01 <= MAX_SPEED_MPS,
                    "{profile:?} seed {seed}"
                );
                prev = p;
            }
            for f in &seq.observe(&sensor_models(&c).2) {
                assert!(f.points.len() <= 20);
            }
        }
    }
}

#[test]
fn mixed_flights_vary_and_reach_far_and_high() {
    let c = cfg(FlightProfile::Mixed, None, 1, 10.0);
    let mut max_alt: f64 = 0.0;
    let mut max_h: f64 = 0.0;
    let mut kinds = std::collections::BTreeSet::new();
    let mut types = std::collections::BTreeSet::new();
    for i in 0..24 {
        let seq = plan_sequence(&c, Split::Train, i);
        kinds.insert(format!("{:?}", seq.flight));
        types.insert(seq.uav);
        for k in 0..100 {
            let p: Point = seq.truth_at(seq.start.offset(k * 100_000));
            max_alt = max_alt.max(p.z);
            max_h = max_h.max(p.x.hypot(p.y));
        }
    }
    assert!(kinds.len() >= 3, "{kinds:?}");
    assert!(types.len() >= 3, "{types:?}");
    assert!(max_h > 30.0, "max horizontal distance {max_h}");
    assert!(max_alt > 10.0, "max altitude {max_alt}");
}

#[test]
fn lidar_bias_is_smooth_small_near_and_large_high() {
    let near = lidar_bias(&Point::new(-1.0, 0.0, 1.6), 1.0).norm();
    let high = lidar_bias(&Point::new(60.0, 40.0, 95.0), 1.0).norm();
    assert!(near < 0.2, "{near}");
    assert!((0.5..=1.0).contains(&high), "{high}");
    assert_eq!(lidar_bias(&Point::new(60.0, 40.0, 95.0), 0.0).norm(), 0.0);
    let a = lidar_bias(&Point::new(20.0, 5.0, 30.0), 1.0);
    let b = lidar_bias(&Point::new(20.1, 5.0, 30.0), 1.0);
    assert!((a - b).norm() < 0.01);
}

#[test]
fn uav_returns_lie_on_the_sensor_side() {
    // Bias off: Avia returns of a hovering UAV sit below its centre, towards the sensor.
    let c = SimConfig {
        lidar_bias_scale: 0.0,
        ..cfg(FlightProfile::Easy, Some(UavType::M300), 9, 1.5)
    };
    let seq = plan_sequence(&c, Split::Train, 0);
    let mut below = 0;
    let mut total = 0;
    for f in &seq.observe(&sensor_models(&c).1) {
        let p = seq.truth_at(f.t.offset(50_000));
        for q in f.points.iter().filter(|q| (*q - p).norm() < 1.0) {
            total += 1;
            if q.coords.norm() < p.coords.norm() {
                below += 1;
            }
        }
    }
    assert!(total > 100, "{total}");
    assert!(below as f64 > 0.95 * total as f64, "{below} of {total}");
}
