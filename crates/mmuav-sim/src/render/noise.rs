//! Value noise: smooth pseudo-random fields from random values on a lattice, interpolated
//! with a smoothstep. Periodic in every direction, so a texture tiles and a skyline closes
//! around the horizon. Written by hand: a few lines, and the renderer needs it periodic and
//! fast to fill a whole texture, which general noise crates do not offer together.

use rand::Rng;

/// Smoothstep weight of the fraction `t` in 0..1.
fn smooth(t: f64) -> f64 {
    t * t * (3.0 - 2.0 * t)
}

/// Periodic 1-D value noise: `n` random values in 0..1 around a circle.
#[derive(Debug, Clone, PartialEq)]
pub struct Noise1 {
    v: Vec<f32>,
}

impl Noise1 {
    /// `n` (at least 1) random values.
    pub fn new<R: Rng>(n: usize, rng: &mut R) -> Self {
        Self {
            v: (0..n.max(1)).map(|_| rng.random::<f32>()).collect(),
        }
    }

    /// The field at `x` in lattice units (period `n`), 0..1.
    pub fn at(&self, x: f64) -> f32 {
        let n = self.v.len();
        let fx = x.rem_euclid(n as f64);
        let i = (fx.floor() as usize).min(n - 1);
        let t = smooth(fx - i as f64) as f32;
        let a = self.v[i];
        let b = self.v[(i + 1) % n];
        a + (b - a) * t
    }
}

/// Periodic 2-D value noise on an `n × n` lattice.
#[derive(Debug, Clone, PartialEq)]
pub struct Noise2 {
    n: usize,
    v: Vec<f32>,
}

impl Noise2 {
    /// `n × n` (n at least 1) random values.
    pub fn new<R: Rng>(n: usize, rng: &mut R) -> Self {
        let n = n.max(1);
        Self {
            n,
            v: (0..n * n).map(|_| rng.random::<f32>()).collect(),
        }
    }

    fn get(&self, i: usize, j: usize) -> f32 {
        self.v[(j % self.n) * self.n + (i % self.n)]
    }

    /// The field at `(x, y)` in lattice units (period `n` both ways), 0..1.
    pub fn at(&self, x: f64, y: f64) -> f32 {
        let n = self.n as f64;
        let (fx, fy) = (x.rem_euclid(n), y.rem_euclid(n));
        let (i, j) = (fx.floor() as usize, fy.floor() as usize);
        let tx = smooth(fx - i as f64) as f32;
        let ty = smooth(fy - j as f64) as f32;
        let a = self.get(i, j) + (self.get(i + 1, j) - self.get(i, j)) * tx;
        let b = self.get(i, j + 1) + (self.get(i + 1, j + 1) - self.get(i, j + 1)) * tx;
        a + (b - a) * ty
    }
}

/// A `size × size` periodic fractal texture (the sum of value-noise octaves), 0..1: octave
/// `k` has lattice cells `cells[k]` texels wide (each must divide `size`) and weight
/// `gain^k`, normalised by the weights' sum.
pub fn fractal_texture<R: Rng>(size: usize, cells: &[usize], gain: f32, rng: &mut R) -> Vec<f32> {
    let mut out = vec![0.0f32; size * size];
    let mut amp = 1.0f32;
    let mut total = 0.0f32;
    for &cell in cells {
        if cell == 0 || !size.is_multiple_of(cell) {
            continue;
        }
        add_octave(&mut out, size, cell, amp, &Noise2::new(size / cell, rng));
        total += amp;
        amp *= gain;
    }
    if total > 0.0 {
        out.iter_mut().for_each(|v| *v /= total);
    }
    out
}

/// Adds one octave (lattice `noise`, cells `cell` texels wide) times `amp` to `out`, texel by
/// texel with precomputed interpolation weights (the hot loop of a sequence's set-up).
fn add_octave(out: &mut [f32], size: usize, cell: usize, amp: f32, noise: &Noise2) {
    let w: Vec<f32> = (0..cell)
        .map(|k| smooth((k as f64 + 0.5) / cell as f64) as f32)
        .collect();
    for (y, row) in out.chunks_exact_mut(size).enumerate() {
        let (j, ty) = (y / cell, w[y % cell]);
        for (x, v) in row.iter_mut().enumerate() {
            let (i, tx) = (x / cell, w[x % cell]);
            let a = noise.get(i, j) + (noise.get(i + 1, j) - noise.get(i, j)) * tx;
            let b = noise.get(i, j + 1) + (noise.get(i + 1, j + 1) - noise.get(i, j + 1)) * tx;
            *v += amp * (a + (b - a) * ty);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_periodic_and_bounded() {
        let mut r = crate::seed::rng(1);
        let n1 = Noise1::new(8, &mut r);
        assert!((n1.at(0.3) - n1.at(8.3)).abs() < 1e-6);
        assert!((n1.at(-0.7) - n1.at(7.3)).abs() < 1e-6);
        let n2 = Noise2::new(4, &mut r);
        assert!((n2.at(1.2, 3.9) - n2.at(5.2, -0.1)).abs() < 1e-6);
        // At lattice points the field is the drawn value itself.
        assert_eq!(n2.at(2.0, 1.0), n2.get(2, 1));
        let t = fractal_texture(64, &[32, 16, 8], 0.5, &mut r);
        assert_eq!(t.len(), 64 * 64);
        assert!(t.iter().all(|v| (0.0..=1.0).contains(v)));
        // Tiles: the last column continues into the first as smoothly as any neighbours.
        let jump = |a: usize, b: usize| {
            (0..64)
                .map(|y| (t[y * 64 + a] - t[y * 64 + b]).abs())
                .fold(0.0f32, f32::max)
        };
        assert!(jump(63, 0) < 0.2, "{}", jump(63, 0));
    }
}
