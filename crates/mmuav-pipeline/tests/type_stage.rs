//! The type stage end to end on simulated images: the calibration estimated from a training
//! split rendered with a rig it is not told, the models saved and loaded, and `run` filling
//! each sequence's type from keyframes of its own track; sequences without images still run.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

use std::path::Path;

use mmuav_camera::{Lens, Rig};
use mmuav_io::Dataset;
use mmuav_pipeline::run::run_dataset;
use mmuav_pipeline::train::{train, TrainOptions};
use mmuav_pipeline::vision::evidence;
use mmuav_pipeline::{Method, PipelineConfig, PipelineModels};
use mmuav_sim::config::CameraSimConfig;
use mmuav_sim::SimConfig;
use mmuav_vision::keyframes::Source;
use mmuav_vision::onnx::{OnnxConfig, OnnxDetector};
use mmuav_vision::onnx_build::fixed_boxes_model;
use mmuav_vision::vote::Evidence;

/// The default rig turned about its vertical axis, with another focal length and centre.
fn hidden_rig() -> Rig {
    let mut rig = Rig::mmaud_default();
    for (k, cam) in rig.cameras.iter_mut().enumerate() {
        cam.extrinsics.rotation_vector_rad = [0.02, -0.01, 0.4 + 0.1 * k as f64];
        cam.lens = Lens::Equidistant {
            fx: 306.0,
            fy: 305.0,
            cx: 643.0,
            cy: 476.0,
        };
    }
    rig
}

fn split(dir: &Path, train: usize, test: usize, seed: u64, images: bool) {
    let cfg = SimConfig {
        train,
        val: 0,
        test,
        seconds: 6.0,
        pad: false,
        seed,
        same_size: true,
        camera: CameraSimConfig {
            enabled: images,
            rig: Some(hidden_rig()),
            sequences_per_site: 2,
            ..Default::default()
        },
        ..SimConfig::default()
    };
    mmuav_sim::write_dataset(&cfg, dir, &|_| {}).unwrap();
}

fn focal(rig: &Rig, view: usize) -> f64 {
    match rig.cameras[view].lens {
        Lens::Equidistant { fx, .. } | Lens::OmniRadtan { fx, .. } => fx,
    }
}

#[test]
fn trains_calibrates_and_types_every_sequence() {
    let dir = tempfile::tempdir().unwrap();
    split(&dir.path().join("a"), 8, 4, 31, true);
    let seqs = Dataset::open(&dir.path().join("a/train"))
        .unwrap()
        .sequences;
    let opts = TrainOptions {
        classifier_epochs: 4,
        centre_epochs: 4,
        image_epochs: 3,
        spotter_epochs: 3,
        original: false,
        ..TrainOptions::default()
    };
    let (models, report) = train(&seqs, &opts, &|_| {}).unwrap();
    let v = report
        .vision
        .expect("the split has images: the type stage trains");
    assert_eq!(v.sequences, 8);
    assert_eq!(v.calibration, "estimated from the training split");
    assert!(v.crops > 50, "{v:?}");

    // The calibration, estimated from the images against the truth, finds the hidden rig.
    let est = &models.vision.as_ref().unwrap().rig;
    let truth = hidden_rig();
    for view in 0..2 {
        let (a, b) = (
            &est.cameras[view].extrinsics,
            &truth.cameras[view].extrinsics,
        );
        let turn = (a.rotation().inverse() * b.rotation()).angle().to_degrees();
        assert!(turn < 1.0, "view {view}: rotation off by {turn:.2} degrees");
        let f = focal(est, view) / focal(&truth, view);
        assert!((f - 1.0).abs() < 0.02, "view {view}: focal ratio {f}");
    }

    // Saved and loaded, the stage is the same.
    let mdir = dir.path().join("models");
    models.save(&mdir).unwrap();
    let loaded = PipelineModels::load(&mdir).unwrap();
    let lv = loaded.vision.as_ref().unwrap();
    assert_eq!(lv.config, models.vision.as_ref().unwrap().config);
    assert_eq!(lv.rig, models.vision.as_ref().unwrap().rig);

    // A models folder whose classifier learnt crops of another look (a file from before the
    // look was recorded reads as look 1) is refused, and the message says which.
    let old = dir.path().join("models-old-look");
    models.save(&old).unwrap();
    let vjson = old.join("vision").join("vision.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&vjson).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("crop_look");
    std::fs::write(&vjson, serde_json::to_string(&v).unwrap()).unwrap();
    let e = PipelineModels::load(&old).unwrap_err().to_string();
    assert!(e.contains("vision.json") && e.contains("look 1"), "{e}");
    // So is one whose fusion threshold was learnt on the first sequence descriptor.
    v.as_object_mut()
        .unwrap()
        .insert("crop_look".into(), serde_json::json!(2));
    v.as_object_mut().unwrap().remove("fusion_look");
    std::fs::write(&vjson, serde_json::to_string(&v).unwrap()).unwrap();
    let e = PipelineModels::load(&old).unwrap_err().to_string();
    assert!(
        e.contains("fusion threshold") && e.contains("look 1"),
        "{e}"
    );

    // Every test sequence gets a type, decided by the vote over its group; the keyframes
    // come from its own track, inside the frames it has.
    let test = Dataset::open(&dir.path().join("a/test")).unwrap().sequences;
    let cfg = PipelineConfig::method(Method::Full);
    let res = run_dataset(&test, None, &cfg, &loaded, &|_| {}).unwrap();
    assert_eq!(res.len(), 4);
    let mut voted = 0;
    for r in &res {
        let o = r.type_stage.as_ref().expect("the type stage ran");
        assert!(
            o.evidence.frames >= 30,
            "{}: {} frames",
            r.name,
            o.evidence.frames
        );
        assert!(o.members.contains(&r.name));
        assert_eq!(r.class, Some(o.decision.uav));
        assert!(o.evidence.descriptor.is_some());
        for k in &o.evidence.keyframes {
            assert!(r.track.first().unwrap().t <= k.t && k.t <= r.track.last().unwrap().t);
            assert!((k.probs.iter().sum::<f64>() - 1.0).abs() < 1e-4);
        }
        voted += usize::from(!o.evidence.keyframes.is_empty());
    }
    assert!(voted >= 2, "keyframes in {voted} of 4 sequences");
    assert!(res
        .iter()
        .flat_map(|r| &r.type_stage.as_ref().unwrap().evidence.keyframes)
        .all(|k| k.source == Source::Track && k.range_m.is_some()));

    // Without a track, the spotter frames the keyframes (here with its threshold at 0, so
    // that the 3-epoch spotter's best cells are read whatever their score): boxes inside the
    // views, no range; without a spotter, such a sequence has no keyframes.
    let lv = loaded.vision.as_ref().expect("the vision models loaded");
    assert!(
        lv.spotter.is_some(),
        "the spotter was trained, saved and loaded"
    );
    let mut eager = lv.clone();
    eager.config.spotter_detect.threshold = 0.0;
    let ev = evidence(&test[0], &[], None, &eager).unwrap();
    assert!(!ev.keyframes.is_empty(), "{:?}", ev.skipped);
    for k in &ev.keyframes {
        assert_eq!(k.source, Source::Spotter);
        assert!(k.range_m.is_none());
        let cam = &lv.rig.cameras[k.view];
        assert!(k.roi.x >= cam.offset_x && k.roi.x + k.roi.w <= cam.offset_x + cam.width);
        assert!(k.roi.y + k.roi.h <= cam.height);
    }
    let mut blind = lv.clone();
    blind.spotter = None;
    assert!(evidence(&test[0], &[], None, &blind)
        .unwrap()
        .keyframes
        .is_empty());

    // A user's ONNX detector takes the spotter's place: one box at the centre of its
    // 128×128 input, (64, 64), is the centre of the view, (640, 480) of a 1280×960 view.
    let onnx = dir.path().join("detector.onnx");
    std::fs::write(
        &onnx,
        fixed_boxes_model(&[[64.0, 64.0, 8.0, 8.0]], &[vec![0.9]], 128, true),
    )
    .unwrap();
    let mut user = lv.clone();
    let config = OnnxConfig {
        input: (128, 128),
        class: 0,
        ..Default::default()
    };
    user.detector = Some(OnnxDetector::load(&onnx, config).unwrap());
    let ev = evidence(&test[0], &[], None, &user).unwrap();
    assert!(!ev.keyframes.is_empty(), "{:?}", ev.skipped);
    for k in &ev.keyframes {
        assert_eq!(k.source, Source::Onnx);
        let cam = &lv.rig.cameras[k.view];
        let cx = f64::from(k.roi.x) + f64::from(k.roi.w) / 2.0 - f64::from(cam.offset_x);
        let cy = f64::from(k.roi.y) + f64::from(k.roi.h) / 2.0;
        assert!(
            (cx - 640.0).abs() < 60.0 && (cy - 480.0).abs() < 60.0,
            "{k:?}"
        );
    }

    // The same inputs give the same answer.
    let again = run_dataset(&test, None, &cfg, &loaded, &|_| {}).unwrap();
    for (a, b) in res.iter().zip(&again) {
        assert_eq!(a.type_stage, b.type_stage);
    }

    // Sequences without Image/ still run, typed by the other cues.
    split(&dir.path().join("b"), 0, 2, 32, false);
    let plain = Dataset::open(&dir.path().join("b/test")).unwrap().sequences;
    let res = run_dataset(&plain, None, &cfg, &loaded, &|_| {}).unwrap();
    for r in &res {
        let o = r.type_stage.as_ref().unwrap();
        assert_eq!(o.evidence.frames, 0);
        assert!(o.evidence.keyframes.is_empty());
        assert_ne!(o.decision.evidence, Evidence::Images);
        assert!(r.class.is_some());
    }
}
