//! The PointNet centre regressor on clusters that show only their sensor-facing hemisphere.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

mod common;

use mmuav_core::Point;
use mmuav_learn::{CentreConfig, CentreRegressor, CentreTrainConfig, LearnError, TrainEvent};

#[test]
fn beats_geometric_mean_and_survives_save_load() {
    let data = common::centre_dataset(1, 1500);
    let train = CentreTrainConfig {
        epochs: 25,
        seed: 2,
        ..CentreTrainConfig::default()
    };
    let mut rmse = None;
    let reg = CentreRegressor::fit(&data, &CentreConfig::default(), &train, &mut |e| {
        if let TrainEvent::Epoch(r) = e {
            rmse = r.val_rmse;
        }
    })
    .unwrap();
    assert!(rmse.is_some());
    let test = common::centre_dataset(2, 300);
    let refs: Vec<&[Point]> = test.iter().map(|s| s.0.as_slice()).collect();
    let off = reg.predict(&refs).unwrap();
    let centres = reg.predict_centres(&refs).unwrap();
    let (mut e_reg, mut e_mean) = (0.0, 0.0);
    for ((o, (pts, truth_off)), c) in off.iter().zip(&test).zip(&centres) {
        e_reg += (o - truth_off).norm();
        e_mean += truth_off.norm();
        let truth = common::mean(pts) + truth_off;
        assert!(((c.unwrap() - truth) - (o - truth_off)).norm() < 1e-9);
    }
    e_reg /= test.len() as f64;
    e_mean /= test.len() as f64;
    assert!(e_reg <= 0.5 * e_mean, "regressed {e_reg} vs mean {e_mean}");
    assert_eq!(reg.predict(&[&[]]).unwrap()[0], mmuav_core::Vec3::zeros());

    let dir = tempfile::tempdir().unwrap();
    reg.save(dir.path()).unwrap();
    let back = CentreRegressor::load(dir.path()).unwrap();
    assert_eq!(back.predict(&refs).unwrap(), off);

    std::fs::write(dir.path().join("centre.safetensors"), b"garbage").unwrap();
    let e = CentreRegressor::load(dir.path()).unwrap_err();
    assert!(e.to_string().contains("centre.safetensors"), "{e}");
    std::fs::remove_file(dir.path().join("centre.json")).unwrap();
    let e = CentreRegressor::load(dir.path()).unwrap_err();
    assert!(matches!(e, LearnError::Io { .. }) && e.to_string().contains("centre.json"));
}

#[test]
fn same_seed_same_model() {
    let data = common::centre_dataset(3, 200);
    let cfg = CentreConfig {
        n_points: 16,
        ..CentreConfig::default()
    };
    let train = CentreTrainConfig {
        epochs: 3,
        seed: 4,
        ..CentreTrainConfig::default()
    };
    let fit = || CentreRegressor::fit(&data, &cfg, &train, &mut |_| {}).unwrap();
    let refs: Vec<&[Point]> = data.iter().map(|s| s.0.as_slice()).collect();
    assert_eq!(fit().predict(&refs).unwrap(), fit().predict(&refs).unwrap());
}
