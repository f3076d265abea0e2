//! The ablation's oracle and association figures on a tiny simulated split, with the shipped
//! default models: the full step's oracle (true association instead of the classifier's) scores
//! about as well as the step or better, the figures are shares, and the step itself scores as
//! the plain run of the full method does.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_eval::evaluate;
use mmuav_io::csv::read_results;
use mmuav_io::Dataset;
use mmuav_pipeline::ablation::{ladder, Ablation, AblationConfig, Quiet};
use mmuav_pipeline::query::by_sequence;
use mmuav_pipeline::run::{run_dataset, submission_rows};
use mmuav_pipeline::{Method, PipelineConfig, PipelineModels};
use mmuav_sim::{FlightProfile, SimConfig};

#[test]
fn the_full_steps_oracle_is_no_worse_and_its_figures_are_shares() {
    let dir = tempfile::tempdir().unwrap();
    let sim = SimConfig {
        train: 0,
        val: 0,
        test: 3,
        seconds: 5.0,
        pad: false,
        seed: 21,
        flight: FlightProfile::Easy,
        camera: mmuav_sim::config::CameraSimConfig {
            enabled: false,
            ..Default::default()
        },
        ..SimConfig::default()
    };
    mmuav_sim::write_dataset(&sim, dir.path(), &|_| {}).unwrap();
    let models = PipelineModels::load(&mmuav_pipeline::models::default_dir()).unwrap();
    let ab = Ablation::open(dir.path(), "test", AblationConfig::default()).unwrap();
    let full = *ladder().last().unwrap();
    let row = ab.run_step(&full, &models, &Quiet).unwrap();

    let oracle = row.oracle_mse.unwrap();
    assert!(oracle.is_finite(), "{row:?}");
    assert!(
        oracle <= row.mse * 1.1 + 0.05,
        "oracle {oracle} m² vs the step's {} m²",
        row.mse
    );
    let names: Vec<&str> = row.per_sequence.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["seq0001", "seq0002", "seq0003"], "{row:?}");
    let share = |v: Option<f64>| v.is_some_and(|v| (0.0..=1.0).contains(&v));
    assert!(share(row.near_truth_used) && share(row.covered), "{row:?}");
    for f in &row.per_sequence {
        assert!(
            f.mse.is_finite() && f.oracle_mse.is_some_and(f64::is_finite),
            "{f:?}"
        );
        assert!(f.near_truth_used.is_none_or(|v| share(Some(v))), "{f:?}");
        assert!(share(f.covered), "{f:?}");
    }
    // The row's figures are the means of the sequences' (all have truth samples here).
    let n = row.per_sequence.len() as f64;
    let mean_covered: f64 = row
        .per_sequence
        .iter()
        .filter_map(|f| f.covered)
        .sum::<f64>()
        / n;
    assert!((row.covered.unwrap() - mean_covered).abs() < 1e-12);
    let truth = read_results(&dir.path().join("test_truth.csv")).unwrap();

    // The ablation's run of the step is the plain run of the full method.
    let seqs = Dataset::open(&dir.path().join("test")).unwrap().sequences;
    let plain = run_dataset(
        &seqs,
        Some(&by_sequence(&truth)),
        &PipelineConfig::method(Method::Full),
        &models,
        &|_| {},
    )
    .unwrap();
    let rep = evaluate(
        &submission_rows(&plain),
        &truth,
        AblationConfig::default().eval,
    )
    .unwrap();
    assert_eq!(rep.mse, row.mse);
}

/// A UAV 3 m up that the classifier doubts throughout (0.01): the full method answers the rig's
/// origin (no track starts, and it is too low for the last-resort pass), while the oracle, told
/// which detections are the UAV's, tracks it.
#[test]
fn the_oracle_tracks_a_uav_the_classifier_doubted() {
    use mmuav_core::{Detection, Point, Sensor, Stamped, Timestamp};
    use mmuav_pipeline::label::{LabelRadius, Truth};
    use mmuav_pipeline::run::finish_scored;
    use mmuav_pipeline::stage::Scored;
    let at = |k: i64| Timestamp::from_micros(1_000_000_000 + k * 100_000);
    let uav = |k: i64| Point::new(-15.0 + 0.2 * k as f64, 6.0, 3.0);
    let detections: Vec<Detection> = (0..100)
        .map(|k| Detection {
            t: at(k),
            position: uav(k),
            sensor: Sensor::Lidar360,
            score: 0.01,
            n_points: 6,
        })
        .collect();
    let keep = vec![false; detections.len()];
    let queries: Vec<Timestamp> = (0..10).map(|k| at(10 * k + 5)).collect();
    let full = PipelineConfig::method(Method::Full);
    let models = PipelineModels::default();
    let step = finish_scored(
        "s",
        Scored { detections, keep },
        None,
        &queries,
        &full,
        &models,
    )
    .unwrap();
    assert!(
        step.positions.iter().all(|p| p.coords.norm() < 1e-9),
        "{:?}",
        step.positions
    );
    let truth = Truth::new(
        (0..100).map(|k| Stamped::new(at(k), uav(k))).collect(),
        500_000,
    );
    let radius = LabelRadius {
        metres: 1.5,
        radar_fraction: 0.08,
    };
    let o = mmuav_pipeline::oracle::answer(&step, None, &truth, &radius, &full, &models).unwrap();
    for (k, p) in (0..10).zip(&o.positions) {
        assert!((p - uav(10 * k + 5)).norm() < 0.5, "{k}: {p}");
    }
}
