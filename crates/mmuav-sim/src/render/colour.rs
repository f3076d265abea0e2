//! Linear RGB colours as `[f32; 3]` in 0..1 (1 = full scale of the 8-bit image), with the few
//! operations the renderer mixes them with.

use rand::Rng;

/// A colour, each channel 0..1 (brighter values saturate when written).
pub type Rgb = [f32; 3];

/// `a + (b − a)·t`.
pub fn mix(a: Rgb, b: Rgb, t: f32) -> Rgb {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

/// `a·k`.
pub fn scale(a: Rgb, k: f32) -> Rgb {
    [a[0] * k, a[1] * k, a[2] * k]
}

/// `a + b`.
pub fn add(a: Rgb, b: Rgb) -> Rgb {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// Channel-wise product.
pub fn mul(a: Rgb, b: Rgb) -> Rgb {
    [a[0] * b[0], a[1] * b[1], a[2] * b[2]]
}

/// One channel to 8 bits (saturating; NaN is 0).
pub fn channel_u8(v: f32) -> u8 {
    (v * 255.0 + 0.5).clamp(0.0, 255.0) as u8
}

/// The colour to 8 bits a channel.
pub fn to_u8(c: Rgb) -> [u8; 3] {
    [channel_u8(c[0]), channel_u8(c[1]), channel_u8(c[2])]
}

/// `c` with each channel moved by up to `±amount` (uniform), kept in 0..1.
pub fn jitter<R: Rng>(c: Rgb, amount: f32, rng: &mut R) -> Rgb {
    let mut out = c;
    for v in &mut out {
        *v = (*v + rng.random_range(-amount..=amount)).clamp(0.0, 1.0);
    }
    out
}

/// Hermite smoothstep of `x` between `lo` and `hi` (0 below, 1 above).
pub fn smoothstep(lo: f32, hi: f32, x: f32) -> f32 {
    if hi <= lo {
        return if x >= hi { 1.0 } else { 0.0 };
    }
    let t = ((x - lo) / (hi - lo)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mixing_and_quantising() {
        assert_eq!(
            mix([0.0, 1.0, 0.5], [1.0, 0.0, 0.5], 0.25),
            [0.25, 0.75, 0.5]
        );
        assert_eq!(to_u8([0.0, 0.5, 2.0]), [0, 128, 255]);
        assert_eq!(channel_u8(f32::NAN), 0);
        assert_eq!(smoothstep(0.0, 1.0, 0.5), 0.5);
        assert_eq!(smoothstep(0.0, 1.0, -1.0), 0.0);
        assert_eq!(smoothstep(1.0, 1.0, 1.0), 1.0);
    }
}
