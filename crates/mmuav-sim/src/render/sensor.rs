//! The sensor and the file: Gaussian noise on every channel of the pixels that get light
//! (inside the image circles), drawn once per sequence into a table that each frame reads
//! from its own random offsets (a frame costs an add per byte, not a Gaussian draw), and the
//! PNG encoding with the `image` crate's fast (fdeflate) compression.
//!
//! The noise decides the file size with that encoder (a 2560×960 frame, clear sky): no noise
//! ~0.9 MB, sigma 0.35 ~1.45 MB, 0.6 ~1.7 MB, 1 ~1.9 MB.

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Length of the noise table (a power of two).
const TABLE: usize = 1 << 20;
/// Longest run read from one offset, bytes.
const RUN: usize = 4096;

/// A sequence's sensor noise.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorNoise {
    /// Rounded N(0, sigma²) grey levels; empty without noise.
    table: Vec<i8>,
}

impl SensorNoise {
    /// Noise of `sigma` grey levels (none at 0 or below).
    pub fn new<R: Rng>(sigma: f64, rng: &mut R) -> Self {
        if !(sigma.is_finite() && sigma > 0.0) {
            return SensorNoise { table: Vec::new() };
        }
        let table = (0..TABLE + RUN)
            .map(|_| {
                let z: f64 = StandardNormal.sample(rng);
                (z * sigma).round().clamp(-127.0, 127.0) as i8
            })
            .collect();
        SensorNoise { table }
    }

    /// Adds noise to the byte ranges `spans` of `img`, from offsets drawn from `rng`.
    pub fn apply<R: Rng>(
        &self,
        img: &mut [u8],
        spans: impl Iterator<Item = (usize, usize)>,
        rng: &mut R,
    ) {
        if self.table.is_empty() {
            return;
        }
        for (a, b) in spans {
            let Some(span) = img.get_mut(a..b) else {
                continue;
            };
            for run in span.chunks_mut(RUN) {
                let off = rng.random_range(0..TABLE);
                let len = run.len();
                for (p, &n) in run.iter_mut().zip(&self.table[off..off + len]) {
                    *p = p.saturating_add_signed(n);
                }
            }
        }
    }
}

/// `rgb` (8-bit RGB, `width × height`) as a PNG, fast compression with the `Sub` filter. The
/// adaptive filter (each row tries all five) made files 4 % smaller and cost 30 % more time:
/// one core encoded a 2560×960 frame in 14.8 ms adaptive, 11.3 ms `Sub` (1.40 against
/// 1.45 MB), and a whole frame (render and encode) went from 21.5 to 16.8 ms
/// (`taskset -c 0 cargo bench -p mmuav-sim --bench render`).
pub fn encode_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, image::ImageError> {
    let mut out = Vec::with_capacity(rgb.len() / 4);
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Sub).write_image(
        rgb,
        width,
        height,
        ExtendedColorType::Rgb8,
    )?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_has_its_sigma_and_stays_in_the_spans() {
        let mut r = crate::seed::rng(2);
        let noise = SensorNoise::new(2.0, &mut r);
        let mut img = vec![128u8; 20_000];
        noise.apply(&mut img, [(0, 10_000)].into_iter(), &mut r);
        let d: Vec<f64> = img[..10_000]
            .iter()
            .map(|&v| f64::from(v) - 128.0)
            .collect();
        let var = d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64;
        assert!((var.sqrt() - 2.0).abs() < 0.15, "{}", var.sqrt());
        assert!(img[10_000..].iter().all(|&v| v == 128));
        let mut flat = vec![7u8; 100];
        SensorNoise::new(0.0, &mut r).apply(&mut flat, [(0, 100)].into_iter(), &mut r);
        assert!(flat.iter().all(|&v| v == 7));
    }

    #[test]
    fn png_round_trips() {
        let rgb: Vec<u8> = (0..4 * 3 * 3).map(|i| (i * 7) as u8).collect();
        let png = encode_png(&rgb, 4, 3).unwrap();
        let back = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!(back.dimensions(), (4, 3));
        assert_eq!(back.into_raw(), rgb);
    }
}
