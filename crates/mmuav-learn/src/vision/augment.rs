//! Image augmentations for training, drawn from the training run's `ChaCha8Rng` in a fixed
//! order (so the same seed gives the same images): a geometric [`Jitter`] (flips, rotation by
//! any angle, scale, translation: one bilinear warp about the image centre, the edge replicated
//! outside) and a [`Photometric`] one (blur, contrast, brightness, noise).

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::Pixels;
use crate::error::{LearnError, Result};

/// Geometric augmentation of an image, about its centre; the output has the input's size.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Jitter {
    /// Probability of a left-right mirror, and (independently) of a top-bottom one.
    pub flip_prob: f64,
    /// Rotation uniform in ±this, radians (π: any angle, as a camera looking up sees a UAV at
    /// any yaw).
    pub max_rotation: f64,
    /// Zoom factor uniform in `[scale[0], scale[1]]` (> 1 makes the object larger).
    pub scale: [f64; 2],
    /// Translation uniform in ±this fraction of the side, on each axis.
    pub max_shift: f64,
}

impl Default for Jitter {
    fn default() -> Self {
        Self {
            flip_prob: 0.5,
            max_rotation: std::f64::consts::PI,
            scale: [0.8, 1.25],
            max_shift: 0.1,
        }
    }
}

impl Jitter {
    /// No geometric change.
    pub fn none() -> Self {
        Self {
            flip_prob: 0.0,
            max_rotation: 0.0,
            scale: [1.0, 1.0],
            max_shift: 0.0,
        }
    }

    pub(crate) fn validate(&self) -> Result<()> {
        let [s0, s1] = self.scale;
        let ok = (0.0..=1.0).contains(&self.flip_prob)
            && self.max_rotation.is_finite()
            && self.max_rotation >= 0.0
            && s0.is_finite()
            && s1.is_finite()
            && s0 > 0.0
            && s0 <= s1
            && (0.0..=1.0).contains(&self.max_shift);
        if ok {
            Ok(())
        } else {
            Err(LearnError::Config(
                "jitter: flip_prob and max_shift must lie in [0, 1], max_rotation >= 0, 0 < scale[0] <= scale[1]"
                    .into(),
            ))
        }
    }

    /// One jittered copy of `src`.
    pub fn apply(&self, src: &Pixels, rng: &mut ChaCha8Rng) -> Pixels {
        self.draw(src.width, src.height, rng).apply(src)
    }

    /// One draw of the warp for a `width × height` image.
    pub fn draw(&self, width: usize, height: usize, rng: &mut ChaCha8Rng) -> Warp {
        let flip_x = chance(rng, self.flip_prob);
        let flip_y = chance(rng, self.flip_prob);
        let rotation = uniform(rng, -self.max_rotation, self.max_rotation) as f32;
        let scale = uniform(rng, self.scale[0], self.scale[1]) as f32;
        let tx = uniform(rng, -self.max_shift, self.max_shift) as f32 * width as f32;
        let ty = uniform(rng, -self.max_shift, self.max_shift) as f32 * height as f32;
        Warp {
            rotation,
            scale,
            shift: [tx, ty],
            flip_x,
            flip_y,
        }
    }
}

/// One geometric transform about the image centre: mirror(s), then rotation (counter-clockwise
/// on screen, radians), zoom and shift (pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Warp {
    pub rotation: f32,
    pub scale: f32,
    pub shift: [f32; 2],
    pub flip_x: bool,
    pub flip_y: bool,
}

impl Warp {
    /// The warped image (bilinear, the edge replicated outside the source).
    pub fn apply(&self, src: &Pixels) -> Pixels {
        let (sin, cos) = self.rotation.sin_cos();
        let (cx, cy) = (src.width as f32 / 2.0, src.height as f32 / 2.0);
        let mut data = Vec::with_capacity(src.data.len());
        for v in 0..src.height {
            for u in 0..src.width {
                // Output pixel centre, relative to the shifted centre, back through the zoom
                // and the rotation (and the mirrors) to the source.
                let dx = u as f32 + 0.5 - cx - self.shift[0];
                let dy = v as f32 + 0.5 - cy - self.shift[1];
                let mut sx = (cos * dx + sin * dy) / self.scale;
                let mut sy = (cos * dy - sin * dx) / self.scale;
                if self.flip_x {
                    sx = -sx;
                }
                if self.flip_y {
                    sy = -sy;
                }
                data.extend_from_slice(&src.sample(cx + sx, cy + sy));
            }
        }
        Pixels {
            width: src.width,
            height: src.height,
            data,
        }
    }
}

/// True with probability `p` (never for `p ≤ 0`, always for `p ≥ 1`); draws nothing for
/// `p ≤ 0`.
pub(crate) fn chance(rng: &mut ChaCha8Rng, p: f64) -> bool {
    p > 0.0 && rng.random::<f64>() < p
}

/// Uniform in `[lo, hi]` (`lo` when the range is empty).
fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    if hi > lo {
        rng.random_range(lo..=hi)
    } else {
        lo
    }
}

/// Photometric augmentation: `v' = clamp((blur(v) − ½)·c + ½ + b + n)` with contrast `c`,
/// brightness `b` per image and noise `n` per value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Photometric {
    /// Brightness offset uniform in ±this.
    pub brightness: f32,
    /// Contrast factor uniform in `1 ± this`.
    pub contrast: f32,
    /// Probability of a 3×3 binomial blur (`[1 2 1]/4` on each axis).
    pub blur_prob: f64,
    /// Uniform noise in ±this on every value.
    pub noise: f32,
    /// Gain uniform in `1 ± this` on every value (0: none; no draw is made): a change of
    /// exposure that keeps ratios, where `brightness` would shift them.
    #[serde(default)]
    pub gain: f32,
}

impl Default for Photometric {
    fn default() -> Self {
        Self {
            brightness: 0.1,
            contrast: 0.2,
            blur_prob: 0.3,
            noise: 0.02,
            gain: 0.0,
        }
    }
}

impl Photometric {
    /// No change.
    pub fn none() -> Self {
        Self {
            brightness: 0.0,
            contrast: 0.0,
            blur_prob: 0.0,
            noise: 0.0,
            gain: 0.0,
        }
    }

    pub(crate) fn validate(&self) -> Result<()> {
        let ok = (0.0..=1.0).contains(&self.brightness)
            && (0.0..1.0).contains(&self.contrast)
            && (0.0..=1.0).contains(&self.blur_prob)
            && (0.0..=1.0).contains(&self.noise)
            && (0.0..1.0).contains(&self.gain);
        if ok {
            Ok(())
        } else {
            Err(LearnError::Config(
                "photometric: brightness, blur_prob and noise must lie in [0, 1], contrast and gain in [0, 1)"
                    .into(),
            ))
        }
    }

    /// Applies one draw to `img` in place.
    pub fn apply(&self, img: &mut Pixels, rng: &mut ChaCha8Rng) {
        if chance(rng, self.blur_prob) {
            *img = blurred(img);
        }
        let c = uniform(
            rng,
            1.0 - f64::from(self.contrast),
            1.0 + f64::from(self.contrast),
        );
        let b = uniform(rng, -f64::from(self.brightness), f64::from(self.brightness));
        let g = if self.gain > 0.0 {
            uniform(rng, 1.0 - f64::from(self.gain), 1.0 + f64::from(self.gain)) as f32
        } else {
            1.0
        };
        let (c, b) = (c as f32, b as f32);
        let noise = self.noise;
        for v in &mut img.data {
            let n = if noise > 0.0 {
                rng.random_range(-noise..=noise)
            } else {
                0.0
            };
            *v = ((*v * g - 0.5) * c + 0.5 + b + n).clamp(0.0, 1.0);
        }
    }
}

/// The 3×3 binomial blur (`[1 2 1]/4` along x, then y; edges replicated).
pub fn blurred(img: &Pixels) -> Pixels {
    let pass = |src: &Pixels, ax: isize, ay: isize| {
        let mut data = Vec::with_capacity(src.data.len());
        for y in 0..src.height as isize {
            for x in 0..src.width as isize {
                let (a, m, b) = (src.at(x - ax, y - ay), src.at(x, y), src.at(x + ax, y + ay));
                for c in 0..3 {
                    data.push(0.25 * a[c] + 0.5 * m[c] + 0.25 * b[c]);
                }
            }
        }
        Pixels {
            width: src.width,
            height: src.height,
            data,
        }
    };
    pass(&pass(img, 1, 0), 0, 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn gain_keeps_ratios_and_draws_nothing_when_off() {
        let img = Pixels {
            width: 2,
            height: 1,
            data: vec![0.2, 0.2, 0.2, 0.4, 0.4, 0.4],
        };
        let gain = Photometric {
            gain: 0.3,
            ..Photometric::none()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut seen = Vec::new();
        for _ in 0..20 {
            let mut x = img.clone();
            gain.apply(&mut x, &mut rng);
            assert!((x.data[3] / x.data[0] - 2.0).abs() < 1e-5, "{:?}", x.data);
            assert!((0.7 * 0.2 - 1e-6..=1.3 * 0.2 + 1e-6).contains(&x.data[0]));
            seen.push(x.data[0]);
        }
        assert!(seen.iter().any(|v| *v < 0.19) && seen.iter().any(|v| *v > 0.21));
        // Off, it leaves the image as it was.
        let mut x = img.clone();
        Photometric::none().apply(&mut x, &mut rng);
        assert!(x
            .data
            .iter()
            .zip(&img.data)
            .all(|(a, b)| (a - b).abs() < 1e-6));
    }

    /// A 4×4 image, black but for one white pixel at `(x, y)`.
    fn dot(x: usize, y: usize) -> Pixels {
        let mut data = vec![0f32; 4 * 4 * 3];
        for c in 0..3 {
            data[(y * 4 + x) * 3 + c] = 1.0;
        }
        Pixels {
            width: 4,
            height: 4,
            data,
        }
    }

    fn close(a: &Pixels, b: &Pixels) {
        for (u, v) in a.data.iter().zip(&b.data) {
            assert!((u - v).abs() < 1e-5, "{:?} vs {:?}", a.data, b.data);
        }
    }

    fn warp(rotation: f32, scale: f32, shift: [f32; 2], flips: (bool, bool)) -> Warp {
        Warp {
            rotation,
            scale,
            shift,
            flip_x: flips.0,
            flip_y: flips.1,
        }
    }

    #[test]
    fn warps_move_pixels_where_the_geometry_says() {
        let img = dot(1, 3);
        assert_eq!(
            Jitter::none().apply(&img, &mut ChaCha8Rng::seed_from_u64(1)),
            img
        );
        // Output (u, v) reads the source at c + R(−θ)·(p − c): for a quarter turn, output
        // centre (0.5, 1.5) reads (1.5, 3.5), so the dot at (1, 3) lands at (0, 1).
        let quarter = std::f32::consts::FRAC_PI_2;
        close(
            &warp(quarter, 1.0, [0.0; 2], (false, false)).apply(&img),
            &dot(0, 1),
        );
        // Both mirrors are a half turn: (1, 3) -> (2, 0).
        close(
            &warp(0.0, 1.0, [0.0; 2], (true, true)).apply(&img),
            &dot(2, 0),
        );
        close(
            &warp(2.0 * quarter, 1.0, [0.0; 2], (false, false)).apply(&img),
            &dot(2, 0),
        );
        // A shift of one pixel right and one up: (1, 2) -> (2, 1) (the bottom row, read from
        // outside, replicates the black edge).
        close(
            &warp(0.0, 1.0, [1.0, -1.0], (false, false)).apply(&dot(1, 2)),
            &dot(2, 1),
        );
        // Zoom 2 about the centre (2, 2): output centre (2.5, 2.5) reads (2.25, 2.25), a blend
        // of source pixels (1..2, 1..2) weighted 1/16, 3/16, 3/16, 9/16.
        let z = warp(0.0, 2.0, [0.0; 2], (false, false)).apply(&dot(2, 2));
        assert!((z.data[(2 * 4 + 2) * 3] - 9.0 / 16.0).abs() < 1e-6);
    }

    #[test]
    fn jitter_draws_are_seeded() {
        let img = dot(1, 2);
        let j = Jitter::default();
        let run = |seed| j.apply(&img, &mut ChaCha8Rng::seed_from_u64(seed));
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }

    #[test]
    fn blur_spreads_a_dot_binomially() {
        let b = blurred(&dot(1, 1));
        let v = |x: usize, y: usize| b.data[(y * 4 + x) * 3];
        assert_eq!(v(1, 1), 0.25);
        assert_eq!(v(2, 1), 0.125);
        assert_eq!(v(2, 2), 0.0625);
        assert_eq!(v(3, 3), 0.0);
    }

    #[test]
    fn photometric_none_is_the_identity_and_draws_are_seeded() {
        let mut img = dot(2, 2);
        img.data[0] = 0.3;
        let orig = img.clone();
        Photometric::none().apply(&mut img, &mut ChaCha8Rng::seed_from_u64(3));
        assert_eq!(img, orig);
        let run = |seed| {
            let mut i = orig.clone();
            Photometric::default().apply(&mut i, &mut ChaCha8Rng::seed_from_u64(seed));
            i
        };
        assert_eq!(run(4), run(4));
        assert_ne!(run(4), run(5));
        assert!(run(4).data.iter().all(|v| (0.0..=1.0).contains(v)));
    }
}
