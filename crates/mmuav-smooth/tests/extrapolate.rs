//! End extrapolation strategies.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_core::Point;
use mmuav_smooth::extrapolate::{Extrapolation, Extrapolator, Side};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn bounded(max_speed: f64, ground_z: Option<f64>) -> Extrapolation {
    Extrapolation::BoundedVelocity {
        max_speed,
        tau_s: 1.5,
        window_s: 1.0,
        ground_z,
    }
}

#[test]
fn bounded_velocity_never_exceeds_max_speed() {
    // A track moving at 30 m/s, three times the bound, plus noise.
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let noise = Normal::new(0.0, 0.2).unwrap();
    let times: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
    let pts: Vec<Point> = times
        .iter()
        .map(|&t| Point::new(30.0 * t + noise.sample(&mut rng), -12.0 * t, 5.0 + 2.0 * t))
        .collect();
    for side in [Side::End, Side::Start] {
        let ex = Extrapolator::new(&bounded(10.0, None), &times, &pts, side).unwrap();
        let dir = if side == Side::End { 1.0 } else { -1.0 };
        let anchor = if side == Side::End {
            times[49]
        } else {
            times[0]
        };
        let h = 0.01;
        let mut prev = ex.at(anchor);
        for i in 1..2000 {
            let p = ex.at(anchor + dir * i as f64 * h);
            let speed = (p - prev).norm() / h;
            assert!(speed <= 10.0 * (1.0 + 1e-9), "speed {speed} at step {i}");
            prev = p;
        }
        // Settles: total excursion <= max_speed * tau.
        assert!((ex.at(anchor + dir * 100.0) - ex.at(anchor)).norm() <= 15.0 + 1e-9);
    }
}

/// 5 m/s along x until t = 8 s, linear deceleration to a hover at t = 11 s.
fn stopping_x(t: f64) -> f64 {
    if t <= 8.0 {
        5.0 * t
    } else if t <= 11.0 {
        let u = t - 8.0;
        40.0 + 5.0 * u - 5.0 / 6.0 * u * u
    } else {
        40.0 + 7.5
    }
}

#[test]
fn bounded_velocity_beats_linear_on_a_stopping_uav() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let noise = Normal::new(0.0, 0.05).unwrap();
    // Observed until t = 10 s (still decelerating, 1.67 m/s), queried 5 s later.
    let times: Vec<f64> = (0..=100).map(|i| i as f64 * 0.1).collect();
    let pts: Vec<Point> = times
        .iter()
        .map(|&t| {
            Point::new(
                stopping_x(t) + noise.sample(&mut rng),
                3.0 + noise.sample(&mut rng),
                20.0,
            )
        })
        .collect();
    let truth = Point::new(stopping_x(15.0), 3.0, 20.0);
    let err = |s: Extrapolation| {
        let ex = Extrapolator::new(&s, &times, &pts, Side::End).unwrap();
        (ex.at(15.0) - truth).norm()
    };
    let e_bounded = err(bounded(10.0, None));
    let e_linear = err(Extrapolation::Linear);
    let e_hold = err(Extrapolation::Hold);
    assert!(
        e_bounded < e_linear,
        "bounded {e_bounded} vs linear {e_linear}"
    );
    assert!(e_bounded < 3.5, "bounded error {e_bounded}");
    assert!(e_hold < 1.0, "hold error {e_hold}");
}

#[test]
fn linear_and_hold_follow_their_definitions() {
    let times = [0.0, 1.0, 2.0];
    let pts = [
        Point::new(0.0, 0.0, 0.0),
        Point::new(1.0, 0.0, 0.0),
        Point::new(3.0, 1.0, 0.0),
    ];
    let lin = Extrapolator::new(&Extrapolation::Linear, &times, &pts, Side::End).unwrap();
    assert!((lin.at(4.0) - Point::new(7.0, 3.0, 0.0)).norm() < 1e-12);
    let lin_s = Extrapolator::new(&Extrapolation::Linear, &times, &pts, Side::Start).unwrap();
    assert!((lin_s.at(-2.0) - Point::new(-2.0, 0.0, 0.0)).norm() < 1e-12);
    let hold = Extrapolator::new(&Extrapolation::Hold, &times, &pts, Side::End).unwrap();
    assert_eq!(hold.at(100.0), pts[2]);
    // Inside the track the anchor is returned.
    assert_eq!(lin.at(1.0), pts[2]);
}

#[test]
fn ground_bound_and_ar_strategy() {
    // Descending at 1.5 m/s, 0.65 m above the ground (z = 0) at the last sample.
    let times: Vec<f64> = (0..30).map(|i| i as f64 * 0.1).collect();
    let pts: Vec<Point> = times
        .iter()
        .map(|&t| Point::new(t, 0.0, 5.0 - 1.5 * t))
        .collect();
    let ex = Extrapolator::new(&bounded(10.0, Some(0.0)), &times, &pts, Side::End).unwrap();
    let free = Extrapolator::new(&bounded(10.0, None), &times, &pts, Side::End).unwrap();
    assert!(
        free.at(10.0).z < -1.0,
        "without the bound it would go underground"
    );
    for i in 0..100 {
        assert!(ex.at(2.9 + i as f64 * 0.1).z >= 0.0);
    }
    assert_eq!(ex.at(10.0).z, 0.0);
    let ar = Extrapolator::new(&Extrapolation::Ar, &times, &pts, Side::End).unwrap();
    let p = ar.at(3.5);
    assert!(p.coords.iter().all(|v| v.is_finite()));
    // A straight line continues (roughly) straight under AR.
    assert!((p.x - 3.5).abs() < 0.3, "{p:?}");
}

#[test]
fn rejects_bad_input() {
    let p = [Point::origin(), Point::origin()];
    assert!(Extrapolator::new(&Extrapolation::Linear, &[], &[], Side::End).is_err());
    assert!(Extrapolator::new(&Extrapolation::Linear, &[0.0, 0.0], &p, Side::End).is_err());
    assert!(Extrapolator::new(&Extrapolation::Linear, &[0.0], &p, Side::End).is_err());
    let one = Extrapolator::new(&Extrapolation::Linear, &[0.0], &p[..1], Side::End).unwrap();
    assert_eq!(one.at(5.0), Point::origin());
}

#[test]
fn a_uav_that_reaches_the_ground_stays_where_it_touched_down() {
    // A take-off seen from 0.5 m above the ground (z = 0) on: climbing at 1 m/s while it
    // drifts 3 m/s across. Before its first sample it sat where it left the ground, 0.5 s of
    // flight back along its path, not 3 m/s further back along the ground.
    let times: Vec<f64> = (0..20).map(|i| 4.0 + i as f64 * 0.1).collect();
    let pts: Vec<Point> = times
        .iter()
        .map(|&t| Point::new(3.0 * (t - 4.0), 1.0, 0.5 + (t - 4.0)))
        .collect();
    let ex = Extrapolator::new(&bounded(10.0, Some(0.0)), &times, &pts, Side::Start).unwrap();
    let at_rest = ex.at(0.0);
    assert_eq!(at_rest.z, 0.0);
    // 0.5 m down at a decaying 1 m/s takes a little over 0.5 s: about 1.6 m back across.
    assert!(at_rest.x < -1.4 && at_rest.x > -2.0, "{at_rest:?}");
    assert_eq!(ex.at(1.0), at_rest, "it rests, it does not slide");
    // Without the ground it goes on back across and below it.
    let free = Extrapolator::new(&bounded(10.0, None), &times, &pts, Side::Start).unwrap();
    assert!(free.at(0.0).x < -3.0 && free.at(0.0).z < -0.5);
    // A landing at the end is the same in forward time, and a flight that never comes down
    // (climbing at the end) is unbounded across.
    let land: Vec<Point> = pts.iter().rev().copied().collect();
    let landed = Extrapolator::new(&bounded(10.0, Some(0.0)), &times, &land, Side::End).unwrap();
    assert_eq!(landed.at(20.0), landed.at(30.0));
    assert!(landed.at(20.0).z.abs() < 1e-9);
    let up = Extrapolator::new(&bounded(10.0, Some(0.0)), &times, &pts, Side::End).unwrap();
    assert!(up.at(20.0).x > up.at(10.0).x);
    // On or under the ground and coming down: it rests at once.
    let low: Vec<Point> = pts
        .iter()
        .map(|p| Point::new(p.x, p.y, p.z - 0.6))
        .collect();
    let ex = Extrapolator::new(&bounded(10.0, Some(0.0)), &times, &low, Side::Start).unwrap();
    assert_eq!(ex.at(0.0), Point::new(low[0].x, low[0].y, 0.0));
}
