//! The feature schema in the model files: recorded on save, checked on load, with errors that
//! name the file and the first differing column; loading from memory equals loading from disk.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

mod common;

use std::path::Path;

use mmuav_core::features::{ClusterSeq, Feature, FEATURES_VERSION};
use mmuav_learn::{
    CentreConfig, CentreRegressor, CentreTrainConfig, Classifier, ClassifierConfig,
    ClassifierTrainConfig, LearnError, MemorySource, Models, Schedule,
};
use serde_json::Value;

fn small_classifier(dir: &Path) -> Classifier {
    let data = common::cluster_dataset(4, 120);
    let cfg = ClassifierConfig {
        hidden: 8,
        attention: 4,
        head_hidden: 4,
        ..ClassifierConfig::default()
    };
    let train = ClassifierTrainConfig {
        schedule: Schedule {
            epochs: 1,
            ..Schedule::default()
        },
        ..ClassifierTrainConfig::default()
    };
    let clf = Classifier::fit(&data, &cfg, &train, &mut |_| {}).unwrap();
    clf.save(dir).unwrap();
    clf
}

/// Rewrites the JSON file `path` through `edit`.
fn edit_json(path: &Path, edit: impl FnOnce(&mut Value)) {
    let mut v: Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    edit(&mut v);
    std::fs::write(path, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
}

fn columns(v: &mut Value) -> &mut Vec<Value> {
    v["schema"]["columns"].as_array_mut().unwrap()
}

/// Loading `dir`'s classifier fails with a schema error naming the file and saying `what`.
fn assert_schema_error(dir: &Path, what: &str) {
    let e = Classifier::load(dir).unwrap_err();
    assert!(matches!(e, LearnError::Schema { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains(&dir.join("classifier.json").display().to_string()),
        "{msg}"
    );
    assert!(msg.contains(what), "{msg}");
}

#[test]
fn the_saved_schema_lists_the_columns_by_name() {
    let dir = tempfile::tempdir().unwrap();
    small_classifier(dir.path());
    let v: Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("classifier.json")).unwrap())
            .unwrap();
    assert_eq!(v["format"], 2);
    assert_eq!(v["schema"]["version"], FEATURES_VERSION);
    let names: Vec<&str> = v["schema"]["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    assert_eq!(names.len(), 15);
    assert_eq!(&names[..3], ["mean_x", "mean_y", "mean_z"]);
    assert_eq!(names[9], "ln1p_count");
    assert_eq!(names[14], "velocity_z");
    assert_eq!(Feature::from_name(names[10]), Some(Feature::Range));
}

#[test]
fn a_reordered_schema_fails_naming_the_file_and_column() {
    let dir = tempfile::tempdir().unwrap();
    small_classifier(dir.path());
    let json = dir.path().join("classifier.json");
    edit_json(&json, |v| columns(v).swap(1, 2));
    assert_schema_error(
        dir.path(),
        "feature column 2 is \"mean_z\" in the file but \"mean_y\" in this build",
    );
}

#[test]
fn a_renamed_or_missing_column_or_other_version_fails() {
    let dir = tempfile::tempdir().unwrap();
    let clf = small_classifier(dir.path());
    let json = dir.path().join("classifier.json");
    edit_json(&json, |v| columns(v)[9] = "count".into());
    assert_schema_error(
        dir.path(),
        "feature column 10 is \"count\" in the file but \"ln1p_count\" in this build",
    );
    clf.save(dir.path()).unwrap();
    edit_json(&json, |v| {
        columns(v).pop();
    });
    assert_schema_error(
        dir.path(),
        "feature column 15 is nothing in the file but \"velocity_z\" in this build",
    );
    clf.save(dir.path()).unwrap();
    edit_json(&json, |v| {
        v["schema"]["version"] = (FEATURES_VERSION + 1).into()
    });
    assert_schema_error(
        dir.path(),
        "feature schema version 2, this build reads version 1",
    );
    // A file from before the schema (format 1) is refused, not guessed at.
    clf.save(dir.path()).unwrap();
    edit_json(&json, |v| {
        v["format"] = 1.into();
        v.as_object_mut().unwrap().remove("schema");
    });
    let e = Classifier::load(dir.path()).unwrap_err();
    assert!(matches!(e, LearnError::Format { .. }), "{e}");
    assert!(
        e.to_string().contains(
            "classifier.json: model format version 1, but this build reads version 2: the file is older"
        ),
        "{e}"
    );
    // A file from a newer build (format 3, or a number past u32) is refused the same way.
    for newer in [3u64, 1 << 40] {
        clf.save(dir.path()).unwrap();
        edit_json(&json, |v| v["format"] = newer.into());
        let e = Classifier::load(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains(&format!(
                "classifier.json: model format version {newer}, but this build reads version 2: the file was written by a newer mmuav"
            )),
            "{e}"
        );
    }
    // Untouched, it loads and predicts as before.
    clf.save(dir.path()).unwrap();
    let seqs: Vec<ClusterSeq> = common::cluster_dataset(9, 20)
        .into_iter()
        .map(|s| s.0)
        .collect();
    let back = Classifier::load(dir.path()).unwrap();
    assert_eq!(back.predict(&seqs).unwrap(), clf.predict(&seqs).unwrap());
}

#[test]
fn the_centre_regressor_checks_its_columns_too() {
    let dir = tempfile::tempdir().unwrap();
    let data = common::centre_dataset(3, 60);
    let train = CentreTrainConfig {
        epochs: 1,
        ..CentreTrainConfig::default()
    };
    let reg = CentreRegressor::fit(&data, &CentreConfig::default(), &train, &mut |_| {}).unwrap();
    reg.save(dir.path()).unwrap();
    edit_json(&dir.path().join("centre.json"), |v| columns(v).reverse());
    let e = CentreRegressor::load(dir.path()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("centre.json")
            && msg.contains("feature column 1 is \"elevation\" in the file but \"range\""),
        "{msg}"
    );
}

#[test]
fn loading_from_memory_equals_loading_from_the_folder() {
    let dir = tempfile::tempdir().unwrap();
    let clf = small_classifier(dir.path());
    let read = |n: &str| std::fs::read(dir.path().join(n)).unwrap();
    let (w, c) = (read("classifier.safetensors"), read("classifier.json"));
    let files: [(&str, &[u8]); 2] = [("classifier.safetensors", &w), ("classifier.json", &c)];
    let mem = Models::read_from(&MemorySource {
        origin: Path::new("<memory>"),
        files: &files,
    })
    .unwrap();
    let disk = Models::load(dir.path()).unwrap();
    assert!(mem.centre.is_none() && mem.bias.is_none());
    let seqs: Vec<ClusterSeq> = common::cluster_dataset(9, 20)
        .into_iter()
        .map(|s| s.0)
        .collect();
    let p = clf.predict(&seqs).unwrap();
    assert_eq!(mem.classifier.unwrap().predict(&seqs).unwrap(), p);
    assert_eq!(disk.classifier.unwrap().predict(&seqs).unwrap(), p);
    // Without its weights the set is broken, and the error names the missing file.
    let e = Models::read_from(&MemorySource {
        origin: Path::new("<memory>"),
        files: &files[1..],
    })
    .unwrap_err();
    assert!(matches!(e, LearnError::Io { .. }), "{e}");
    assert!(
        e.to_string().contains("<memory>/classifier.safetensors"),
        "{e}"
    );
}
