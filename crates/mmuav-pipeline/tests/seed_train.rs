//! The seed method's training samples on simulated sequences, and a tiny end-to-end fit.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

use std::path::Path;

use mmuav_core::Modality;
use mmuav_io::Dataset;
use mmuav_pipeline::seed::train::{
    fit_seed_lstm, sequence_windows, validation_sequences, LABEL_RADIUS_M,
};
use mmuav_pipeline::train::TrainOptions;
use mmuav_sim::SimConfig;

fn split(dir: &Path, n: usize, seed: u64) -> Vec<mmuav_io::Sequence> {
    let cfg = SimConfig {
        train: n,
        val: 0,
        test: 0,
        seconds: 6.0,
        pad: false,
        seed,
        camera: mmuav_sim::config::CameraSimConfig {
            enabled: false,
            ..Default::default()
        },
        ..SimConfig::default()
    };
    mmuav_sim::write_dataset(&cfg, dir, &|_| {}).unwrap();
    Dataset::open(&dir.join("train")).unwrap().sequences
}

#[test]
fn windows_are_labelled_by_the_truth_nearest_their_first_frame() {
    let dir = tempfile::tempdir().unwrap();
    let seqs = split(dir.path(), 2, 21);
    let (mut pos, mut neg) = (0, 0);
    for seq in &seqs {
        let (frames, _) = seq.load_points(Modality::Lidar360).unwrap();
        let truth = seq.ground_truth().unwrap();
        let windows = sequence_windows(seq).unwrap();
        // Non-overlapping windows only, keyed by their first frame.
        assert!(windows.len() <= frames.len() / 20);
        for w in &windows {
            let k = frames.iter().position(|f| f.t == w.key).unwrap();
            assert_eq!(k % 20, 0, "a window starts at frame {k}");
            // The truth used is the nearest one in time (checked by a plain scan).
            let best = truth.iter().map(|g| g.t.abs_diff(w.key)).min().unwrap();
            assert_eq!(w.truth.t.abs_diff(w.key), best);
            for (c, uav) in &w.clusters {
                assert!(c.features.len() <= 20 && !c.features.is_empty());
                let near = c
                    .means
                    .iter()
                    .flatten()
                    .map(|m| (m - w.truth.value).norm())
                    .fold(f64::INFINITY, f64::min);
                if *uav {
                    assert!(
                        near <= LABEL_RADIUS_M,
                        "a UAV cluster {near} m from the truth"
                    );
                    pos += 1;
                } else {
                    assert!(near > LABEL_RADIUS_M, "background {near} m from the truth");
                    neg += 1;
                }
            }
        }
    }
    assert!(pos > 0, "the simulated UAV gives positive clusters");
    assert!(neg > 0, "and the scene gives background clusters");
}

#[test]
fn a_tiny_fit_trains_and_holds_out_a_sequence() {
    let dir = tempfile::tempdir().unwrap();
    let seqs = split(dir.path(), 3, 22);
    let refs: Vec<&mmuav_io::Sequence> = seqs.iter().collect();
    let val = validation_sequences(&refs, 7);
    assert_eq!(val.len(), 1, "20 % of 3, at least one");
    assert_eq!(val, validation_sequences(&refs, 7), "deterministic");
    let opts = TrainOptions {
        seed_epochs: 3,
        ..TrainOptions::default()
    };
    let (model, report) = fit_seed_lstm(&seqs, &opts, &|_| {}).unwrap();
    assert_eq!((report.train_sequences, report.val_sequences), (2, 1));
    assert!(report.positives > 0 && report.positives < report.samples);
    assert_eq!(report.fit.n_train + report.fit.n_val, report.samples);
    assert!((1..=3).contains(&report.fit.best_epoch));
    assert!(report.fit.val_loss.is_some_and(f32::is_finite));
    let (again, _) = fit_seed_lstm(&seqs, &opts, &|_| {}).unwrap();
    assert_eq!(model, again, "same data and seed, same weights");
}
