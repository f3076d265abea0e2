//! The ONNX path against the built-in one: a crop classifier trained here, exported to ONNX
//! by mmuav-learn and run through tract as a user's model, gives the same scores as candle on
//! the same crops (any size: both stretch them to the model's side the same way).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

use image::{Rgb, RgbImage};
use mmuav_core::UavType;
use mmuav_learn::vision::onnx::{crop_classifier_onnx, save_onnx};
use mmuav_learn::vision::{CropClassifier, CropConfig, CropSample, CropTrainConfig, CROP_SIZE};
use mmuav_vision::onnx::OnnxClassifier;

/// A crop of `side` pixels: sky with a body whose colour and size depend on the type.
fn crop(uav: UavType, side: u32, shift: u32) -> RgbImage {
    let k = u32::from(uav.index());
    let half = 3 + 2 * k;
    let c = side / 2 + shift % 3;
    RgbImage::from_fn(side, side, |x, y| {
        if x.abs_diff(c) <= half && y.abs_diff(c) <= half / 2 + 1 {
            Rgb([(60 * k) as u8, 40, (200 - 40 * k) as u8])
        } else {
            Rgb([130, 160 + (y % 7) as u8, 225])
        }
    })
}

#[test]
fn an_exported_classifier_scores_like_the_built_in_one() {
    let samples: Vec<CropSample> = (0..48u32)
        .map(|i| {
            let uav = UavType::ALL[(i % 4) as usize];
            CropSample {
                image: crop(uav, 28 + (i % 5) * 6, i),
                uav,
                group: i % 6,
            }
        })
        .collect();
    let mut train = CropTrainConfig::default();
    train.schedule.epochs = 2;
    let model = CropClassifier::fit(&samples, &CropConfig::default(), &train, &mut |_| {}).unwrap();

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("crops.onnx");
    save_onnx(&path, &crop_classifier_onnx(&model).unwrap()).unwrap();
    let onnx = OnnxClassifier::load(&path, CROP_SIZE, false).unwrap();

    // Crops of other sizes than the training ones, and one already at the model's side.
    let test: Vec<RgbImage> = UavType::ALL
        .iter()
        .enumerate()
        .map(|(i, &u)| crop(u, [21, 32, 47, 64][i], i as u32))
        .collect();
    let built_in = model.predict(&test).unwrap();
    let via_onnx = onnx.classify(&test).unwrap();
    assert_eq!(built_in.len(), via_onnx.len());
    for (a, b) in built_in.iter().zip(&via_onnx) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-4, "candle {a:?} vs tract {b:?}");
        }
        assert!((b.iter().sum::<f32>() - 1.0).abs() < 1e-5);
    }

    // A file that is not an ONNX model is a named error.
    let junk = dir.path().join("junk.onnx");
    std::fs::write(&junk, b"not a model").unwrap();
    let e = OnnxClassifier::load(&junk, CROP_SIZE, false).unwrap_err();
    assert!(e.to_string().contains("junk.onnx"), "{e}");
}
