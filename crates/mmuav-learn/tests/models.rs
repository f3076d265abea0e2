//! A models directory with all three models.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

mod common;

use mmuav_core::{Point, Vec3};
use mmuav_learn::{BiasModel, CentreConfig, CentreRegressor, CentreTrainConfig, Models};

#[test]
fn models_dir_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let empty = Models::load(dir.path()).unwrap();
    assert!(empty.classifier.is_none() && empty.centre.is_none() && empty.bias.is_none());
    let data = common::centre_dataset(8, 100);
    let centre = CentreRegressor::fit(
        &data,
        &CentreConfig::default(),
        &CentreTrainConfig {
            epochs: 1,
            ..CentreTrainConfig::default()
        },
        &mut |_| {},
    )
    .unwrap();
    let bias = BiasModel::fit(&[(Point::new(1.0, 2.0, 3.0), Vec3::new(0.1, 0.0, 0.0))]).unwrap();
    let models = Models {
        classifier: None,
        centre: Some(centre),
        bias: Some(bias.clone()),
        ..Models::default()
    };
    let sub = dir.path().join("models");
    models.save(&sub).unwrap();
    let back = Models::load(&sub).unwrap();
    assert_eq!(back.bias, Some(bias));
    assert!(back.centre.is_some() && back.classifier.is_none());
    // No temporary files left behind.
    let names: Vec<String> = std::fs::read_dir(&sub)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains("tmp")), "{names:?}");
    assert_eq!(names.len(), 3);
}
