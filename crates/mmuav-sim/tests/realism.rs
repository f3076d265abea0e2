//! Easy simulated sequences (the UAV hovering near the rig, like the real validation sample)
//! have statistics close to the real sample's, both read through `mmuav_io::stats`. Three
//! sequences are pooled, so one unusual random scene cannot decide the outcome (single
//! scenes vary by about ±11 % in Mid-360 points).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_core::{Modality, UavType};
use mmuav_io::stats::{sequence_stats, SequenceStats, StreamStats};
use mmuav_sim::{write_dataset, FlightProfile, SimConfig};
use std::path::PathBuf;

/// Mid-360 median real points a frame: within ±15 % of the real sample's.
const MID360_POINTS_TOL: f64 = 0.15;
/// Message rates (every stream): within ±5 % of the real sample's.
const RATE_TOL: f64 = 0.05;
/// Mid-360 median horizontal range: within ±25 % of the real sample's.
const MID360_HRANGE_MEDIAN_TOL: f64 = 0.25;
/// Mid-360 5 % / 95 % horizontal range: within ±30 % (the near ground edge, the far scene).
const MID360_HRANGE_TAIL_TOL: f64 = 0.30;
/// Mid-360 z: 1 % percentile (ground) within ±0.5 m of the real one; 99 % percentile (tall
/// buildings, trees) between half and twice the real one.
const MID360_Z1_TOL_M: f64 = 0.5;
const MID360_Z99_FACTOR: f64 = 2.0;
/// Avia: nearly empty (median at most 5 points a frame), but 50-400 points while the UAV
/// hovers ~2 m above the rig (the real sample peaks at 178).
const AVIA_MEDIAN_MAX: usize = 5;
const AVIA_MAX_RANGE: (usize, usize) = (50, 400);
/// Radar: at most 20 points a message, ~15 Hz, and a fraction of empty messages in
/// [0.15, 0.7] (the real sample: 54 of 132 = 0.41).
const RADAR_MAX_POINTS: usize = 20;
const RADAR_RATE_HZ: f64 = 15.0;
const RADAR_EMPTY_FRACTION: (f64, f64) = (0.15, 0.7);
/// Easy sequences pooled.
const SEQUENCES: usize = 3;
/// Ground truth at ~10 Hz (±5 %).
const TRUTH_RATE_HZ: f64 = 10.0;

fn real_sample() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/mmaud-val-seq1")
}

fn stream(s: &SequenceStats, m: Modality) -> &StreamStats {
    s.stream(m)
        .unwrap_or_else(|| panic!("{} has no {m} stream", s.path))
}

fn within(sim: f64, real: f64, tol: f64) -> bool {
    (sim - real).abs() <= tol * real.abs()
}

#[test]
fn easy_sequence_looks_like_the_real_sample() {
    let real_dir = real_sample();
    if !real_dir.is_dir() {
        eprintln!("SKIPPED: real sample not found at {real_dir:?}");
        return;
    }
    let real = sequence_stats(&real_dir).unwrap();
    let cfg = SimConfig {
        train: SEQUENCES,
        val: 0,
        test: 0,
        seconds: 8.7,
        seed: 2024,
        flight: FlightProfile::Easy,
        uav: Some(UavType::Mavic3),
        camera: mmuav_sim::CameraSimConfig {
            enabled: false,
            ..Default::default()
        },
        ..SimConfig::default()
    };
    let dir = tempfile::tempdir().unwrap();
    write_dataset(&cfg, dir.path(), &|_| {}).unwrap();
    let sim = sequence_stats(&dir.path().join("train")).unwrap();
    assert_eq!(sim.sequences, SEQUENCES);
    let report = format!("real: {real:#?}\nsim: {sim:#?}");

    check_mid360(&real, &sim, &report);
    for m in Modality::POINT_SENSORS {
        let (r, s) = (stream(&real, m), stream(&sim, m));
        assert!(
            within(s.rate_hz, r.rate_hz, RATE_TOL),
            "{m} rate {} vs real {}",
            s.rate_hz,
            r.rate_hz
        );
    }

    check_avia(&sim, &report);
    check_radar(&sim, &report);
    assert!(
        within(sim.truth_rate_hz, TRUTH_RATE_HZ, 0.05),
        "truth rate {}",
        sim.truth_rate_hz
    );
    eprintln!("{report}");
}

/// Mid-360: median points, horizontal range and height percentiles near the real sample's,
/// no empty frame, the real row counts.
fn check_mid360(real: &SequenceStats, sim: &SequenceStats, report: &str) {
    let (rm, sm) = (
        stream(real, Modality::Lidar360),
        stream(sim, Modality::Lidar360),
    );
    assert!(
        within(
            sm.points_median as f64,
            rm.points_median as f64,
            MID360_POINTS_TOL
        ),
        "Mid-360 median points {} vs real {}\n{report}",
        sm.points_median,
        rm.points_median
    );
    assert_eq!(sm.empty_frames, 0);
    assert!(
        within(
            sm.hrange_p5_50_95[1],
            rm.hrange_p5_50_95[1],
            MID360_HRANGE_MEDIAN_TOL
        ),
        "Mid-360 median horizontal range\n{report}"
    );
    for i in [0, 2] {
        assert!(
            within(
                sm.hrange_p5_50_95[i],
                rm.hrange_p5_50_95[i],
                MID360_HRANGE_TAIL_TOL
            ),
            "Mid-360 horizontal range percentile #{i}\n{report}"
        );
    }
    assert!(
        (sm.z_p1_50_95_99[0] - rm.z_p1_50_95_99[0]).abs() <= MID360_Z1_TOL_M,
        "Mid-360 z 1%\n{report}"
    );
    let z99 = (sm.z_p1_50_95_99[3], rm.z_p1_50_95_99[3]);
    assert!(
        z99.0 >= z99.1 / MID360_Z99_FACTOR && z99.0 <= z99.1 * MID360_Z99_FACTOR,
        "Mid-360 z 99%\n{report}"
    );
    assert!(
        [19968, 20064].contains(&sm.rows_min) && [19968, 20064].contains(&sm.rows_max),
        "Mid-360 rows\n{report}"
    );
}

/// Avia: nearly empty, but many points while the UAV hovers above the rig; full rows.
fn check_avia(sim: &SequenceStats, report: &str) {
    let sa = stream(sim, Modality::Avia);
    assert!(
        sa.points_median <= AVIA_MEDIAN_MAX,
        "Avia median {}\n{report}",
        sa.points_median
    );
    assert!(
        (AVIA_MAX_RANGE.0..=AVIA_MAX_RANGE.1).contains(&sa.points_max),
        "Avia max {}\n{report}",
        sa.points_max
    );
    assert_eq!((sa.rows_min, sa.rows_max), (24000, 24000));
}

/// Radar: few points a message, its rate, a share of empty messages, and the UAV seen.
fn check_radar(sim: &SequenceStats, report: &str) {
    let sr = stream(sim, Modality::Radar);
    assert!(sr.points_max <= RADAR_MAX_POINTS);
    assert!(
        within(sr.rate_hz, RADAR_RATE_HZ, RATE_TOL),
        "radar rate {}",
        sr.rate_hz
    );
    let empty = sr.empty_frames as f64 / sr.frames as f64;
    assert!(
        (RADAR_EMPTY_FRACTION.0..=RADAR_EMPTY_FRACTION.1).contains(&empty),
        "radar empty fraction {empty}\n{report}"
    );
    assert!(sr.points_max >= 5, "the radar never saw the UAV\n{report}");
}
