//! What moves against a still background: a detector that needs no training and no
//! calibration, for finding the UAV in images before anything else is known (the camera
//! calibration is estimated from its blobs against the 3-D truth, and the learned parts are
//! trained with that calibration).
//!
//! The background of a sequence is the per-pixel median of a handful of its frames spread
//! in time (a UAV that moves is in each pixel for a minority of them); a frame's blobs are the
//! 8-connected regions where it differs from that background by more than `k` times the
//! frame's robust spread of differences, strongest first. Clouds drift and the sun moves, so
//! this is a candidate finder, not a classifier: the calibration estimator that reads it is
//! robust to outliers.

use image::RgbImage;
use serde::{Deserialize, Serialize};

/// One region that differs from the background.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Blob {
    /// Centroid, in the pixels of the image given (weighted by the difference).
    pub u: f64,
    pub v: f64,
    /// Pixels in the region.
    pub area: usize,
    /// Sum of the differences over the region (in 0..765 per pixel).
    pub strength: f64,
}

/// The per-pixel, per-channel median of same-sized frames; `None` without frames or when
/// their sizes differ.
pub fn median_background(frames: &[&RgbImage]) -> Option<RgbImage> {
    let first = frames.first()?;
    let (w, h) = first.dimensions();
    if frames.iter().any(|f| f.dimensions() != (w, h)) {
        return None;
    }
    let mut out = RgbImage::new(w, h);
    let mut vals = Vec::with_capacity(frames.len());
    for (x, y, p) in out.enumerate_pixels_mut() {
        for c in 0..3 {
            vals.clear();
            vals.extend(frames.iter().map(|f| f.get_pixel(x, y)[c]));
            vals.sort_unstable();
            p[c] = vals[vals.len() / 2];
        }
    }
    Some(out)
}

/// Blob settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BlobConfig {
    /// Threshold in robust spreads of the difference.
    pub k: f64,
    /// Smallest difference counted at all (0..765), whatever the spread.
    pub min_diff: f64,
    /// Regions smaller than this are noise.
    pub min_area: usize,
    /// Regions larger than this are not a small UAV (a cloud, a change of light).
    pub max_area: usize,
    /// At most this many blobs per frame.
    pub max_blobs: usize,
}

impl Default for BlobConfig {
    fn default() -> Self {
        BlobConfig {
            k: 6.0,
            min_diff: 24.0,
            min_area: 2,
            max_area: 4000,
            max_blobs: 5,
        }
    }
}

/// The blobs of `frame` against `background` (same size), strongest first.
pub fn blobs(frame: &RgbImage, background: &RgbImage, cfg: &BlobConfig) -> Vec<Blob> {
    if frame.dimensions() != background.dimensions() {
        return Vec::new();
    }
    let (w, h) = frame.dimensions();
    let diff: Vec<f64> = frame
        .pixels()
        .zip(background.pixels())
        .map(|(a, b)| (0..3).map(|c| f64::from(a[c].abs_diff(b[c]))).sum())
        .collect();
    let threshold = (cfg.k * robust_spread(&diff)).max(cfg.min_diff);
    let mut seen = vec![false; diff.len()];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    for start in 0..diff.len() {
        if seen[start] || diff[start] < threshold {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let (mut su, mut sv, mut s, mut area) = (0.0, 0.0, 0.0, 0usize);
        while let Some(i) = stack.pop() {
            let (x, y) = ((i % w as usize) as i64, (i / w as usize) as i64);
            su += x as f64 * diff[i];
            sv += y as f64 * diff[i];
            s += diff[i];
            area += 1;
            for (dx, dy) in NEIGHBOURS {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx >= i64::from(w) || ny >= i64::from(h) {
                    continue;
                }
                let j = ny as usize * w as usize + nx as usize;
                if !seen[j] && diff[j] >= threshold {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        if area >= cfg.min_area && area <= cfg.max_area && s > 0.0 {
            out.push(Blob {
                u: su / s,
                v: sv / s,
                area,
                strength: s,
            });
        }
    }
    out.sort_by(|a, b| b.strength.total_cmp(&a.strength));
    out.truncate(cfg.max_blobs);
    out
}

const NEIGHBOURS: [(i64, i64); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

/// 1.4826 times the median absolute deviation from the median, over a sample of the values.
fn robust_spread(v: &[f64]) -> f64 {
    let step = (v.len() / 20_000).max(1);
    let mut s: Vec<f64> = v.iter().step_by(step).copied().collect();
    if s.is_empty() {
        return 0.0;
    }
    s.sort_by(f64::total_cmp);
    let med = s[s.len() / 2];
    let mut dev: Vec<f64> = s.iter().map(|x| (x - med).abs()).collect();
    dev.sort_by(f64::total_cmp);
    med + 1.4826 * dev[dev.len() / 2]
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;

    fn sky(w: u32, h: u32, seed: u32) -> RgbImage {
        RgbImage::from_fn(w, h, |x, y| {
            // A gradient with a little deterministic noise.
            let n = ((x * 7 + y * 13 + seed * 31) % 5) as u8;
            Rgb([100 + (y / 4) as u8 + n, 150 + n, 220 - (y / 8) as u8])
        })
    }

    fn with_square(mut img: RgbImage, cx: u32, cy: u32, r: u32) -> RgbImage {
        for y in cy - r..=cy + r {
            for x in cx - r..=cx + r {
                img.put_pixel(x, y, Rgb([20, 20, 25]));
            }
        }
        img
    }

    #[test]
    fn a_moving_dark_square_is_found_where_it_is() {
        let frames: Vec<RgbImage> = (0..5)
            .map(|i| with_square(sky(160, 120, i), 20 + 25 * i, 60, 2))
            .collect();
        let refs: Vec<&RgbImage> = frames.iter().collect();
        let bg = median_background(&refs).unwrap();
        for (i, f) in frames.iter().enumerate() {
            let b = blobs(f, &bg, &BlobConfig::default());
            assert!(!b.is_empty(), "frame {i}");
            assert!(
                (b[0].u - f64::from(20 + 25 * i as u32)).abs() < 0.5,
                "{:?}",
                b[0]
            );
            assert!((b[0].v - 60.0).abs() < 0.5);
            assert_eq!(b[0].area, 25);
        }
        // A frame with nothing in it has no blob.
        assert!(blobs(&sky(160, 120, 9), &bg, &BlobConfig::default()).is_empty());
        // Sizes that differ give nothing rather than nonsense.
        assert!(blobs(&sky(10, 10, 0), &bg, &BlobConfig::default()).is_empty());
        assert!(median_background(&[&frames[0], &sky(10, 10, 0)]).is_none());
    }
}
