//! The ONNX detector path, on models the test writes itself.

use image::RgbImage;
use mmuav_vision::onnx::{suppress, BoxDet, OnnxConfig, OnnxDetector};
use mmuav_vision::onnx_build::fixed_boxes_model;

/// A "detector" whose output is fixed boxes.
fn fixed_boxes(
    boxes: &[[f32; 4]],
    scores: &[Vec<f32>],
    side: i64,
    channels_first: bool,
) -> Vec<u8> {
    fixed_boxes_model(boxes, scores, side, channels_first)
}

#[test]
fn boxes_of_the_chosen_class_come_back_in_view_pixels() {
    let dir = tempfile::tempdir().unwrap();
    // Input 64x64; the view given is 128x256, so x scales by 2 and y by 4.
    let boxes = [
        [10.0, 20.0, 4.0, 4.0],
        [11.0, 20.0, 4.0, 4.0], // overlaps the first (IoU 0.6)
        [40.0, 8.0, 2.0, 6.0],
        [30.0, 30.0, 8.0, 8.0],
    ];
    // Two classes; class 1 is kept.
    let scores = vec![
        vec![0.1, 0.9],
        vec![0.0, 0.8],
        vec![0.9, 0.3],
        vec![0.5, 0.01],
    ];
    for channels_first in [true, false] {
        let path = dir.path().join(format!("det-{channels_first}.onnx"));
        std::fs::write(&path, fixed_boxes(&boxes, &scores, 64, channels_first)).unwrap();
        let cfg = OnnxConfig {
            input: (64, 64),
            class: 1,
            min_score: 0.05,
            nms_iou: 0.5,
            max_boxes: 5,
        };
        let det = OnnxDetector::load(&path, cfg).unwrap();
        let got = det.detect(&RgbImage::new(128, 256)).unwrap();
        // The overlapping 0.8 box is suppressed, the 0.01 one is under the score.
        assert_eq!(got.len(), 2, "{channels_first}: {got:?}");
        assert_eq!(
            got[0],
            BoxDet {
                cx: 20.0,
                cy: 80.0,
                w: 8.0,
                h: 16.0,
                score: 0.9
            }
        );
        assert_eq!((got[1].cx, got[1].cy, got[1].score), (80.0, 32.0, 0.3));
    }
}

#[test]
fn a_missing_or_broken_model_is_a_named_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nope.onnx");
    let e = OnnxDetector::load(&path, OnnxConfig::default()).unwrap_err();
    assert!(e.to_string().contains("nope.onnx"), "{e}");
    std::fs::write(&path, b"not a protobuf at all").unwrap();
    let e = OnnxDetector::load(&path, OnnxConfig::default()).unwrap_err();
    assert!(e.to_string().contains("nope.onnx"), "{e}");
    // A model whose output has too few channels for the class asked for.
    let path = dir.path().join("small.onnx");
    std::fs::write(
        &path,
        fixed_boxes(&[[1.0, 1.0, 1.0, 1.0]], &[vec![0.5]], 32, true),
    )
    .unwrap();
    let cfg = OnnxConfig {
        input: (32, 32),
        class: 4,
        ..OnnxConfig::default()
    };
    let det = OnnxDetector::load(&path, cfg).unwrap();
    let e = det.detect(&RgbImage::new(32, 32)).unwrap_err();
    assert!(
        e.to_string().contains("small.onnx") && e.to_string().contains("class 4"),
        "{e}"
    );
}

#[test]
fn suppression_keeps_the_best_of_overlapping_boxes() {
    let b = |cx: f32, score: f32| BoxDet {
        cx,
        cy: 0.0,
        w: 10.0,
        h: 10.0,
        score,
    };
    let kept = suppress(vec![b(0.0, 0.5), b(2.0, 0.9), b(30.0, 0.4)], 0.5, 10);
    assert_eq!(kept, vec![b(2.0, 0.9), b(30.0, 0.4)]);
    assert_eq!(suppress(vec![b(0.0, 0.5), b(30.0, 0.4)], 0.5, 1).len(), 1);
}
