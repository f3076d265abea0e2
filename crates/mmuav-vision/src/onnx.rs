//! A user's YOLO-style ONNX detector, run through `tract-onnx` (pure Rust, no runtime to
//! download), as the report ran YOLOv9-e zero-shot and kept one COCO class ("airplane", index
//! 4); and a user's ONNX crop classifier ([`OnnxClassifier`]).
//!
//! The model takes one `[1, 3, H, W]` float image in [0, 1] (RGB, the view stretched to
//! `H×W`) and gives `[1, 4 + classes, boxes]` (YOLOv8/v9 export) or `[1, boxes, 4 + classes]`:
//! each box's centre x, centre y, width and height in input pixels, then its class scores.
//! [`OnnxDetector::detect`] keeps the chosen class's boxes above a score, suppresses overlaps,
//! and returns boxes in the view's own pixels.

use std::path::{Path, PathBuf};

use image::RgbImage;
use serde::{Deserialize, Serialize};
use tract_onnx::prelude::*;

/// The COCO class the report kept.
pub const COCO_AIRPLANE: usize = 4;

/// Why a model could not be loaded or run.
#[derive(Debug, thiserror::Error)]
pub enum OnnxError {
    #[error("{path}: cannot load the ONNX model: {reason}")]
    Load { path: PathBuf, reason: String },
    #[error("{path}: the ONNX model failed: {reason}")]
    Run { path: PathBuf, reason: String },
    #[error("{path}: output shape {shape:?} is not [1, 4 + classes, boxes] or [1, boxes, 4 + classes] with class {class}")]
    Output {
        path: PathBuf,
        shape: Vec<usize>,
        class: usize,
    },
}

/// How to run a detector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OnnxConfig {
    /// The model's input width and height.
    pub input: (usize, usize),
    /// The class to keep.
    pub class: usize,
    /// Boxes below this score are dropped.
    pub min_score: f32,
    /// Boxes overlapping a better one by more than this IoU are dropped.
    pub nms_iou: f32,
    /// At most this many boxes per image.
    pub max_boxes: usize,
}

impl Default for OnnxConfig {
    fn default() -> Self {
        OnnxConfig {
            input: (640, 640),
            class: COCO_AIRPLANE,
            min_score: 0.05,
            nms_iou: 0.5,
            max_boxes: 5,
        }
    }
}

/// A detected box, in the pixels of the image given to [`OnnxDetector::detect`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoxDet {
    pub cx: f32,
    pub cy: f32,
    pub w: f32,
    pub h: f32,
    pub score: f32,
}

impl BoxDet {
    fn iou(&self, o: &BoxDet) -> f32 {
        let ix = (self.cx + self.w / 2.0).min(o.cx + o.w / 2.0)
            - (self.cx - self.w / 2.0).max(o.cx - o.w / 2.0);
        let iy = (self.cy + self.h / 2.0).min(o.cy + o.h / 2.0)
            - (self.cy - self.h / 2.0).max(o.cy - o.h / 2.0);
        let inter = ix.max(0.0) * iy.max(0.0);
        let union = self.w * self.h + o.w * o.h - inter;
        if union > 0.0 {
            inter / union
        } else {
            0.0
        }
    }
}

type Plan = std::sync::Arc<TypedRunnableModel>;

/// The model file at `path`, made runnable for one `[1, 3, h, w]` float input.
fn load_plan(path: &Path, (w, h): (usize, usize)) -> Result<Plan, OnnxError> {
    let err = |e: TractError| OnnxError::Load {
        path: path.to_path_buf(),
        reason: format!("{e:#}"),
    };
    tract_onnx::onnx()
        .model_for_path(path)
        .map_err(err)?
        .with_input_fact(0, f32::fact([1, 3, h, w]).into())
        .map_err(err)?
        .into_optimized()
        .map_err(err)?
        .into_runnable()
        .map_err(err)
}

/// Runs `plan` (loaded from `path`) on `input` and hands its first output, as `f32`s, to `read`.
fn with_first_output<R>(
    plan: &Plan,
    path: &Path,
    input: Tensor,
    read: impl FnOnce(tract_ndarray::ArrayViewD<'_, f32>) -> Result<R, OnnxError>,
) -> Result<R, OnnxError> {
    let run_err = |e: TractError| OnnxError::Run {
        path: path.to_path_buf(),
        reason: format!("{e:#}"),
    };
    let out = plan.run(tvec!(input.into())).map_err(run_err)?;
    let first = out.first().ok_or_else(|| OnnxError::Run {
        path: path.to_path_buf(),
        reason: "no output".into(),
    })?;
    read(first.to_plain_array_view::<f32>().map_err(run_err)?)
}

/// A loaded detector.
#[derive(Clone)]
pub struct OnnxDetector {
    path: PathBuf,
    plan: Plan,
    config: OnnxConfig,
}

impl std::fmt::Debug for OnnxDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxDetector")
            .field("path", &self.path)
            .field("config", &self.config)
            .finish()
    }
}

/// The image as a `[1, 3, h, w]` tensor in [0, 1], stretched to `w×h` (bilinear).
pub fn to_input(img: &RgbImage, (w, h): (usize, usize)) -> Tensor {
    let resized = if (img.width() as usize, img.height() as usize) == (w, h) {
        img.clone()
    } else {
        image::imageops::resize(
            img,
            w as u32,
            h as u32,
            image::imageops::FilterType::Triangle,
        )
    };
    let mut data = vec![0f32; 3 * w * h];
    for (x, y, p) in resized.enumerate_pixels() {
        let i = y as usize * w + x as usize;
        for c in 0..3 {
            data[c * w * h + i] = f32::from(p[c]) / 255.0;
        }
    }
    // The length matches the shape by construction.
    tract_ndarray::Array4::from_shape_vec((1, 3, h, w), data)
        .map(Tensor::from)
        .unwrap_or_else(|_| Tensor::from(0f32))
}

impl OnnxDetector {
    /// Loads a model file for a `config.input`-sized image.
    pub fn load(path: &Path, config: OnnxConfig) -> Result<Self, OnnxError> {
        Ok(Self {
            path: path.to_path_buf(),
            plan: load_plan(path, config.input)?,
            config,
        })
    }

    /// Runs the model on `img` (a view, any size) and returns the kept boxes in its pixels,
    /// best first.
    pub fn detect(&self, img: &RgbImage) -> Result<Vec<BoxDet>, OnnxError> {
        let input = to_input(img, self.config.input);
        with_first_output(&self.plan, &self.path, input, |view| self.boxes(img, view))
    }

    /// The kept boxes of one output (see [`OnnxDetector::detect`]).
    fn boxes(
        &self,
        img: &RgbImage,
        view: tract_ndarray::ArrayViewD<'_, f32>,
    ) -> Result<Vec<BoxDet>, OnnxError> {
        let shape = view.shape().to_vec();
        let bad = || OnnxError::Output {
            path: self.path.clone(),
            shape: shape.clone(),
            class: self.config.class,
        };
        let need = 4 + self.config.class + 1;
        let [1, a, b] = shape[..] else {
            return Err(bad());
        };
        // Channels first when the box count is the longer side (YOLOv8/v9 export).
        let (channels_first, n) = if a >= need && (b > a || b < need) {
            (true, b)
        } else if b >= need {
            (false, a)
        } else {
            return Err(bad());
        };
        let at = |k: usize, c: usize| {
            if channels_first {
                view[[0, c, k]]
            } else {
                view[[0, k, c]]
            }
        };
        let (sx, sy) = (
            img.width() as f32 / self.config.input.0 as f32,
            img.height() as f32 / self.config.input.1 as f32,
        );
        let boxes = (0..n)
            .map(|k| BoxDet {
                cx: at(k, 0) * sx,
                cy: at(k, 1) * sy,
                w: at(k, 2) * sx,
                h: at(k, 3) * sy,
                score: at(k, 4 + self.config.class),
            })
            .filter(|b| b.score.is_finite() && b.score >= self.config.min_score)
            .collect();
        Ok(suppress(boxes, self.config.nms_iou, self.config.max_boxes))
    }
}

/// A user's ONNX crop classifier (e.g. the report's EfficientNet, exported), in place of the
/// built-in one: it takes one `[1, 3, size, size]` float crop in [0, 1] (RGB, the crop
/// stretched as the built-in classifier stretches it: bilinear, [`to_input`]) and its first
/// output is `[1, 4]`, one score per type in `mmuav_core::UavType` index order: logits (a
/// softmax is applied) unless `probabilities` says they already are.
#[derive(Clone)]
pub struct OnnxClassifier {
    path: PathBuf,
    plan: Plan,
    size: usize,
    probabilities: bool,
}

impl std::fmt::Debug for OnnxClassifier {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxClassifier")
            .field("path", &self.path)
            .field("size", &self.size)
            .finish()
    }
}

impl OnnxClassifier {
    /// Loads a model file for `size`×`size` crops.
    pub fn load(path: &Path, size: usize, probabilities: bool) -> Result<Self, OnnxError> {
        Ok(Self {
            path: path.to_path_buf(),
            plan: load_plan(path, (size, size))?,
            size,
            probabilities,
        })
    }

    /// Each crop's probability per type.
    pub fn classify(&self, crops: &[RgbImage]) -> Result<Vec<[f32; 4]>, OnnxError> {
        let mut out = Vec::with_capacity(crops.len());
        for crop in crops {
            let input = to_input(crop, (self.size, self.size));
            let mut p = with_first_output(&self.plan, &self.path, input, |view| {
                let v: Vec<f32> = view.iter().copied().collect();
                match v[..] {
                    [a, b, c, d] => Ok([a, b, c, d]),
                    _ => Err(OnnxError::Run {
                        path: self.path.clone(),
                        reason: format!(
                            "the first output has shape {:?}, not [1, 4] (one score per UAV type)",
                            view.shape()
                        ),
                    }),
                }
            })?;
            if !self.probabilities {
                let m = p.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                let e = p.map(|x| (x - m).exp());
                let sum: f32 = e.iter().sum();
                p = e.map(|x| x / sum);
            }
            out.push(p);
        }
        Ok(out)
    }
}

/// Greedy non-maximum suppression, best first (ties: the earlier box).
pub fn suppress(mut boxes: Vec<BoxDet>, iou: f32, max: usize) -> Vec<BoxDet> {
    boxes.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept: Vec<BoxDet> = Vec::new();
    for b in boxes {
        if kept.len() >= max {
            break;
        }
        if kept.iter().all(|k| k.iou(&b) <= iou) {
            kept.push(b);
        }
    }
    kept
}
