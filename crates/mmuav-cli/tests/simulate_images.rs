//! `mmuav simulate` and the camera, as a user runs it: frames in `Image/` at `--image-hz`,
//! the calibration they were rendered with in `<split>/camera-truth.json` (`--camera` to
//! render with another), nothing of either with `--no-images` and every other file the
//! same, `--same-size` recorded, bad settings refused by name.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

mod common;

use common::mmuav;
use mmuav_sim::render::Rig;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn simulate(out: &Path, extra: &[&str]) -> (bool, String) {
    let o = out.to_str().unwrap();
    let base = [
        "simulate",
        "--out",
        o,
        "--train",
        "1",
        "--val",
        "0",
        "--test",
        "0",
        "--seconds",
        "0.5",
        "--no-pad",
        "--seed",
        "4",
    ];
    let (ok, _, err) = mmuav(&[&base[..], extra].concat());
    (ok, err)
}

/// Every file under `root` by relative path.
fn files(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(
                    p.strip_prefix(root).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    out
}

/// Width and height from a PNG's header.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

#[test]
fn images_on_and_off() {
    let d = tempfile::tempdir().unwrap();
    let (on, off) = (d.path().join("on"), d.path().join("off"));
    let (ok, err) = simulate(&on, &["--image-hz", "4"]);
    assert!(ok, "{err}");
    assert!(err.contains("camera frames"), "{err}");
    let a = files(&on);
    let pngs: Vec<_> = a
        .iter()
        .filter(|(k, _)| k.extension().is_some_and(|e| e == "png"))
        .collect();
    // 0.5 s at 4 Hz.
    assert_eq!(pngs.len(), 2, "{:?}", a.keys().collect::<Vec<_>>());
    for (k, v) in &pngs {
        assert!(k.starts_with("train/seq0001/Image"), "{k:?}");
        assert_eq!(png_size(v), (2560, 960));
    }
    assert_eq!(
        Rig::load(&on.join("train/camera-truth.json")).unwrap(),
        Rig::mmaud_default()
    );

    let (ok, err) = simulate(&off, &["--image-hz", "4", "--no-images"]);
    assert!(ok, "{err}");
    let b = files(&off);
    let other = |m: &BTreeMap<PathBuf, Vec<u8>>| -> BTreeMap<PathBuf, Vec<u8>> {
        m.iter()
            .filter(|(k, _)| {
                let s = k.to_string_lossy();
                !s.contains("Image")
                    && !s.contains("camera-truth")
                    && !s.contains("mmuav_sim_config")
            })
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect()
    };
    assert!(b
        .keys()
        .all(|k| !k.to_string_lossy().contains("Image")
            && !k.to_string_lossy().contains("camera-truth")));
    assert!(
        other(&a) == other(&b),
        "the sensors' files differ with images off"
    );
}

#[test]
fn another_calibration_is_rendered_and_recorded() {
    let d = tempfile::tempdir().unwrap();
    let (on, turned) = (d.path().join("on"), d.path().join("turned"));
    let (ok, err) = simulate(&on, &["--image-hz", "4"]);
    assert!(ok, "{err}");
    let a = files(&on);
    let mut rig = Rig::mmaud_default();
    rig.cameras[1].extrinsics.rotation_vector_rad = [0.0, 0.2, 0.0];
    let file = d.path().join("rig.json");
    rig.save(&file).unwrap();
    let (ok, err) = simulate(
        &turned,
        &["--image-hz", "4", "--camera", file.to_str().unwrap()],
    );
    assert!(ok, "{err}");
    assert_eq!(
        Rig::load(&turned.join("train/camera-truth.json")).unwrap(),
        rig
    );
    let c = files(&turned);
    let frame = |m: &BTreeMap<PathBuf, Vec<u8>>| {
        m.iter()
            .find(|(k, _)| k.to_string_lossy().ends_with(".png"))
            .unwrap()
            .1
            .clone()
    };
    assert!(frame(&a) != frame(&c), "a turned view renders differently");
}

#[test]
fn same_size_is_recorded_and_bad_settings_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("s");
    let (ok, err) = simulate(&out, &["--same-size", "--no-images"]);
    assert!(ok, "{err}");
    let cfg: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("mmuav_sim_config.json")).unwrap()).unwrap();
    assert_eq!(cfg["same_size"], true);
    assert_eq!(cfg["camera"]["enabled"], false);

    let (ok, err) = simulate(&d.path().join("x"), &["--image-hz", "0"]);
    assert!(
        !ok && err.contains("camera.hz") && !err.contains("panicked"),
        "{err}"
    );
    let missing = d.path().join("nowhere.json");
    let (ok, err) = simulate(
        &d.path().join("y"),
        &["--camera", missing.to_str().unwrap()],
    );
    assert!(
        !ok && err.contains("nowhere.json") && !err.contains("panicked"),
        "{err}"
    );
}

#[test]
fn run_takes_a_calibration_and_a_user_classifier_or_says_why_not() {
    let dir = tempfile::tempdir().unwrap();
    let (ok, err) = simulate(dir.path(), &[]);
    assert!(ok, "{err}");
    let data = dir.path().join("train");
    let (d, out) = (data.to_str().unwrap(), dir.path().join("r.csv"));
    let o = out.to_str().unwrap();
    let junk = dir.path().join("junk.onnx");
    std::fs::write(&junk, b"not a model").unwrap();
    let j = junk.to_str().unwrap();
    // The built-in models have no camera part: an ONNX classifier alone has nothing to frame with.
    let (ok, _, err) = mmuav(&["run", "--data", d, "--out", o, "--type-onnx", j]);
    assert!(!ok && err.contains("need a camera calibration"), "{err}");
    // With the rendered calibration, the broken model is named.
    let cam = data.join("camera-truth.json");
    let c = cam.to_str().unwrap();
    let (ok, _, err) = mmuav(&[
        "run",
        "--data",
        d,
        "--out",
        o,
        "--camera",
        c,
        "--type-onnx",
        j,
    ]);
    assert!(!ok && err.contains("junk.onnx"), "{err}");
    // A calibration alone, with no classifier anywhere, still runs: the type from the other cues.
    let (ok, _, err) = mmuav(&["run", "--data", d, "--out", o, "--camera", c]);
    assert!(ok, "{err}");
    assert!(err.contains("type:"), "{err}");
}
