//! The written tree has the dataset's layout: folders per split, exact stems, array shapes
//! and dtypes, radar empties as `(0,)`, labels only in train, query/truth CSVs for val and
//! test with one row per ground-truth time.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

mod common;

use common::{f64s, npy_header, stems, subdirs};
use mmuav_core::{Timestamp, UavType};
use mmuav_sim::{simulate_sequence, write_dataset, SimConfig, Split};
use std::path::Path;

/// Row counts a real Mid-360 frame has.
const MID360_ROWS: [usize; 2] = [19968, 20064];
/// Rows of a real Avia frame.
const AVIA_ROWS: usize = 24000;
/// Most points of a radar message.
const RADAR_MAX: usize = 20;

fn check_stems(dir: &Path) -> Vec<Timestamp> {
    let s = stems(dir);
    assert!(!s.is_empty(), "{dir:?} empty");
    s.iter()
        .map(|stem| {
            let t = Timestamp::parse(stem).unwrap();
            assert_eq!(&t.to_string(), stem, "stem not in 6-decimal form");
            assert_eq!(stem.split('.').nth(1).map(str::len), Some(6));
            t
        })
        .collect()
}

#[test]
fn padded_dataset_has_the_real_layout() {
    let cfg = SimConfig {
        train: 2,
        val: 1,
        test: 1,
        seconds: 1.5,
        seed: 3,
        camera: mmuav_sim::CameraSimConfig {
            hz: 2.0,
            ..mmuav_sim::CameraSimConfig::default()
        },
        ..SimConfig::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    write_reporting_progress(&cfg, root);
    assert_eq!(
        entries(root),
        [
            "mmuav_sim_config.json",
            "test",
            "test_timestamps.csv",
            "test_truth.csv",
            "train",
            "val",
            "val_timestamps.csv",
            "val_truth.csv"
        ]
    );
    assert_eq!(subdirs(&root.join("train")), ["seq0001", "seq0002"]);
    for (split, seq) in [
        ("train", "seq0001"),
        ("train", "seq0002"),
        ("val", "seq0001"),
        ("test", "seq0001"),
    ] {
        check_sequence_dir(&root.join(split).join(seq), split == "train");
    }
    for split in [Split::Val, Split::Test] {
        check_query_and_truth(&cfg, root, split);
    }

    // The in-memory sequence is what was written.
    let seq = simulate_sequence(&cfg, Split::Train, 1);
    let lidar_dir = root.join("train/seq0002/lidar_360");
    let on_disk = check_stems(&lidar_dir);
    assert_eq!(
        on_disk,
        seq.lidar_360.iter().map(|f| f.t).collect::<Vec<_>>()
    );
}

/// Writes the dataset of `cfg` under `root`, checking that every sequence reports done once.
fn write_reporting_progress(cfg: &SimConfig, root: &Path) {
    let done = std::sync::Mutex::new(Vec::new());
    let summary = write_dataset(cfg, root, &|s| done.lock().unwrap().push(s.to_string())).unwrap();
    let mut done = done.into_inner().unwrap();
    done.sort();
    assert_eq!(
        done,
        [
            "test/seq0001",
            "train/seq0001",
            "train/seq0002",
            "val/seq0001"
        ]
    );
    assert_eq!(summary.sequences.len(), 4);
}

/// The names in `dir`, sorted.
fn entries(dir: &Path) -> Vec<String> {
    let mut names = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect::<Vec<_>>();
    names.sort();
    names
}

/// One sequence folder: its sensor folders (and the labels of a `train` one) in the real
/// layout.
fn check_sequence_dir(sdir: &Path, train: bool) {
    let mut want = vec!["Image", "lidar_360", "livox_avia", "radar_enhance_pcl"];
    if train {
        want.extend(["ground_truth", "class"]);
    }
    want.sort();
    assert_eq!(subdirs(sdir), want, "{sdir:?}");
    check_mid360(&sdir.join("lidar_360"));
    check_avia(&sdir.join("livox_avia"));
    check_radar(&sdir.join("radar_enhance_pcl"));
    check_images(&sdir.join("Image"));
    if train {
        check_labels(sdir);
    }
}

/// Camera frames: `<stem>.png` with exact stems, 2560x960 RGB.
fn check_images(dir: &Path) {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert!(!names.is_empty(), "{dir:?} empty");
    for n in &names {
        let stem = n.strip_suffix(".png").unwrap();
        let t = Timestamp::parse(stem).unwrap();
        assert_eq!(t.to_string(), stem, "stem not in 6-decimal form");
    }
    let img = image::open(dir.join(&names[0])).unwrap();
    assert_eq!(
        (img.width(), img.height(), img.color()),
        (2560, 960, image::ColorType::Rgb8)
    );
}

/// Mid-360 frames: `(N, 3)` float64 with a real row count, a few thousand real points.
fn check_mid360(dir: &Path) {
    for t in check_stems(dir) {
        let (descr, shape, data) = npy_header(&dir.join(format!("{t}.npy")));
        assert_eq!(descr, "<f8");
        assert!(
            shape.len() == 2 && shape[1] == 3 && MID360_ROWS.contains(&shape[0]),
            "{shape:?}"
        );
        let v = f64s(&data);
        assert_eq!(v.len(), shape[0] * 3);
        let real = v.chunks(3).filter(|r| r.iter().any(|&x| x != 0.0)).count();
        assert!((2000..9000).contains(&real), "{real} real Mid-360 points");
    }
}

/// Avia frames: `(24000, 3)` float64.
fn check_avia(dir: &Path) {
    for t in check_stems(dir) {
        let (descr, shape, _) = npy_header(&dir.join(format!("{t}.npy")));
        assert_eq!(descr, "<f8");
        assert_eq!(shape, [AVIA_ROWS, 3]);
    }
}

/// Radar messages: `(0,)` when empty, else up to [`RADAR_MAX`] real float64 rows.
fn check_radar(dir: &Path) {
    for t in check_stems(dir) {
        let (descr, shape, data) = npy_header(&dir.join(format!("{t}.npy")));
        assert_eq!(descr, "<f8");
        if shape == [0] {
            assert!(data.is_empty());
        } else {
            assert!(
                shape.len() == 2 && shape[1] == 3 && (1..=RADAR_MAX).contains(&shape[0]),
                "{shape:?}"
            );
            assert!(f64s(&data).chunks(3).all(|r| r.iter().any(|&x| x != 0.0)));
        }
    }
}

/// A train sequence's labels: one finite `(3,)` position and one `(1,)` int64 class (the
/// same one throughout) per ground-truth time.
fn check_labels(sdir: &Path) {
    let gt = check_stems(&sdir.join("ground_truth"));
    let cl = check_stems(&sdir.join("class"));
    assert_eq!(gt, cl, "one class file per ground-truth time");
    let mut classes = Vec::new();
    for t in &gt {
        let (descr, shape, data) = npy_header(&sdir.join("ground_truth").join(format!("{t}.npy")));
        assert_eq!((descr.as_str(), shape), ("<f8", vec![3]));
        assert!(f64s(&data).iter().all(|x| x.is_finite()));
        let (descr, shape, data) = npy_header(&sdir.join("class").join(format!("{t}.npy")));
        assert_eq!((descr.as_str(), shape), ("<i8", vec![1]));
        classes.push(i64::from_le_bytes(data[..8].try_into().unwrap()));
    }
    assert!(classes.windows(2).all(|w| w[0] == w[1]));
    assert!(UavType::from_index(classes[0]).is_ok());
    // 1.5 s of ~10 Hz ground truth.
    assert!((14..=16).contains(&gt.len()), "{} truth samples", gt.len());
}

/// The query and truth CSVs of `split`: one row per ground-truth time of the in-memory
/// sequence.
fn check_query_and_truth(cfg: &SimConfig, root: &Path, split: Split) {
    let seq = simulate_sequence(cfg, split, 0);
    let q = mmuav_io::csv::read_results(&root.join(format!("{}_timestamps.csv", split.name())))
        .unwrap();
    let t = mmuav_io::csv::read_results(&root.join(format!("{}_truth.csv", split.name()))).unwrap();
    assert_eq!(q.len(), seq.truth.len());
    assert_eq!(t.len(), seq.truth.len());
    for ((qr, tr), s) in q.iter().zip(&t).zip(&seq.truth) {
        assert_eq!(qr.sequence, "seq0001");
        assert_eq!(qr.t, s.t);
        assert!(qr.position.is_none() && qr.class.is_none());
        assert_eq!(tr.t, s.t);
        let p = tr.position.unwrap();
        assert!((p - s.value).norm() < 1e-9);
        assert_eq!(tr.class, Some(seq.uav));
    }
    let text =
        std::fs::read_to_string(root.join(format!("{}_timestamps.csv", split.name()))).unwrap();
    assert!(text.starts_with("Sequence,Timestamp,Position,Classification"));
}

#[test]
fn unpadded_frames_hold_only_real_points() {
    let cfg = SimConfig {
        train: 1,
        val: 0,
        test: 0,
        seconds: 1.0,
        seed: 5,
        pad: false,
        camera: common::no_images(),
        ..SimConfig::default()
    };
    let dir = tempfile::tempdir().unwrap();
    write_dataset(&cfg, dir.path(), &|_| {}).unwrap();
    assert!(!dir.path().join("val").exists());
    assert!(!dir.path().join("val_timestamps.csv").exists());
    let seq = simulate_sequence(&cfg, Split::Train, 0);
    let ldir = dir.path().join("train/seq0001/lidar_360");
    for f in &seq.lidar_360 {
        let (_, shape, data) = npy_header(&ldir.join(format!("{}.npy", f.t)));
        assert_eq!(shape, [f.points.len(), 3]);
        let v = f64s(&data);
        assert!(v.chunks(3).all(|r| r.iter().any(|&x| x != 0.0)));
        assert_eq!(v[0], f.points[0].x);
    }
}

#[test]
fn invalid_settings_are_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    for cfg in [
        SimConfig {
            seconds: -1.0,
            ..SimConfig::default()
        },
        SimConfig {
            seconds: f64::NAN,
            ..SimConfig::default()
        },
        SimConfig {
            radar: mmuav_sim::RadarConfig {
                repeat_prob: 2.0,
                ..Default::default()
            },
            ..SimConfig::default()
        },
    ] {
        let err = write_dataset(&cfg, dir.path(), &|_| {}).unwrap_err();
        assert!(matches!(err, mmuav_sim::SimError::Config(_)), "{err}");
    }
    // Writing under a file is an I/O error naming the path.
    let file = dir.path().join("plain_file");
    std::fs::write(&file, b"x").unwrap();
    let cfg = SimConfig {
        train: 1,
        val: 0,
        test: 0,
        seconds: 0.3,
        pad: false,
        ..SimConfig::default()
    };
    let err = write_dataset(&cfg, &file.join("out"), &|_| {}).unwrap_err();
    assert!(err.to_string().contains("plain_file"), "{err}");
}

#[test]
fn config_round_trips_through_json() {
    let cfg = SimConfig::default();
    let text = serde_json::to_string(&cfg).unwrap();
    let back: SimConfig = serde_json::from_str(&text).unwrap();
    assert_eq!(back, cfg);
    // Missing fields take their defaults.
    let partial: SimConfig = serde_json::from_str(r#"{"train": 3, "flight": "easy"}"#).unwrap();
    assert_eq!(partial.train, 3);
    assert_eq!(partial.val, cfg.val);
    assert_eq!(partial.flight, mmuav_sim::FlightProfile::Easy);
}
