//! The image networks, trained here on the CPU from simulated (or any) frames, on the
//! channels-last convolution layers of [`crate::nn::conv`]:
//!
//! * [`crops`]: the crop classifier, a small CNN that gives the four-class softmax of a UAV's
//!   region-of-interest crop (in [`mmuav_core::UavType`] index order), with the report's
//!   class-balanced sampling (at most N crops per real sequence) and keyframe soft vote
//!   ([`soft_vote`]);
//! * [`spotter`]: a light fully-convolutional detector that finds small UAVs in a downscaled
//!   fisheye view: a heat map with one logit per 8×8 cell, an in-cell offset, and candidates
//!   after non-maximum suppression;
//! * [`onnx`]: both exported as ONNX graphs (a hand-written protobuf encoder), for checking
//!   against another runtime.
//!
//! Both read an `image::RgbImage`, as `f32` in [0, 1] ([`Pixels`]), standardised per channel
//! with the training set's mean and std ([`ChannelNorm`], the models' `norm`). Their model
//! files record the input layout as the schema `{ "version": VISION_INPUT_VERSION, "columns":
//! ["r", "g", "b"] }`: a file with another layout or version is refused on load, naming it.
//! Training goes through the shared loop of [`crate::train`]: every random draw (weights,
//! split, sampling, augmentation) comes from the schedule's seeded `ChaCha8Rng`.
//!
//! # Speed (one core, `taskset -c 0`, `RAYON_NUM_THREADS=1`, on a shared 2-core box)
//! `benches/vision.rs`: the crop classifier on a batch of 16 crops 2.2 ms, the spotter on one
//! 320×240 view 4.2 ms (4.7 ms and 13 ms while the box was busier). `examples/vision_train.rs`
//! with the default configs on synthetic data: the classifier on 2,000 crops, 25 epochs, 24 s;
//! the spotter on 200 views of 320×240, 1.25 s per epoch (17 epochs before early stopping,
//! 21 s; at most 30).

pub mod augment;
pub mod crops;
pub mod onnx;
pub mod spotter;

pub use augment::{Jitter, Photometric, Warp};
pub use crops::{
    soft_vote, CropAugment, CropClassifier, CropConfig, CropNet, CropSample, CropTrainConfig,
    CROP_CONFIG, CROP_SIZE, CROP_WEIGHTS,
};
pub use spotter::{
    Candidate, DetectParams, HeatMap, Spotter, SpotterAugment, SpotterConfig, SpotterNet,
    SpotterSample, SpotterTrainConfig, SPOTTER_CONFIG, SPOTTER_STRIDE, SPOTTER_WEIGHTS,
};

use candle_core::{Device, Tensor};
use image::RgbImage;
use mmuav_core::features::FeatureSchema;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};

/// Version of the image input definition (pixels as r, g, b in [0, 1], standardised per
/// channel; the crop classifier's bilinear resize to [`CROP_SIZE`]). Bump it when any of that
/// changes: older model files are then refused.
pub const VISION_INPUT_VERSION: u32 = 1;

/// The schema the image models record: the three colour channels, in order.
pub fn input_schema() -> FeatureSchema {
    FeatureSchema {
        version: VISION_INPUT_VERSION,
        columns: ["r", "g", "b"].iter().map(|c| (*c).to_string()).collect(),
    }
}

/// `view` shrunk by an integer `factor` (e.g. a 1280×960 fisheye view ×4 to the spotter's
/// 320×240): each output pixel is the rounded mean of a `factor × factor` block; a trailing
/// partial block is dropped. Positions scale back as `x_full = x · factor`.
pub fn downscale(view: &RgbImage, factor: u32) -> Result<RgbImage> {
    let (w, h) = (view.width() / factor.max(1), view.height() / factor.max(1));
    if factor == 0 || w == 0 || h == 0 {
        return Err(LearnError::Input(format!(
            "cannot shrink a {}x{} view by {factor}",
            view.width(),
            view.height()
        )));
    }
    let n = factor * factor;
    Ok(RgbImage::from_fn(w, h, |x, y| {
        let mut sum = [0u32; 3];
        for dy in 0..factor {
            for dx in 0..factor {
                let p = view.get_pixel(x * factor + dx, y * factor + dy).0;
                for (s, v) in sum.iter_mut().zip(p) {
                    *s += u32::from(v);
                }
            }
        }
        image::Rgb(sum.map(|s| ((s + n / 2) / n) as u8))
    }))
}

/// An RGB image as `f32` in [0, 1]: rows top to bottom, pixels interleaved `r, g, b`
/// (the layout of one image in a `[N, H, W, 3]` tensor). Always `width · height · 3` values.
#[derive(Debug, Clone, PartialEq)]
pub struct Pixels {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) data: Vec<f32>,
}

impl Pixels {
    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    /// The values, `r, g, b` per pixel, row by row.
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// The image's bytes scaled to [0, 1].
    pub fn from_rgb(img: &RgbImage) -> Self {
        Self {
            width: img.width() as usize,
            height: img.height() as usize,
            data: img.as_raw().iter().map(|&v| f32::from(v) / 255.0).collect(),
        }
    }

    /// A `width × height` rectangle of `img` from `(x0, y0)` (which must lie inside it), scaled
    /// to [0, 1].
    pub(crate) fn crop_of(
        img: &RgbImage,
        x0: usize,
        y0: usize,
        width: usize,
        height: usize,
    ) -> Self {
        let w = img.width() as usize;
        let raw = img.as_raw();
        let mut data = Vec::with_capacity(width * height * 3);
        for y in y0..y0 + height {
            let row = (y * w + x0) * 3;
            data.extend(
                raw[row..row + width * 3]
                    .iter()
                    .map(|&v| f32::from(v) / 255.0),
            );
        }
        Self {
            width,
            height,
            data,
        }
    }

    /// The pixel `(x, y)` with coordinates clamped into the image (edge replication); black
    /// for an empty image.
    fn at(&self, x: isize, y: isize) -> [f32; 3] {
        if self.width == 0 || self.height == 0 {
            return [0.0; 3];
        }
        let x = x.clamp(0, self.width as isize - 1) as usize;
        let y = y.clamp(0, self.height as isize - 1) as usize;
        let i = (y * self.width + x) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// Bilinear sample at the continuous position `(x, y)`, where pixel `(i, j)` covers
    /// `[i, i+1) × [j, j+1)` (its centre is `(i + ½, j + ½)`); outside, the edge is replicated.
    pub fn sample(&self, x: f32, y: f32) -> [f32; 3] {
        let (fx, fy) = (x - 0.5, y - 0.5);
        let (x0, y0) = (fx.floor(), fy.floor());
        let (ax, ay) = (fx - x0, fy - y0);
        let (x0, y0) = (x0 as isize, y0 as isize);
        let (p, q) = (self.at(x0, y0), self.at(x0 + 1, y0));
        let (r, s) = (self.at(x0, y0 + 1), self.at(x0 + 1, y0 + 1));
        let mut out = [0f32; 3];
        for c in 0..3 {
            let top = p[c] + ax * (q[c] - p[c]);
            let bottom = r[c] + ax * (s[c] - r[c]);
            out[c] = top + ay * (bottom - top);
        }
        out
    }

    /// Edge-replicated padding on the right and bottom up to multiples of `m` (≥ 1).
    pub fn padded_to(&self, m: usize) -> Self {
        let m = m.max(1);
        let (w, h) = (self.width.div_ceil(m) * m, self.height.div_ceil(m) * m);
        if (w, h) == (self.width, self.height) {
            return self.clone();
        }
        let mut data = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            for x in 0..w {
                data.extend_from_slice(&self.at(x as isize, y as isize));
            }
        }
        Self {
            width: w,
            height: h,
            data,
        }
    }

    /// Mirrored left-right (`flip_x`) and/or top-bottom (`flip_y`).
    pub fn flipped(&self, flip_x: bool, flip_y: bool) -> Self {
        let (w, h) = (self.width, self.height);
        let mut data = Vec::with_capacity(self.data.len());
        for y in 0..h {
            let sy = if flip_y { h - 1 - y } else { y };
            for x in 0..w {
                let sx = if flip_x { w - 1 - x } else { x };
                let i = (sy * w + sx) * 3;
                data.extend_from_slice(&self.data[i..i + 3]);
            }
        }
        Self {
            width: w,
            height: h,
            data,
        }
    }
}

/// Per-channel standardisation `(v − mean) / std`, learnt from the training images.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelNorm {
    pub mean: [f32; 3],
    pub std: [f32; 3],
}

impl ChannelNorm {
    /// Mean and std of each channel over all pixels of `images` (f64 sums; a constant channel
    /// gets std 1).
    pub fn from_images<'a>(images: impl Iterator<Item = &'a Pixels>) -> Self {
        let mut sum = [0f64; 3];
        let mut sum2 = [0f64; 3];
        let mut n = 0u64;
        for img in images {
            for px in img.data.chunks_exact(3) {
                for c in 0..3 {
                    let v = f64::from(px[c]);
                    sum[c] += v;
                    sum2[c] += v * v;
                }
            }
            n += (img.data.len() / 3) as u64;
        }
        let n = n.max(1) as f64;
        let mut out = Self {
            mean: [0.0; 3],
            std: [1.0; 3],
        };
        for c in 0..3 {
            let m = sum[c] / n;
            let sd = (sum2[c] / n - m * m).max(0.0).sqrt();
            out.mean[c] = m as f32;
            out.std[c] = if sd > 1e-4 { sd as f32 } else { 1.0 };
        }
        out
    }

    /// What is wrong with a norm read from a file, if anything.
    pub(crate) fn check(&self) -> std::result::Result<(), String> {
        let ok = self.mean.iter().all(|m| m.is_finite())
            && self.std.iter().all(|s| s.is_finite() && *s > 0.0);
        if ok {
            Ok(())
        } else {
            Err("channel norm has non-finite or non-positive values".into())
        }
    }

    /// Images of one size as a standardised `[N, H, W, 3]` tensor.
    pub(crate) fn tensor(&self, images: &[&Pixels]) -> Result<Tensor> {
        let Some(first) = images.first() else {
            return Err(LearnError::Data("no images to encode".into()));
        };
        let (w, h) = (first.width, first.height);
        let mut data = Vec::with_capacity(images.len() * w * h * 3);
        for img in images {
            if (img.width, img.height) != (w, h) {
                return Err(LearnError::Data(format!(
                    "images of one batch must share a size: {w}x{h} and {}x{}",
                    img.width, img.height
                )));
            }
            for px in img.data.chunks_exact(3) {
                for ((v, m), s) in px.iter().zip(&self.mean).zip(&self.std) {
                    data.push((v - m) / s);
                }
            }
        }
        Ok(Tensor::from_vec(
            data,
            (images.len(), h, w, 3),
            &Device::Cpu,
        )?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn px(w: usize, h: usize, f: impl Fn(usize, usize) -> [f32; 3]) -> Pixels {
        let mut data = Vec::new();
        for y in 0..h {
            for x in 0..w {
                data.extend_from_slice(&f(x, y));
            }
        }
        Pixels {
            width: w,
            height: h,
            data,
        }
    }

    #[test]
    fn bilinear_sampling_by_hand() {
        // Red ramps with x (0, 1, 2), green with y (0, 10).
        let p = px(3, 2, |x, y| [x as f32, 10.0 * y as f32, 5.0]);
        // Pixel centres give the pixel.
        assert_eq!(p.sample(1.5, 0.5), [1.0, 0.0, 5.0]);
        // Half-way between centres (1,0) and (2,1): the mean of the four.
        assert_eq!(p.sample(2.0, 1.0), [1.5, 5.0, 5.0]);
        // A quarter of the way from centre (0,0) towards (1,0).
        assert_eq!(p.sample(0.75, 0.5), [0.25, 0.0, 5.0]);
        // Outside: the edge, replicated.
        assert_eq!(p.sample(-4.0, 9.0), [0.0, 10.0, 5.0]);
    }

    #[test]
    fn padding_replicates_the_edges_and_flips_mirror() {
        let p = px(3, 2, |x, y| [x as f32, y as f32, 0.0]);
        let q = p.padded_to(4);
        assert_eq!((q.width, q.height), (4, 4));
        assert_eq!(q.at(3, 3), [2.0, 1.0, 0.0]);
        assert_eq!(q.at(1, 0), p.at(1, 0));
        let f = p.flipped(true, true);
        assert_eq!(f.at(0, 0), [2.0, 1.0, 0.0]);
        assert_eq!(f.flipped(true, true), p);
    }

    #[test]
    fn downscale_averages_blocks() {
        // 5x2, factor 2: blocks x 0..2 and 2..4 (column 4 dropped), one row of blocks.
        let img = RgbImage::from_fn(5, 2, |x, y| {
            image::Rgb([(10 * x + y) as u8, 100, 7 * x as u8])
        });
        let d = downscale(&img, 2).unwrap();
        assert_eq!(d.dimensions(), (2, 1));
        // (0 + 1 + 10 + 11) / 4 = 5.5 -> 6; (20 + 21 + 30 + 31) / 4 = 25.5 -> 26.
        assert_eq!(d.get_pixel(0, 0).0, [6, 100, 4]);
        assert_eq!(d.get_pixel(1, 0).0, [26, 100, 18]);
        assert!(downscale(&img, 0).is_err() && downscale(&img, 3).is_err());
    }

    #[test]
    fn channel_norm_by_hand() {
        // Two pixels: r 0 and 1 (mean ½, std ½), g constant (std 1), b 0.2 and 0.6.
        let p = px(2, 1, |x, _| [x as f32, 0.3, 0.2 + 0.4 * x as f32]);
        let n = ChannelNorm::from_images(std::iter::once(&p));
        assert_eq!(n.mean[0], 0.5);
        assert_eq!(n.std[0], 0.5);
        assert_eq!(n.std[1], 1.0);
        assert!((n.mean[2] - 0.4).abs() < 1e-6 && (n.std[2] - 0.2).abs() < 1e-6);
        let t = n.tensor(&[&p]).unwrap();
        assert_eq!(t.dims(), &[1, 1, 2, 3]);
        let v = t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(v[0], -1.0);
        assert_eq!(v[3], 1.0);
        assert!((v[1] - 0.0).abs() < 1e-6);
    }
}
