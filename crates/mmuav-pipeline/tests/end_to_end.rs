//! The pose pipeline end to end on simulated data: train on one simulated split, run on another
//! (a different seed), score against the simulator's truth.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::path::Path;

use mmuav_eval::{evaluate, EvalConfig};
use mmuav_io::csv::{read_results, write_results};
use mmuav_io::Dataset;
use mmuav_pipeline::query::by_sequence;
use mmuav_pipeline::run::{run_dataset, submission_rows};
use mmuav_pipeline::train::{train, TrainOptions};
use mmuav_pipeline::{Method, PipelineConfig, PipelineModels};
use mmuav_sim::{FlightProfile, SimConfig};

fn simulate(dir: &Path, cfg: SimConfig) {
    mmuav_sim::write_dataset(&cfg, dir, &|_| {}).unwrap();
}

fn quick() -> TrainOptions {
    TrainOptions {
        classifier_epochs: 8,
        centre_epochs: 8,
        ..TrainOptions::default()
    }
}

fn trained(root: &Path) -> PipelineModels {
    let base = SimConfig {
        val: 0,
        test: 0,
        seconds: 6.0,
        pad: false,
        camera: mmuav_sim::config::CameraSimConfig {
            enabled: false,
            ..Default::default()
        },
        ..SimConfig::default()
    };
    simulate(
        &root.join("a"),
        SimConfig {
            train: 5,
            seed: 11,
            ..base.clone()
        },
    );
    let ds = Dataset::open(&root.join("a/train")).unwrap();
    let (models, report) = train(&ds.sequences, &quick(), &|_| {}).unwrap();
    assert!(report.full.positives > 50, "{report:?}");
    assert!(report.full.centre_rmse_m <= report.full.centroid_rmse_m, "centre regression must not be worse than the centroid on its own training data: {report:?}");
    models
}

#[test]
fn trains_runs_and_beats_the_original_on_unseen_sequences() {
    let dir = tempfile::tempdir().unwrap();
    let models = trained(dir.path());
    let test = SimConfig {
        train: 0,
        val: 0,
        test: 3,
        seconds: 6.0,
        pad: false,
        seed: 12,
        flight: FlightProfile::Easy,
        camera: mmuav_sim::config::CameraSimConfig {
            enabled: false,
            ..Default::default()
        },
        ..SimConfig::default()
    };
    simulate(&dir.path().join("b"), test);
    let truth = read_results(&dir.path().join("b/test_truth.csv")).unwrap();
    let q = by_sequence(&read_results(&dir.path().join("b/test_timestamps.csv")).unwrap());
    let seqs = Dataset::open(&dir.path().join("b/test")).unwrap().sequences;

    let mut mse = Vec::new();
    for m in [Method::Full, Method::Report] {
        let res = run_dataset(
            &seqs,
            Some(&q),
            &PipelineConfig::method(m),
            &models,
            &|_| {},
        )
        .unwrap();
        let rows = submission_rows(&res);
        assert_eq!(rows.len(), truth.len(), "{m:?}: one row per query");
        assert!(rows.iter().all(|r| r
            .position
            .is_some_and(|p| p.coords.iter().all(|v| v.is_finite()))));
        let rep = evaluate(&rows, &truth, EvalConfig::default()).unwrap();
        assert!(rep.missing.is_empty());
        mse.push(rep.mse);
    }
    let (full, original) = (mse[0], mse[1]);
    assert!(
        full < 1.0,
        "full method on hovering flights near the rig: MSE {full} m²"
    );
    assert!(full <= original, "full {full} vs original {original}");
}

#[test]
fn same_inputs_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let models = trained(dir.path());
    let seqs = Dataset::open(&dir.path().join("a/train"))
        .unwrap()
        .sequences;
    let cfg = PipelineConfig::method(Method::Full);
    let mut bytes = Vec::new();
    for i in 0..2 {
        let res = run_dataset(&seqs[..2], None, &cfg, &models, &|_| {}).unwrap();
        let p = dir.path().join(format!("r{i}.csv"));
        write_results(&p, &submission_rows(&res)).unwrap();
        bytes.push(std::fs::read(&p).unwrap());
    }
    assert!(!bytes[0].is_empty());
    assert_eq!(bytes[0], bytes[1]);
    // Training is deterministic too: the same data and seed give the same model files.
    let ds = Dataset::open(&dir.path().join("a/train")).unwrap();
    let opts = TrainOptions {
        classifier_epochs: 2,
        centre_epochs: 2,
        original: false,
        ..TrainOptions::default()
    };
    let mut files = Vec::new();
    for i in 0..2 {
        let (m, _) = train(&ds.sequences, &opts, &|_| {}).unwrap();
        let d = dir.path().join(format!("m{i}"));
        m.save(&d).unwrap();
        files.push(std::fs::read(d.join("full/classifier.safetensors")).unwrap());
    }
    assert_eq!(files[0], files[1]);
}

#[test]
fn training_without_ground_truth_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    simulate(
        dir.path(),
        SimConfig {
            train: 0,
            val: 1,
            test: 0,
            seconds: 2.0,
            pad: false,
            seed: 5,
            camera: mmuav_sim::config::CameraSimConfig {
                enabled: false,
                ..Default::default()
            },
            ..SimConfig::default()
        },
    );
    let ds = Dataset::open(&dir.path().join("val")).unwrap();
    let err = train(&ds.sequences, &quick(), &|_| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("ground_truth"), "{err}");
}
