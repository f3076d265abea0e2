//! Synthetic images for the vision tests and benches: a sky gradient with noise and soft
//! clouds, and four drawn "UAV types" that differ in colour and geometry, at any rotation and
//! size; all from seeded RNGs.
#![allow(dead_code)]

use image::{Rgb, RgbImage};
use mmuav_core::UavType;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A sky: blue at the top fading paler downwards, tinted by `tint` (−1..1), with ±6 noise.
pub fn sky(rng: &mut ChaCha8Rng, w: u32, h: u32, tint: f32) -> RgbImage {
    let mut img = RgbImage::new(w, h);
    for y in 0..h {
        let t = y as f32 / h.max(1) as f32;
        let base = [
            110.0 + 70.0 * t + 20.0 * tint,
            150.0 + 50.0 * t + 10.0 * tint,
            225.0 + 20.0 * t - 10.0 * tint,
        ];
        for x in 0..w {
            let px = base.map(|b| (b + rng.random_range(-6.0..6.0)).clamp(0.0, 255.0) as u8);
            img.put_pixel(x, y, Rgb(px));
        }
    }
    img
}

/// Blends `colour` into pixel `(x, y)` with weight `a` (ignored outside the image).
fn blend(img: &mut RgbImage, x: i64, y: i64, colour: [f32; 3], a: f32) {
    if x < 0 || y < 0 || x >= i64::from(img.width()) || y >= i64::from(img.height()) || a <= 0.0 {
        return;
    }
    let p = img.get_pixel_mut(x as u32, y as u32);
    for (v, c) in p.0.iter_mut().zip(colour) {
        *v = (f32::from(*v) * (1.0 - a) + c * a).clamp(0.0, 255.0) as u8;
    }
}

/// Distance from `p` to the segment `a`–`b`.
fn seg_dist(p: [f32; 2], a: [f32; 2], b: [f32; 2]) -> f32 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (qx, qy) = (a[0] + t * dx, a[1] + t * dy);
    ((p[0] - qx).powi(2) + (p[1] - qy).powi(2)).sqrt()
}

/// A shape: segments (end points relative to the centre, in units of the size) of a given
/// half-thickness (also in units of the size, at least 0.6 px), in one colour.
struct Shape {
    segments: Vec<([f32; 2], [f32; 2], f32)>,
    colour: [f32; 3],
}

fn shape(kind: UavType) -> Shape {
    let x_arms = |r: f32, t: f32| vec![([-r, -r], [r, r], t), ([-r, r], [r, -r], t)];
    match kind {
        // White X with thin arms and a small body.
        UavType::Mavic3 => {
            let mut s = x_arms(0.5, 0.03);
            s.push(([-0.06, 0.0], [0.06, 0.0], 0.08));
            Shape {
                segments: s,
                colour: [245.0, 245.0, 240.0],
            }
        }
        // Grey compact X: short, thick arms, a big body.
        UavType::M30 => {
            let mut s = x_arms(0.3, 0.09);
            s.push(([-0.1, 0.0], [0.1, 0.0], 0.18));
            Shape {
                segments: s,
                colour: [135.0, 135.0, 140.0],
            }
        }
        // Dark body with paired arms: two parallel bars through a square body (an H).
        UavType::M300 => Shape {
            segments: vec![
                ([-0.5, -0.22], [0.5, -0.22], 0.05),
                ([-0.5, 0.22], [0.5, 0.22], 0.05),
                ([0.0, -0.15], [0.0, 0.15], 0.17),
            ],
            colour: [60.0, 55.0, 50.0],
        },
        // Large black X with thick arms.
        UavType::Phantom4 => Shape {
            segments: x_arms(0.5, 0.11),
            colour: [15.0, 15.0, 18.0],
        },
    }
}

/// Draws a UAV of `kind` centred at `(cx, cy)`, `size` px across, rotated by `angle` rad, its
/// colour scaled by `light` (sun or shade).
pub fn draw_uav(
    img: &mut RgbImage,
    kind: UavType,
    (cx, cy): (f32, f32),
    size: f32,
    angle: f32,
    light: f32,
) {
    let mut s = shape(kind);
    for c in &mut s.colour {
        *c = (*c * light).min(255.0);
    }
    let (sin, cos) = angle.sin_cos();
    let rot = |p: [f32; 2]| {
        [
            cx + size * (cos * p[0] - sin * p[1]),
            cy + size * (sin * p[0] + cos * p[1]),
        ]
    };
    let half = size * 0.75;
    let (x0, x1) = ((cx - half).floor() as i64, (cx + half).ceil() as i64);
    let (y0, y1) = ((cy - half).floor() as i64, (cy + half).ceil() as i64);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let p = [x as f32 + 0.5, y as f32 + 0.5];
            let mut cover = 0f32;
            for (a, b, t) in &s.segments {
                let r = (t * size).max(0.6);
                let d = seg_dist(p, rot(*a), rot(*b));
                cover = cover.max((r - d + 0.5).clamp(0.0, 1.0));
            }
            blend(img, x, y, s.colour, cover);
        }
    }
}

/// A soft white cloud of radius `r` at `(cx, cy)`.
pub fn draw_cloud(img: &mut RgbImage, cx: f32, cy: f32, r: f32) {
    let (x0, x1) = ((cx - r).floor() as i64, (cx + r).ceil() as i64);
    let (y0, y1) = ((cy - r).floor() as i64, (cy + r).ceil() as i64);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let d = ((x as f32 + 0.5 - cx).powi(2) + (y as f32 + 0.5 - cy).powi(2)).sqrt() / r;
            blend(
                img,
                x,
                y,
                [250.0, 250.0, 252.0],
                0.8 * (1.0 - d * d).max(0.0),
            );
        }
    }
}

/// A dark, round blob of radius `r` (a far UAV as the spotter sees it).
pub fn draw_blob(img: &mut RgbImage, cx: f32, cy: f32, r: f32) {
    let (x0, x1) = ((cx - r - 1.0).floor() as i64, (cx + r + 1.0).ceil() as i64);
    let (y0, y1) = ((cy - r - 1.0).floor() as i64, (cy + r + 1.0).ceil() as i64);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let d = ((x as f32 + 0.5 - cx).powi(2) + (y as f32 + 0.5 - cy).powi(2)).sqrt();
            blend(img, x, y, [35.0, 35.0, 40.0], (r - d + 0.5).clamp(0.0, 1.0));
        }
    }
}

/// A region-of-interest crop of one UAV: a square about 1.5 × its size (at least 12 px), the
/// UAV a little off centre, lit between 0.75 and 1.2 times its colour, on the group's sky.
pub fn uav_crop(rng: &mut ChaCha8Rng, kind: UavType, tint: f32) -> RgbImage {
    let size = rng.random_range(10.0f32..30.0);
    let side = ((size * rng.random_range(1.3f32..1.7)).round() as u32).max(12);
    let mut img = sky(rng, side, side, tint);
    let c = side as f32 / 2.0;
    let (dx, dy) = (rng.random_range(-1.5..1.5), rng.random_range(-1.5..1.5));
    let angle = rng.random_range(0.0..std::f32::consts::TAU);
    let light = rng.random_range(0.75..1.2);
    draw_uav(&mut img, kind, (c + dx, c + dy), size, angle, light);
    img
}

/// Darkens everything outside the ellipse inscribed in the view, as the black surround of a
/// fisheye image circle (with a little noise).
pub fn fisheye_rim(rng: &mut ChaCha8Rng, img: &mut RgbImage) {
    let (w, h) = (img.width() as f32, img.height() as f32);
    for (x, y, p) in img.enumerate_pixels_mut() {
        let u = (x as f32 + 0.5 - w / 2.0) / (w / 2.0);
        let v = (y as f32 + 0.5 - h / 2.0) / (h / 2.0);
        if u * u + v * v > 1.0 {
            p.0 = [(); 3].map(|()| rng.random_range(5u8..15));
        }
    }
}

/// Normalised elliptic radius of `(x, y)` in a `w × h` view (1 on the inscribed ellipse).
fn radius(x: f32, y: f32, w: u32, h: u32) -> f32 {
    let (hw, hh) = (w as f32 / 2.0, h as f32 / 2.0);
    (((x - hw) / hw).powi(2) + ((y - hh) / hh).powi(2)).sqrt()
}

/// A `w × h` view ([`empty_view`]) with one dark blob (radius 1.5–3.5 px) at least 6 px inside
/// the view (and inside the image circle where there is a rim); returns the view and the
/// blob's centre.
pub fn spotter_view(rng: &mut ChaCha8Rng, w: u32, h: u32) -> (RgbImage, [f32; 2]) {
    let (mut img, rim) = view(rng, w, h);
    let (x, y) = loop {
        let x = rng.random_range(6.0..w as f32 - 6.0);
        let y = rng.random_range(6.0..h as f32 - 6.0);
        if !rim || radius(x, y, w, h) < 0.8 {
            break (x, y);
        }
    };
    draw_blob(&mut img, x, y, rng.random_range(1.5..3.5));
    (img, [x, y])
}

/// A `w × h` sky with a cloud or two, half the time inside a fisheye rim, and no UAV.
pub fn empty_view(rng: &mut ChaCha8Rng, w: u32, h: u32) -> RgbImage {
    view(rng, w, h).0
}

/// [`empty_view`] and whether it has a rim.
fn view(rng: &mut ChaCha8Rng, w: u32, h: u32) -> (RgbImage, bool) {
    let tint = rng.random_range(-1.0..1.0);
    let mut img = sky(rng, w, h, tint);
    for _ in 0..rng.random_range(1..3) {
        let (x, y) = (
            rng.random_range(0.0..w as f32),
            rng.random_range(0.0..h as f32),
        );
        draw_cloud(&mut img, x, y, rng.random_range(8.0..25.0));
    }
    let rim = rng.random_bool(0.5);
    if rim {
        fisheye_rim(rng, &mut img);
    }
    (img, rim)
}
