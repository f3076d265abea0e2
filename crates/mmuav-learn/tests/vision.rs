//! The image networks on synthetic images the tests draw themselves: the crop classifier
//! learns four drawn "UAV types", the spotter finds small dark blobs on a cloudy sky (half the
//! views inside a dark fisheye rim) and stays quiet on empty skies; model
//! files round-trip, are refused with another crop size or input version, and training is
//! deterministic.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

#[path = "common/shapes.rs"]
mod shapes;

use std::sync::OnceLock;

use image::RgbImage;
use mmuav_core::UavType;
use mmuav_learn::vision::{
    CropClassifier, CropConfig, CropSample, CropTrainConfig, DetectParams, Spotter, SpotterConfig,
    SpotterSample, SpotterTrainConfig,
};
use mmuav_learn::{LearnError, Models, Schedule, TrainEvent};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// `groups` groups per type of `per_group` crops each; a group has its own sky tint.
fn crop_set(seed: u64, groups: u32, per_group: usize) -> Vec<CropSample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for g in 0..groups {
        for kind in UavType::ALL {
            let tint = rand::Rng::random_range(&mut rng, -1.0..1.0);
            for _ in 0..per_group {
                out.push(CropSample {
                    image: shapes::uav_crop(&mut rng, kind, tint),
                    uav: kind,
                    group: g * 4 + u32::from(kind.index()),
                });
            }
        }
    }
    out
}

fn crop_train(epochs: usize, seed: u64) -> CropTrainConfig {
    CropTrainConfig {
        schedule: Schedule {
            epochs,
            batch_size: 32,
            seed,
            ..CropTrainConfig::default().schedule
        },
        ..CropTrainConfig::default()
    }
}

/// The classifier trained once for the tests that need one, and its last validation accuracy.
fn classifier() -> &'static (CropClassifier, Option<f32>) {
    static MODEL: OnceLock<(CropClassifier, Option<f32>)> = OnceLock::new();
    MODEL.get_or_init(|| {
        let data = crop_set(1, 6, 16);
        let mut last = None;
        let model =
            CropClassifier::fit(&data, &CropConfig::default(), &crop_train(8, 3), &mut |e| {
                if let TrainEvent::Epoch(r) = e {
                    last = r.val_accuracy;
                }
            })
            .unwrap();
        (model, last)
    })
}

fn argmax(p: &[f32; 4]) -> usize {
    (0..4).fold(0, |b, i| if p[i] > p[b] { i } else { b })
}

#[test]
fn the_crop_classifier_tells_the_four_types_apart() {
    let (model, val_acc) = classifier();
    assert!(val_acc.is_some(), "validation accuracy is reported");
    // Fresh groups, never seen in training.
    let test = crop_set(99, 2, 25);
    let images: Vec<RgbImage> = test.iter().map(|s| s.image.clone()).collect();
    let probs = model.predict(&images).unwrap();
    let right = probs
        .iter()
        .zip(&test)
        .filter(|(p, s)| argmax(p) == usize::from(s.uav.index()))
        .count();
    let acc = right as f64 / test.len() as f64;
    // Reached: 0.98 (and 0.97 on the validation groups).
    eprintln!("held-out crop accuracy {acc:.3} (validation {val_acc:?})");
    for p in &probs {
        let sum: f32 = p.iter().sum();
        assert!((sum - 1.0).abs() < 1e-5 && p.iter().all(|v| *v >= 0.0));
    }
    assert!(acc >= 0.8, "held-out accuracy {acc}");
}

/// `n` views with one blob each.
fn spotter_set(seed: u64, n: usize, w: u32, h: u32) -> Vec<SpotterSample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let (image, t) = shapes::spotter_view(&mut rng, w, h);
            SpotterSample {
                image,
                targets: vec![t],
            }
        })
        .collect()
}

fn spotter() -> &'static Spotter {
    static MODEL: OnceLock<Spotter> = OnceLock::new();
    MODEL.get_or_init(|| {
        let mut data = spotter_set(5, 40, 96, 72);
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        data.extend((0..8).map(|_| SpotterSample {
            image: shapes::empty_view(&mut rng, 96, 72),
            targets: vec![],
        }));
        let train = SpotterTrainConfig {
            schedule: Schedule {
                epochs: 8,
                batch_size: 8,
                seed: 2,
                ..SpotterTrainConfig::default().schedule
            },
            patch: 64,
            patches_per_view: 3,
            ..SpotterTrainConfig::default()
        };
        let mut recall = None;
        let model = Spotter::fit(&data, &SpotterConfig::default(), &train, &mut |e| {
            if let TrainEvent::Epoch(r) = e {
                recall = r.val_metrics.map(|m| m.recall);
            }
        })
        .unwrap();
        assert!(recall.is_some(), "validation metrics are reported");
        model
    })
}

#[test]
fn the_spotter_finds_blobs_and_leaves_empty_sky_alone() {
    let model = spotter();
    let params = DetectParams::default();
    let test = spotter_set(77, 20, 96, 72);
    let mut found = 0;
    for s in &test {
        let c = model.detect(&s.image, &params).unwrap();
        let t = s.targets[0];
        if c.first()
            .is_some_and(|c| (c.x - t[0]).abs() <= 8.0 && (c.y - t[1]).abs() <= 8.0)
        {
            found += 1;
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(78);
    let mut false_cands = 0;
    for _ in 0..20 {
        let img = shapes::empty_view(&mut rng, 96, 72);
        false_cands += model.detect(&img, &params).unwrap().len();
    }
    // Reached: 20 of 20 found, no candidate on the empty skies (12·9 cells each, about half
    // of them inside a fisheye rim).
    eprintln!("spotter: found {found}/20, {false_cands} candidates on 20 empty skies");
    assert!(found >= 16, "found {found} of 20");
    assert!(false_cands <= 4, "{false_cands} false candidates");
}

#[test]
fn models_round_trip_and_the_directory_loads_them() {
    let (crops, _) = classifier();
    let spot = spotter();
    let dir = tempfile::tempdir().unwrap();
    let models = Models {
        crop_classifier: Some(crops.clone()),
        spotter: Some(spot.clone()),
        ..Models::default()
    };
    models.save(dir.path()).unwrap();
    let back = Models::load(dir.path()).unwrap();
    assert!(back.classifier.is_none() && back.centre.is_none());
    let (c2, s2) = (back.crop_classifier.unwrap(), back.spotter.unwrap());
    let test = crop_set(5, 1, 3);
    let images: Vec<RgbImage> = test.iter().map(|s| s.image.clone()).collect();
    assert_eq!(
        crops.predict(&images).unwrap(),
        c2.predict(&images).unwrap()
    );
    let view = &spotter_set(8, 1, 96, 72)[0].image;
    assert_eq!(spot.heat_map(view).unwrap(), s2.heat_map(view).unwrap());
    let empty = tempfile::tempdir().unwrap();
    let none = Models::load(empty.path()).unwrap();
    assert!(none.crop_classifier.is_none() && none.spotter.is_none());
}

/// Rewrites one field of a saved model's JSON.
fn edit_json(path: &std::path::Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    edit(&mut v);
    std::fs::write(path, serde_json::to_vec(&v).unwrap()).unwrap();
}

#[test]
fn a_model_file_with_another_crop_size_or_input_version_is_refused() {
    let (crops, _) = classifier();
    let dir = tempfile::tempdir().unwrap();
    crops.save(dir.path()).unwrap();
    let json = dir.path().join("crop-classifier.json");
    edit_json(&json, |v| v["config"]["size"] = 48.into());
    let e = CropClassifier::load(dir.path()).unwrap_err().to_string();
    assert!(e.contains(&json.display().to_string()), "{e}");
    assert!(e.contains("crop size 48x48") && e.contains("32x32"), "{e}");
    crops.save(dir.path()).unwrap();
    edit_json(&json, |v| v["schema"]["version"] = 7.into());
    let e = CropClassifier::load(dir.path()).unwrap_err();
    assert!(matches!(e, LearnError::Schema { .. }), "{e}");
    assert!(e.to_string().contains(&json.display().to_string()), "{e}");
    assert!(e.to_string().contains("version 7"), "{e}");
}

#[test]
fn training_is_deterministic() {
    let data = crop_set(11, 2, 6);
    let run = |seed| {
        let m = CropClassifier::fit(
            &data,
            &CropConfig::default(),
            &crop_train(2, seed),
            &mut |_| {},
        )
        .unwrap();
        let dir = tempfile::tempdir().unwrap();
        m.save(dir.path()).unwrap();
        std::fs::read(dir.path().join("crop-classifier.safetensors")).unwrap()
    };
    assert_eq!(run(4), run(4));
    assert_ne!(run(4), run(5));
    let views = spotter_set(12, 6, 64, 48);
    let train = |seed| SpotterTrainConfig {
        schedule: Schedule {
            epochs: 2,
            seed,
            ..SpotterTrainConfig::default().schedule
        },
        patch: 32,
        ..SpotterTrainConfig::default()
    };
    let spot = |seed| {
        let m = Spotter::fit(&views, &SpotterConfig::default(), &train(seed), &mut |_| {}).unwrap();
        let dir = tempfile::tempdir().unwrap();
        m.save(dir.path()).unwrap();
        std::fs::read(dir.path().join("spotter.safetensors")).unwrap()
    };
    assert_eq!(spot(1), spot(1));
}
