//! Drawing a model into one view: its footprint in the view (the bounding sphere through the
//! lens), a ray per sub-pixel sample (more samples the smaller it is, so a far UAV fades to a
//! few grey pixels instead of flickering) traced against its parts in the body frame, shaded
//! by the sky's light, then smeared along its image-plane motion over the exposure and
//! composited over the frame, never outside the image circle.

use mmuav_camera::Camera;
use nalgebra::{Rotation3, Vector3};

use super::background::Background;
use super::colour::{mul, scale, Rgb};
use super::model::{Model, Part};
use super::pose::Pose;
use super::sky::Sky;

type V3 = Vector3<f64>;

/// An object to draw: model and pose at mid-exposure, and how far it moves during the
/// exposure (rig frame, metres), for the motion blur.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    pub model: Model,
    pub pose: Pose,
    pub travel: V3,
}

/// Premultiplied colour and coverage of a small window of the view.
struct Layer {
    x0: usize,
    y0: usize,
    w: usize,
    h: usize,
    px: Vec<[f32; 4]>,
}

/// Where an object lands in a view: the pixel window that can hold it (view-local,
/// `x0..x1`, `y0..y1`) and its image-plane travel over the exposure.
struct Footprint {
    x: (usize, usize),
    y: (usize, usize),
    blur: (f64, f64),
    /// Largest distance from the centre pixel to the rim of the sphere, pixels.
    half: f64,
}

fn footprint(cam: &Camera, obj: &Object) -> Option<Footprint> {
    let p = cam.extrinsics.to_camera(&obj.pose.position);
    let dist = p.norm();
    let r = obj.model.radius;
    if !(dist.is_finite() && dist > r * 1.05) {
        return None;
    }
    let c = cam.lens.project(&p)?;
    let helper = if p.x.abs() < 0.9 * dist {
        V3::x()
    } else {
        V3::y()
    };
    let a = p.cross(&helper).normalize();
    let b = p.normalize().cross(&a);
    let spread = r * dist / (dist * dist - r * r).sqrt();
    let (mut lo, mut hi) = (c, c);
    for k in 0..12 {
        let phi = f64::from(k) * std::f64::consts::TAU / 12.0;
        let q = cam
            .lens
            .project(&(p + (a * phi.cos() + b * phi.sin()) * spread * 1.08))?;
        lo = (lo.0.min(q.0), lo.1.min(q.1));
        hi = (hi.0.max(q.0), hi.1.max(q.1));
    }
    let half = (hi.0 - c.0).max(c.0 - lo.0).max(hi.1 - c.1).max(c.1 - lo.1);
    let to_cam = |q: V3| {
        cam.lens
            .project(&cam.extrinsics.to_camera(&(obj.pose.position + q)))
    };
    let blur = match (to_cam(-obj.travel * 0.5), to_cam(obj.travel * 0.5)) {
        (Some(s), Some(e)) if (e.0 - s.0).hypot(e.1 - s.1) < 4.0 * half + 200.0 => {
            (e.0 - s.0, e.1 - s.1)
        }
        _ => (0.0, 0.0),
    };
    let (bx, by) = (0.5 * blur.0.abs() + 1.5, 0.5 * blur.1.abs() + 1.5);
    let clip = |lo: f64, hi: f64, n: u32| -> Option<(usize, usize)> {
        let a = lo.floor().max(0.0);
        let b = (hi.ceil() + 1.0).min(f64::from(n));
        (b > a).then_some((a as usize, b as usize))
    };
    Some(Footprint {
        x: clip(lo.0 - bx, hi.0 + bx, cam.width)?,
        y: clip(lo.1 - by, hi.1 + by, cam.height)?,
        blur,
        half,
    })
}

/// Samples per pixel side for a footprint of this half-size (pixels).
fn samples_per_side(half: f64) -> usize {
    match half {
        h if h < 3.0 => 5,
        h if h < 6.0 => 4,
        h if h < 10.0 => 3,
        h if h < 40.0 => 2,
        _ => 1,
    }
}

/// Most translucent parts one ray composites (rotor discs rarely overlap).
const MAX_GLASS: usize = 4;

/// The first opaque part (of the candidates `cand`) along a body-frame ray (`d` unit) and
/// the translucent ones before it, composited front to back: premultiplied colour and coverage.
fn trace(
    model: &Model,
    cand: &[usize],
    o: &V3,
    d: &V3,
    shade: &impl Fn(&Part, &V3) -> Rgb,
) -> [f32; 4] {
    let b = o.dot(d);
    let c = o.norm_squared() - model.radius * model.radius;
    if c > 0.0 && (b > 0.0 || b * b < c) {
        return [0.0; 4];
    }
    let mut opaque: Option<(f64, usize, V3)> = None;
    let mut glass = [(f64::INFINITY, 0usize, V3::zeros()); MAX_GLASS];
    let mut n_glass = 0;
    for &i in cand {
        let Some(part) = model.parts.get(i) else {
            continue;
        };
        let Some((t, n)) = part.hit(o, d) else {
            continue;
        };
        if part.alpha >= 1.0 {
            if opaque.is_none_or(|(b, _, _)| t < b) {
                opaque = Some((t, i, n));
            }
        } else if n_glass < MAX_GLASS {
            glass[n_glass] = (t, i, n);
            n_glass += 1;
        }
    }
    let limit = opaque.map_or(f64::INFINITY, |o| o.0);
    let glass = &mut glass[..n_glass];
    glass.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out = [0.0f32; 4];
    let mut add = |i: usize, n: &V3, alpha: f32| {
        let part = &model.parts[i];
        let a = alpha * (1.0 - out[3]);
        let c = shade(part, n);
        for k in 0..3 {
            out[k] += a * c[k];
        }
        out[3] += a;
    };
    for g in glass.iter().filter(|g| g.0 < limit) {
        add(g.1, &g.2, model.parts[g.1].alpha);
    }
    if let Some((_, i, n)) = opaque {
        add(i, &n, 1.0);
    }
    out
}

/// Tile side for culling the parts, pixels.
const TILE: usize = 8;

/// What tracing rays at one object through one view needs.
struct Tracer<'a> {
    cam: &'a Camera,
    model: &'a Model,
    sky: &'a Sky,
    /// Camera axes to rig axes, rig to body, body to rig.
    to_rig: Rotation3<f64>,
    to_body: Rotation3<f64>,
    to_world: Rotation3<f64>,
    /// The camera's centre in the body frame.
    origin: V3,
    max_angle: f64,
    exposure: f32,
    ss: usize,
}

impl Tracer<'_> {
    /// Premultiplied colour and coverage of view pixel `(x, y)`, tracing the parts `cand`.
    fn pixel(&self, x: f64, y: f64, cand: &[usize]) -> [f32; 4] {
        let shade = |part: &Part, n: &V3| -> Rgb {
            scale(
                mul(part.albedo, self.sky.light_on(&(self.to_world * n))),
                self.exposure,
            )
        };
        let ss = self.ss;
        let step = 1.0 / ss as f64;
        let weight = (step * step) as f32;
        let mut cell = [0.0f32; 4];
        for i in 0..ss * ss {
            let u = x - 0.5 + step * ((i % ss) as f64 + 0.5);
            let v = y - 0.5 + step * ((i / ss) as f64 + 0.5);
            let Some(d_cam) = self.cam.lens.unproject((u, v)) else {
                continue;
            };
            if d_cam.z.clamp(-1.0, 1.0).acos() > self.max_angle {
                continue;
            }
            let d = self.to_body * (self.to_rig * d_cam);
            let s = trace(self.model, cand, &self.origin, &d, &shade);
            for c in 0..4 {
                cell[c] += s[c] * weight;
            }
        }
        cell
    }
}

/// Each part's bounding circle in the view (centre and radius, pixels); `None` where the
/// lens cannot place it (then it is always traced).
fn part_circles(cam: &Camera, obj: &Object) -> Vec<Option<(f64, f64, f64)>> {
    obj.model
        .parts
        .iter()
        .map(|part| {
            let world = obj.pose.position + obj.pose.rotation * part.centre;
            let p = cam.extrinsics.to_camera(&world);
            let dist = p.norm();
            if dist <= part.bound * 1.05 {
                return None;
            }
            let (u, v) = cam.lens.project(&p)?;
            let ppr = cam.lens.pixels_per_radian(&p)?;
            Some((u, v, (part.bound / dist).asin() * ppr * 1.6 + 1.5))
        })
        .collect()
}

/// Renders the object's footprint in one view, tile by tile, each tile tracing only the
/// parts whose bounding circles reach it.
fn rasterise(cam: &Camera, obj: &Object, sky: &Sky, fp: &Footprint) -> Layer {
    let (w, h) = (fp.x.1 - fp.x.0, fp.y.1 - fp.y.0);
    let mut layer = Layer {
        x0: fp.x.0,
        y0: fp.y.0,
        w,
        h,
        px: vec![[0.0; 4]; w * h],
    };
    let origin = V3::from(cam.extrinsics.position_m);
    let to_body = obj.pose.rotation.inverse();
    let mut ss = samples_per_side(fp.half);
    if w * h * ss * ss > 4_000_000 {
        ss = 1;
    }
    let tracer = Tracer {
        cam,
        model: &obj.model,
        sky,
        to_rig: cam.extrinsics.rotation().inverse(),
        to_body,
        to_world: obj.pose.rotation,
        origin: to_body * (origin - obj.pose.position.coords),
        max_angle: cam.max_angle_deg.to_radians(),
        exposure: sky.backlight(&(obj.pose.position.coords - origin)),
        ss,
    };
    let circles = part_circles(cam, obj);
    let mut cand = Vec::with_capacity(circles.len());
    for ty in (0..h).step_by(TILE) {
        for tx in (0..w).step_by(TILE) {
            let (x0, y0) = ((fp.x.0 + tx) as f64 - 0.5, (fp.y.0 + ty) as f64 - 0.5);
            let (x1, y1) = (x0 + TILE as f64, y0 + TILE as f64);
            cand.clear();
            cand.extend(circles.iter().enumerate().filter_map(|(i, c)| {
                let reaches = c.is_none_or(|(u, v, r)| {
                    let (dx, dy) = (u.clamp(x0, x1) - u, v.clamp(y0, y1) - v);
                    dx * dx + dy * dy <= r * r
                });
                reaches.then_some(i)
            }));
            if cand.is_empty() {
                continue;
            }
            for y in ty..(ty + TILE).min(h) {
                for x in tx..(tx + TILE).min(w) {
                    let px = ((fp.x.0 + x) as f64, (fp.y.0 + y) as f64);
                    layer.px[y * w + x] = tracer.pixel(px.0, px.1, &cand);
                }
            }
        }
    }
    layer
}

impl Layer {
    fn at(&self, x: f64, y: f64) -> [f32; 4] {
        let (fx, fy) = (x.floor(), y.floor());
        let (tx, ty) = ((x - fx) as f32, (y - fy) as f32);
        let get = |i: f64, j: f64| -> [f32; 4] {
            if i < 0.0 || j < 0.0 || i >= self.w as f64 || j >= self.h as f64 {
                return [0.0; 4];
            }
            self.px[j as usize * self.w + i as usize]
        };
        let (a, b, c, d) = (
            get(fx, fy),
            get(fx + 1.0, fy),
            get(fx, fy + 1.0),
            get(fx + 1.0, fy + 1.0),
        );
        let mut out = [0.0; 4];
        for k in 0..4 {
            let top = a[k] + (b[k] - a[k]) * tx;
            let bottom = c[k] + (d[k] - c[k]) * tx;
            out[k] = top + (bottom - top) * ty;
        }
        out
    }

    /// The layer averaged along `blur` (pixels), centred: a box filter of the exposure.
    fn smeared(self, blur: (f64, f64)) -> Layer {
        let len = blur.0.hypot(blur.1);
        if len < 0.5 {
            return self;
        }
        let n = ((len * 1.5).ceil() as usize + 1).min(64);
        let mut px = vec![[0.0f32; 4]; self.px.len()];
        for (k, cell) in px.iter_mut().enumerate() {
            let (x, y) = ((k % self.w) as f64, (k / self.w) as f64);
            for i in 0..n {
                let f = i as f64 / (n - 1) as f64 - 0.5;
                let s = self.at(x - blur.0 * f, y - blur.1 * f);
                for c in 0..4 {
                    cell[c] += s[c] / n as f32;
                }
            }
        }
        Layer { px, ..self }
    }
}

/// Draws `obj` into the whole image `img` (RGB, `width` wide) in view `view` of camera `cam`,
/// inside its image circle only; `false` where the view does not see it.
pub fn draw(
    img: &mut [u8],
    width: usize,
    bg: &Background,
    view: usize,
    cam: &Camera,
    obj: &Object,
    sky: &Sky,
) -> bool {
    let Some(fp) = footprint(cam, obj) else {
        return false;
    };
    let layer = rasterise(cam, obj, sky, &fp).smeared(fp.blur);
    let mut any = false;
    for (k, s) in layer.px.iter().enumerate() {
        let a = s[3].clamp(0.0, 1.0);
        if a <= 0.0 {
            continue;
        }
        let (x, y) = (layer.x0 + k % layer.w, layer.y0 + k / layer.w);
        if !bg.inside(view, x, y) {
            continue;
        }
        let i = 3 * (y * width + cam.offset_x as usize + x);
        if let Some(px) = img.get_mut(i..i + 3) {
            for c in 0..3 {
                let v = f32::from(px[c]) * (1.0 - a) + s[c] * 255.0;
                px[c] = v.round().clamp(0.0, 255.0) as u8;
            }
            any = true;
        }
    }
    any
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smearing_keeps_the_coverage() {
        let mut px = vec![[0.0f32; 4]; 21 * 5];
        px[2 * 21 + 10] = [1.0; 4];
        let layer = Layer {
            x0: 0,
            y0: 0,
            w: 21,
            h: 5,
            px,
        };
        let total = |l: &Layer| l.px.iter().map(|p| p[3]).sum::<f32>();
        let s = layer.smeared((8.0, 0.0));
        assert!((total(&s) - 1.0).abs() < 1e-3, "{}", total(&s));
        // Spread along x over ~8 px, not along y.
        let row: Vec<f32> = (0..21).map(|x| s.px[2 * 21 + x][3]).collect();
        assert!(row[6] > 0.0 && row[14] > 0.0 && row[3] == 0.0, "{row:?}");
        assert_eq!(s.px[10][3], 0.0);
    }
}
