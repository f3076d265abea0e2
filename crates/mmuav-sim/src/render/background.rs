//! A sequence's background, precomputed once: for every pixel of every view the sky in its
//! direction (the per-pixel ray from the lens, [`mmuav_camera::Lens::unproject`], turned into
//! the rig frame), the site's skyline over it, vignetting, and black outside the image circle.
//! Clouds move, so they are kept apart: each open-sky pixel records where its ray meets a
//! periodic cloud texture (a curved cloud layer) and the cloud's colour there; a frame blends
//! the texture, shifted by the wind, into a copy of the static image. That keeps a frame's
//! cost to a copy and one texture look-up per sky pixel (once for views that are alike).

use mmuav_camera::{Camera, Rig};
use nalgebra::Vector3;
use rand::Rng;

use super::colour::{smoothstep, to_u8, Rgb};
use super::noise::fractal_texture;
use super::site::Skyline;
use super::sky::Sky;

/// Side of the cloud texture, texels (a power of two).
const TEX: usize = 1024;
/// Fraction bits of the fixed-point texture coordinates.
const TEX_FRAC: u32 = 6;
/// Texels per unit of the cloud layer's coordinate `d.xy / (d.z + CURVE)`.
const TEX_SCALE: f64 = 340.0;
/// Curvature of the cloud layer: the horizon is only `1/CURVE²` times as compressed as the
/// zenith, which keeps the texture from aliasing near the rim.
const CURVE: f64 = 0.7;

/// One open-sky pixel of the whole image: where clouds blend in.
#[derive(Debug, Clone, Copy, PartialEq)]
struct CloudPixel {
    /// Pixel index in the whole image, at the part's first view.
    idx: u32,
    /// Texture coordinates, fixed point (`TEX_FRAC` fraction bits).
    tu: u16,
    tv: u16,
    /// How much cloud can show here, 0..=255.
    weight: u8,
    rgb: [u8; 3],
}

/// One view's part, in view-local pixels.
#[derive(Debug, Clone, PartialEq)]
struct ViewPart {
    width: usize,
    rgb: Vec<u8>,
    clouds: Vec<CloudPixel>,
    /// Per row, the columns inside the image circle (`start..end`).
    rows: Vec<(u32, u32)>,
}

/// The clouds of one sequence: density texture and wind.
#[derive(Debug, Clone, PartialEq)]
pub struct Clouds {
    texture: Vec<u8>,
    /// Drift, texels per second.
    wind: [f64; 2],
}

impl Clouds {
    /// Draws a cloud field covering `cover` of the sky, drifting at 1–6 texels (about 1.5–9
    /// pixels near the zenith) per second.
    pub fn draw<R: Rng>(cover: f32, rng: &mut R) -> Self {
        let field = fractal_texture(TEX, &[128, 64, 32, 16, 8], 0.5, rng);
        let th = quantile(&field, 1.0 - cover.clamp(0.0, 1.0));
        let texture = field
            .iter()
            .map(|&v| {
                let edge = smoothstep(th - 0.03, th + 0.05, v);
                let core = 0.6 + 0.4 * smoothstep(th, th + 0.15, v);
                (edge * core * 255.0).round() as u8
            })
            .collect();
        let dir = rng.random_range(0.0..std::f64::consts::TAU);
        let speed = rng.random_range(1.0..6.0);
        Clouds {
            texture,
            wind: [speed * dir.cos(), speed * dir.sin()],
        }
    }

    /// The texture shift at `secs`, fixed point.
    fn shift(&self, secs: f64) -> (u16, u16) {
        let s = f64::from(1u32 << TEX_FRAC);
        let wrap = |v: f64| ((v * s).round() as i64).rem_euclid(1 << 16) as u16;
        (wrap(self.wind[0] * secs), wrap(self.wind[1] * secs))
    }
}

/// The value below which a fraction `q` of `v` lies (`v` in 0..1; 1024-bin histogram).
fn quantile(v: &[f32], q: f32) -> f32 {
    let mut hist = [0usize; 1024];
    for &x in v {
        hist[((x * 1023.0) as usize).min(1023)] += 1;
    }
    let target = (q.clamp(0.0, 1.0) * v.len() as f32) as usize;
    let mut seen = 0;
    for (i, &n) in hist.iter().enumerate() {
        seen += n;
        if seen > target {
            return i as f32 / 1023.0;
        }
    }
    1.0
}

/// The static image, the cloud pixels and the image circles of a sequence. Views that are
/// pixel for pixel alike (the default rig's two) share one part, painted once a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Background {
    width: usize,
    height: usize,
    /// The distinct views' parts.
    parts: Vec<ViewPart>,
    /// Per camera: its part and its first column in the whole image.
    views: Vec<(usize, usize)>,
    field: Clouds,
}

/// Two cameras whose views are identical pixel for pixel (same lens, size, circle and
/// turn; their positions do not matter for a background at infinity).
fn same_view(a: &Camera, b: &Camera) -> bool {
    a.lens == b.lens
        && a.width == b.width
        && a.height == b.height
        && a.max_angle_deg == b.max_angle_deg
        && a.extrinsics.rotation_vector_rad == b.extrinsics.rotation_vector_rad
}

impl Background {
    /// Precomputes the background of `rig`'s views under `sky` at a site with `skyline`, with
    /// `clouds` and `vignetting` (brightness lost at the circle's edge).
    pub fn new(rig: &Rig, sky: &Sky, skyline: &Skyline, clouds: Clouds, vignetting: f32) -> Self {
        let (width, height) = (rig.width as usize, rig.height as usize);
        let mut parts: Vec<ViewPart> = Vec::new();
        let mut firsts: Vec<usize> = Vec::new();
        let mut views = Vec::new();
        for (i, cam) in rig.cameras.iter().enumerate() {
            let part = match firsts.iter().position(|&j| same_view(&rig.cameras[j], cam)) {
                Some(p) => p,
                None => {
                    parts.push(view_part(cam, width, sky, skyline, vignetting));
                    firsts.push(i);
                    parts.len() - 1
                }
            };
            views.push((part, cam.offset_x as usize));
        }
        Background {
            width,
            height,
            parts,
            views,
            field: clouds,
        }
    }

    /// Image size.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Writes the background at `secs` (seconds since the sequence start) into `out`: every
    /// view's static image with the clouds blended in. `out` must be empty (it is then sized
    /// and blackened) or hold an earlier frame of this background: what lies outside every
    /// view is left as it is, black.
    pub fn paint(&self, secs: f64, out: &mut Vec<u8>) {
        let len = self.width * self.height * 3;
        if out.len() != len {
            out.clear();
            out.resize(len, 0);
        }
        let shift = self.field.shift(secs);
        for (p, part) in self.parts.iter().enumerate() {
            let mut places = self.views.iter().filter(|v| v.0 == p).map(|v| v.1);
            let Some(first) = places.next() else {
                continue;
            };
            let row = 3 * part.width;
            for (y, src) in part.rgb.chunks_exact(row).enumerate() {
                let start = 3 * (y * self.width + first);
                if let Some(dst) = out.get_mut(start..start + row) {
                    dst.copy_from_slice(src);
                }
            }
            blend_clouds(out, &part.clouds, &self.field.texture, shift);
            for x0 in places {
                for y in 0..self.height.min(part.rgb.len() / row.max(1)) {
                    let (a, b) = (3 * (y * self.width + first), 3 * (y * self.width + x0));
                    if b + row <= out.len() && a + row <= out.len() {
                        out.copy_within(a..a + row, b);
                    }
                }
            }
        }
    }

    /// Whether view `view`'s local pixel `(x, y)` lies inside its image circle.
    pub fn inside(&self, view: usize, x: usize, y: usize) -> bool {
        self.views
            .get(view)
            .and_then(|&(p, _)| self.parts.get(p))
            .and_then(|part| part.rows.get(y))
            .is_some_and(|&(a, b)| (a as usize..b as usize).contains(&x))
    }

    /// Byte ranges of the whole image inside the image circles (where the sensor gets light),
    /// one per view and row.
    pub fn lit_spans(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        let w = self.width;
        self.views.iter().flat_map(move |&(p, x0)| {
            let rows = self.parts.get(p).map_or(&[][..], |part| &part.rows[..]);
            rows.iter()
                .enumerate()
                .filter(|(_, (a, b))| b > a)
                .map(move |(y, &(a, b))| {
                    (3 * (y * w + x0 + a as usize), 3 * (y * w + x0 + b as usize))
                })
        })
    }
}

/// Blends the cloud texture, shifted by `(du, dv)`, into a view's pixels.
fn blend_clouds(rgb: &mut [u8], clouds: &[CloudPixel], tex: &[u8], (du, dv): (u16, u16)) {
    for c in clouds {
        let x = usize::from(c.tu.wrapping_add(du) >> TEX_FRAC);
        let y = usize::from(c.tv.wrapping_add(dv) >> TEX_FRAC);
        let density = u32::from(
            tex.get((y * TEX + x) & (TEX * TEX - 1))
                .copied()
                .unwrap_or(0),
        );
        let a = (density * u32::from(c.weight) + 255) >> 8;
        if a == 0 {
            continue;
        }
        let i = c.idx as usize * 3;
        if let Some(px) = rgb.get_mut(i..i + 3) {
            for (p, &cc) in px.iter_mut().zip(&c.rgb) {
                *p = ((u32::from(*p) * (256 - a) + u32::from(cc) * a) >> 8) as u8;
            }
        }
    }
}

/// One view's background; its cloud pixels indexed in the whole image (`width` wide).
fn view_part(
    cam: &Camera,
    width: usize,
    sky: &Sky,
    skyline: &Skyline,
    vignetting: f32,
) -> ViewPart {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let to_rig = cam.extrinsics.rotation().inverse();
    let max_angle = cam.max_angle_deg.to_radians();
    let px = 1.0 / cam.lens.focal().0.max(1e-6);
    let mut part = ViewPart {
        width: w,
        rgb: vec![0u8; w * h * 3],
        clouds: Vec::new(),
        rows: vec![(0, 0); h],
    };
    for y in 0..h {
        let mut first = None;
        let mut last = 0;
        for x in 0..w {
            let Some(d_cam) = cam.lens.unproject((x as f64, y as f64)) else {
                continue;
            };
            let angle = d_cam.z.clamp(-1.0, 1.0).acos();
            if angle > max_angle {
                continue;
            }
            first.get_or_insert(x);
            last = x + 1;
            let d = to_rig * d_cam;
            let vig = 1.0 - vignetting * ((angle / max_angle) as f32).powi(4);
            let (rgb, cloud) = pixel(&d, px, sky, skyline, vig);
            let i = y * w + x;
            part.rgb[3 * i..3 * i + 3].copy_from_slice(&to_u8(rgb));
            if let Some((tu, tv, weight, rgb)) = cloud {
                part.clouds.push(CloudPixel {
                    idx: (y * width + cam.offset_x as usize + x) as u32,
                    tu,
                    tv,
                    weight,
                    rgb,
                });
            }
        }
        if let Some(a) = first {
            part.rows[y] = (a as u32, last as u32);
        }
    }
    part
}

/// The static colour of direction `d` (rig frame) and, where clouds can show, its cloud pixel
/// (texture coordinates, weight, cloud colour).
#[allow(clippy::type_complexity)]
fn pixel(
    d: &Vector3<f64>,
    px: f64,
    sky: &Sky,
    skyline: &Skyline,
    vig: f32,
) -> (Rgb, Option<(u16, u16, u8, [u8; 3])>) {
    let el = d.z.clamp(-1.0, 1.0).asin();
    let az = d.y.atan2(d.x);
    let clear = sky.radiance(d);
    let (c, opacity) = skyline.composite(el, az, px, clear, sky);
    let rgb = [c[0] * vig, c[1] * vig, c[2] * vig];
    let weight = (1.0 - opacity) * sky.cloud_weight(d);
    if weight * 255.0 < 1.0 {
        return (rgb, None);
    }
    let k = TEX_SCALE / (d.z + CURVE);
    let centre = (TEX / 2) as f64;
    let fixed =
        |v: f64| ((v * f64::from(1u32 << TEX_FRAC)).round() as i64).rem_euclid(1 << 16) as u16;
    let cc = sky.cloud_colour(d);
    let cloud = to_u8([cc[0] * vig, cc[1] * vig, cc[2] * vig]);
    let w8 = (weight * 255.0).round().clamp(0.0, 255.0) as u8;
    (
        rgb,
        Some((fixed(centre + k * d.x), fixed(centre + k * d.y), w8, cloud)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::site::{site_seed, Site};
    use crate::seed::Split;

    #[test]
    fn black_outside_the_circle_and_both_views_alike() {
        let rig = Rig::mmaud_default();
        let site = Site::draw(0, site_seed(2, Split::Train, 0));
        let clouds = Clouds::draw(site.sky.cover, &mut crate::seed::rng(9));
        let bg = Background::new(&rig, &site.sky, &site.skyline, clouds, 0.25);
        let mut img = Vec::new();
        bg.paint(0.0, &mut img);
        assert_eq!(img.len(), 2560 * 960 * 3);
        let at = |x: usize, y: usize| &img[3 * (y * 2560 + x)..3 * (y * 2560 + x) + 3];
        // Corners are outside the 480 px image circle; the centre is sky.
        assert_eq!(at(0, 0), [0, 0, 0]);
        assert_eq!(at(1280 + 5, 950), [0, 0, 0]);
        assert!(at(640, 480).iter().any(|&v| v > 40), "{:?}", at(640, 480));
        // The default rig's views are the same lens looking the same way.
        assert_eq!(at(600, 300), at(1280 + 600, 300));
        assert!(bg.inside(0, 640, 480) && !bg.inside(0, 0, 0) && !bg.inside(5, 640, 480));
        // The circle's row spans: ~2 * 480 px wide in the middle row.
        let spans: Vec<_> = bg.lit_spans().collect();
        assert_eq!(spans.len(), 2 * 960);
        // Clouds drift: a later frame differs where clouds are.
        let mut later = Vec::new();
        bg.paint(60.0, &mut later);
        if site.sky.cover > 0.05 {
            assert_ne!(img, later);
        }
    }

    #[test]
    fn quantile_of_a_ramp() {
        let v: Vec<f32> = (0..1000).map(|i| i as f32 / 1000.0).collect();
        assert!((quantile(&v, 0.25) - 0.25).abs() < 0.01);
        assert!((quantile(&v, 0.9) - 0.9).abs() < 0.01);
    }
}
