//! Model files record their format version; a file of an older or newer version is refused
//! with a message that names the file, its version and the one this build reads. Files from
//! before a version was recorded (the UAV-type model) are read as the current version.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

use std::fs;
use std::path::{Path, PathBuf};

use mmuav_pipeline::models::{default_dir, TYPE_MODEL_FORMAT};
use mmuav_pipeline::PipelineModels;

fn copy_dir(from: &Path, to: &Path) {
    fs::create_dir_all(to).unwrap();
    for e in fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dst = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &dst);
        } else {
            fs::copy(e.path(), dst).unwrap();
        }
    }
}

fn set_format(path: &Path, format: Option<u64>) {
    let mut v: serde_json::Value = serde_json::from_slice(&fs::read(path).unwrap()).unwrap();
    let o = v.as_object_mut().unwrap();
    match format {
        Some(f) => o.insert("format".into(), f.into()),
        None => o.remove("format"),
    };
    fs::write(path, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
}

/// (file in the models folder, the version this build reads).
fn versioned_files() -> Vec<(PathBuf, u64)> {
    vec![
        ("uav_type.json".into(), TYPE_MODEL_FORMAT.into()),
        (
            "full/classifier.json".into(),
            mmuav_learn::MODEL_FORMAT.into(),
        ),
        ("full/centre.json".into(), mmuav_learn::MODEL_FORMAT.into()),
        ("full/bias.json".into(), 1),
        ("full/judge.json".into(), 1),
        (
            "original/classifier.json".into(),
            mmuav_learn::MODEL_FORMAT.into(),
        ),
        (
            "original/centre.json".into(),
            mmuav_learn::MODEL_FORMAT.into(),
        ),
        ("original/bias.json".into(), 1),
    ]
}

#[test]
fn the_shipped_files_record_the_version_this_build_reads() {
    for (file, reads) in versioned_files() {
        let v: serde_json::Value =
            serde_json::from_slice(&fs::read(default_dir().join(&file)).unwrap()).unwrap();
        assert_eq!(v["format"], reads, "{}", file.display());
    }
}

#[test]
fn older_and_newer_versions_are_refused_naming_both() {
    let dir = tempfile::tempdir().unwrap();
    copy_dir(&default_dir(), dir.path());
    PipelineModels::load(dir.path()).unwrap();
    for (file, reads) in versioned_files() {
        let path = dir.path().join(&file);
        let original = fs::read(&path).unwrap();
        for (found, way) in [
            (reads - 1, "older"),
            (reads + 1, "newer"),
            (1 << 40, "newer"),
        ] {
            set_format(&path, Some(found));
            let e = PipelineModels::load(dir.path()).unwrap_err().to_string();
            assert!(
                e.contains(&path.display().to_string()),
                "names the file: {e}"
            );
            assert!(
                e.contains(&format!(
                    "format version {found}, but this build reads version {reads}"
                )),
                "{}: {e}",
                file.display()
            );
            assert!(e.contains(way), "{}: {e}", file.display());
        }
        fs::write(&path, original).unwrap();
    }
    PipelineModels::load(dir.path()).unwrap();
}

#[test]
fn a_type_model_without_a_version_is_read_as_the_current_one() {
    let dir = tempfile::tempdir().unwrap();
    copy_dir(&default_dir(), dir.path());
    let with = PipelineModels::load(dir.path()).unwrap().uav_type;
    set_format(&dir.path().join("uav_type.json"), None);
    let without = PipelineModels::load(dir.path()).unwrap().uav_type;
    assert_eq!(with, without);
    // Saving writes the version again, first in the file.
    let models = PipelineModels::load(dir.path()).unwrap();
    let out = tempfile::tempdir().unwrap();
    models.save(out.path()).unwrap();
    let text = fs::read_to_string(out.path().join("uav_type.json")).unwrap();
    assert!(
        text.starts_with(&format!(
            "{{\n  \"format\": {TYPE_MODEL_FORMAT},\n  \"prior\""
        )),
        "{text}"
    );
    assert_eq!(PipelineModels::load(out.path()).unwrap().uav_type, with);
}

#[test]
fn a_judge_of_other_evidence_columns_is_refused_naming_the_file_and_column() {
    let dir = tempfile::tempdir().unwrap();
    copy_dir(&default_dir(), dir.path());
    let path = dir.path().join("full/judge.json");
    let mut v: serde_json::Value = serde_json::from_slice(&fs::read(&path).unwrap()).unwrap();
    v["features"][3] = "ln1p_points".into();
    fs::write(&path, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
    let e = PipelineModels::load(dir.path()).unwrap_err().to_string();
    assert!(
        e.contains("judge.json") && e.contains("column 3") && e.contains("ln1p_points"),
        "{e}"
    );
    // The shipped one loads, with this build's columns.
    let m = PipelineModels::load(&default_dir()).unwrap();
    let j = m.full.judge.unwrap();
    assert_eq!(j.features, mmuav_track::evidence::TRACK_FEATURES);
}
