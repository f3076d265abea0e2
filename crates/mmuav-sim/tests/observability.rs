//! Sequences are observable by default: every default (mixed) sequence has the UAV within the
//! sensors' coverage for at least `min_observed_fraction` of its ground-truth times (or is a
//! reported, rare best-of-N fallback), stretches out of view remain, the cheap check agrees
//! exactly with the full simulation, and `min_observed_fraction = 0` gives the old sequences.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_sim::sensors::Schedule;
use mmuav_sim::{plan_sequence, sensor_models, simulate_sequence, SimConfig, Split};
use rayon::prelude::*;

const SEQUENCES: usize = 20;

fn fractions(cfg: &SimConfig) -> Vec<(f64, usize, bool)> {
    (0..SEQUENCES)
        .into_par_iter()
        .map(|i| {
            let plan = plan_sequence(cfg, Split::Train, i);
            (
                plan.observability(),
                plan.flight_attempts,
                plan.observability_fallback,
            )
        })
        .collect()
}

#[test]
fn default_sequences_are_observable_but_not_always_in_view() {
    let cfg = SimConfig::default();
    assert!(cfg.min_observed_fraction > 0.0);
    let got = fractions(&cfg);
    let fallbacks = got.iter().filter(|g| g.2).count();
    for (i, &(f, n, fallback)) in got.iter().enumerate() {
        assert!((0.0..=1.0).contains(&f), "seq {i}: {f}");
        assert!(
            f >= cfg.min_observed_fraction || fallback,
            "seq {i}: observed fraction {f} below {} after {n} flights, not reported",
            cfg.min_observed_fraction
        );
        assert!(
            (1..=cfg.flight_attempts).contains(&n),
            "seq {i}: {n} flights"
        );
    }
    assert!(
        fallbacks <= 1,
        "{fallbacks} of {SEQUENCES} best-of-N fallbacks"
    );
    let partial = got.iter().filter(|g| g.0 < 0.95).count();
    assert!(
        partial >= 3,
        "only {partial} of {SEQUENCES} sequences have stretches out of view: {got:?}"
    );
    assert!(got.iter().any(|g| g.1 > 1), "no flight was ever redrawn");
}

#[test]
fn disabled_check_gives_the_first_flights_back() {
    let on = SimConfig::default();
    let off = SimConfig {
        min_observed_fraction: 0.0,
        ..SimConfig::default()
    };
    let got = fractions(&off);
    assert!(got.iter().all(|g| g.1 == 1 && !g.2), "{got:?}");
    // Without the check some sequences have the UAV out of view nearly all the time.
    assert!(
        got.iter().any(|g| g.0 < on.min_observed_fraction),
        "{got:?}"
    );
    let mut redrawn = 0;
    for i in 0..SEQUENCES {
        let a = plan_sequence(&on, Split::Train, i);
        let b = plan_sequence(&off, Split::Train, i);
        if a.flight_attempts == 1 {
            // The first flight qualified: nothing changes but the setting itself.
            assert_eq!(a.config.min_observed_fraction, on.min_observed_fraction);
            let b = mmuav_sim::SequencePlan {
                config: a.config.clone(),
                ..b
            };
            assert_eq!(a, b, "seq {i}");
        } else {
            // Only the flight is redrawn: same kind, UAV, scene, clutter and truth clock.
            redrawn += 1;
            assert_ne!(a.world.trajectory, b.world.trajectory, "seq {i}");
            assert_eq!(
                (a.uav, a.flight, &a.world.scene, &a.world.actors),
                (b.uav, b.flight, &b.world.scene, &b.world.actors),
                "seq {i}"
            );
            let times =
                |p: &mmuav_sim::SequencePlan| p.truth.iter().map(|s| s.t).collect::<Vec<_>>();
            assert_eq!(times(&a), times(&b), "seq {i}");
        }
    }
    assert!(redrawn > 0);
}

#[test]
fn the_check_agrees_with_the_full_simulation() {
    let on = SimConfig::default();
    let off = SimConfig {
        min_observed_fraction: 0.0,
        ..SimConfig::default()
    };
    // Seeds 2024, train: 6 is redrawn (first flight: UAV out of view), 7 and 18 are close
    // to the minimum, 2 is an easy hover.
    for i in [2, 6, 7, 18] {
        let plan = plan_sequence(&on, Split::Train, i);
        let seq = simulate_sequence(&on, Split::Train, i);
        assert_eq!(seq.observed_fraction, plan.observability(), "seq {i}");
        assert_eq!(seq.flight_attempts, plan.flight_attempts, "seq {i}");
        assert_eq!(seq.world, plan.world, "seq {i}");
        // The frames reused from the check are the ones a plain run makes.
        let (mid, avia, radar) = sensor_models(&on);
        assert_eq!(seq.lidar_360, plan.observe(&mid), "seq {i}");
        assert_eq!(seq.avia, plan.observe(&avia), "seq {i}");
        assert_eq!(seq.radar, plan.observe(&radar), "seq {i}");
        if plan.flight_attempts == 1 {
            assert_eq!(seq, simulate_sequence(&off, Split::Train, i), "seq {i}");
        }
    }
}

#[test]
fn the_fast_paths_bound_the_real_uav_returns() {
    use mmuav_sim::FlightProfile::{Easy, Local, Overhead};
    let (mut mid_hits, mut avia_hits) = (0, 0);
    for (flight, i) in [
        (Local, 0),
        (Local, 1),
        (Local, 2),
        (Overhead, 0),
        (Overhead, 1),
        (Easy, 0),
    ] {
        let cfg = SimConfig {
            seconds: 4.0,
            flight,
            min_observed_fraction: 0.0,
            ..SimConfig::default()
        };
        let (mid, avia, _) = sensor_models(&cfg);
        let plan = plan_sequence(&cfg, Split::Val, i);
        let ms = Schedule::of(&mid, &plan.world, plan.seed, plan.duration_us);
        for (k, &t) in ms.ticks.iter().enumerate() {
            let f = ms.frame(&mid, &plan.world, k).unwrap();
            let bound = mid.uav_ray_bound(&plan.world, t, &mut ms.frame_rng(k));
            assert!(
                f.uav_points <= bound,
                "seq {i} frame {k}: {} > {bound}",
                f.uav_points
            );
            mid_hits += f.uav_points;
        }
        let avs = Schedule::of(&avia, &plan.world, plan.seed, plan.duration_us);
        for (k, &t) in avs.ticks.iter().enumerate() {
            let f = avs.frame(&avia, &plan.world, k).unwrap();
            if !avia.uav_may_be_in_view(&plan.world, t) {
                assert_eq!(f.uav_points, 0, "seq {i} frame {k}");
            }
            avia_hits += f.uav_points;
        }
    }
    assert!(mid_hits > 20 && avia_hits > 0, "{mid_hits} {avia_hits}");
}

#[test]
fn the_check_does_not_depend_on_threads() {
    let cfg = SimConfig::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for i in [6, 14] {
        let a = plan_sequence(&cfg, Split::Train, i);
        let b = pool.install(|| plan_sequence(&cfg, Split::Train, i));
        assert_eq!(a, b, "seq {i}");
    }
}

#[test]
fn summaries_report_the_observed_fraction() {
    let cfg = SimConfig {
        train: 1,
        val: 1,
        test: 0,
        seconds: 3.0,
        pad: false,
        camera: mmuav_sim::CameraSimConfig {
            enabled: false,
            ..Default::default()
        },
        ..SimConfig::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let summary = mmuav_sim::write_dataset(&cfg, dir.path(), &|_| {}).unwrap();
    for s in &summary.sequences {
        assert!((0.0..=1.0).contains(&s.observed_fraction), "{s:?}");
        assert!(s.flight_attempts >= 1);
        let seq = simulate_sequence(&cfg, s.split, 0);
        assert_eq!(s.observed_fraction, seq.observed_fraction);
    }
    // Summaries written before these fields existed still read.
    let old = r#"{"split":"train","name":"seq0001","uav":"Mavic3","flight":"easy",
        "lidar_360_frames":1,"avia_frames":1,"radar_frames":1,"truth_samples":1,"files":3}"#;
    let s: mmuav_sim::SequenceSummary = serde_json::from_str(old).unwrap();
    assert_eq!(
        (
            s.observed_fraction,
            s.flight_attempts,
            s.observability_fallback
        ),
        (0.0, 1, false)
    );
}

#[test]
fn observability_settings_are_validated() {
    for (m, n) in [(-0.1, 12), (1.5, 12), (f64::NAN, 12), (0.6, 0)] {
        let cfg = SimConfig {
            min_observed_fraction: m,
            flight_attempts: n,
            ..SimConfig::default()
        };
        assert!(cfg.validate().is_err(), "{m} {n}");
    }
    let json: SimConfig = serde_json::from_str(r#"{"min_observed_fraction": 0}"#).unwrap();
    assert_eq!(json.min_observed_fraction, 0.0);
    assert_eq!(json.flight_attempts, SimConfig::default().flight_attempts);
}
