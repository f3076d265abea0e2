//! The static scene around the rig and ray casting against it: a slightly uneven ground,
//! box buildings, low boxes (hedges, walls, parked cars), trees (a trunk and a porous crown
//! that rays pass through stochastically) and the rig's own structure. Moving objects
//! ([`DynObject`]) are cast against together with the scene.
//!
//! The sensors sit at the origin, so static objects are indexed by the azimuth they cover as
//! seen from the origin; a ray only tests the objects of its azimuth bin.

use mmuav_core::{Point, Vec3};
use rand::Rng;
use std::f64::consts::TAU;

/// An axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    pub min: Point,
    pub max: Point,
}

impl Aabb {
    pub fn centre(&self) -> Point {
        nalgebra::center(&self.min, &self.max)
    }
    pub fn half_diagonal(&self) -> f64 {
        (self.max - self.min).norm() / 2.0
    }
}

/// A solid shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    Box(Aabb),
    /// An axis-aligned ellipsoid with centre and semi-axes.
    Ellipsoid {
        c: Point,
        r: Vec3,
    },
}

impl Shape {
    /// A bounding sphere (centre, radius).
    pub fn bound(&self) -> (Point, f64) {
        match self {
            Shape::Box(b) => (b.centre(), b.half_diagonal()),
            Shape::Ellipsoid { c, r } => (*c, r.max()),
        }
    }

    /// Entry and exit distances of the ray `o + t d` (d unit), if it hits with exit > 0.
    pub fn intersect(&self, o: &Point, d: &Vec3) -> Option<(f64, f64)> {
        RawShape::from(self).intersect(&v3(o), &[d.x, d.y, d.z])
    }
}

/// A shape in plain arrays, for the ray-casting loops.
#[derive(Debug, Clone, Copy, PartialEq)]
enum RawShape {
    Box { min: V3, max: V3 },
    Ellipsoid { c: V3, r: V3 },
}

impl From<&Shape> for RawShape {
    fn from(s: &Shape) -> Self {
        match s {
            Shape::Box(b) => RawShape::Box {
                min: v3(&b.min),
                max: v3(&b.max),
            },
            Shape::Ellipsoid { c, r } => RawShape::Ellipsoid {
                c: v3(c),
                r: [r.x, r.y, r.z],
            },
        }
    }
}

impl RawShape {
    fn intersect(&self, o: &V3, d: &V3) -> Option<(f64, f64)> {
        match self {
            RawShape::Box { min, max } => ray_box(o, d, min, max),
            RawShape::Ellipsoid { c, r } => ray_ellipsoid(o, d, c, r),
        }
    }
}

/// Plain xyz triple for the hot ray-casting loops (nalgebra is slow without optimisation).
type V3 = [f64; 3];

fn v3(p: &Point) -> V3 {
    [p.x, p.y, p.z]
}

fn ray_box(o: &V3, d: &V3, min: &V3, max: &V3) -> Option<(f64, f64)> {
    let mut t0 = f64::NEG_INFINITY;
    let mut t1 = f64::INFINITY;
    for i in 0..3 {
        if d[i].abs() < 1e-12 {
            if o[i] < min[i] || o[i] > max[i] {
                return None;
            }
        } else {
            let inv = 1.0 / d[i];
            let a = (min[i] - o[i]) * inv;
            let c = (max[i] - o[i]) * inv;
            let (a, c) = if a < c { (a, c) } else { (c, a) };
            if a > t0 {
                t0 = a;
            }
            if c < t1 {
                t1 = c;
            }
            if t0 > t1 {
                return None;
            }
        }
    }
    (t1 > 0.0).then_some((t0.max(0.0), t1))
}

fn ray_ellipsoid(o: &V3, d: &V3, c: &V3, r: &V3) -> Option<(f64, f64)> {
    if r[0] <= 0.0 || r[1] <= 0.0 || r[2] <= 0.0 {
        return None;
    }
    let oc = [
        (o[0] - c[0]) / r[0],
        (o[1] - c[1]) / r[1],
        (o[2] - c[2]) / r[2],
    ];
    let dd = [d[0] / r[0], d[1] / r[1], d[2] / r[2]];
    let a = dd[0] * dd[0] + dd[1] * dd[1] + dd[2] * dd[2];
    let b = oc[0] * dd[0] + oc[1] * dd[1] + oc[2] * dd[2];
    let cc = oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - 1.0;
    let disc = b * b - a * cc;
    if disc < 0.0 || a <= 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let t0 = (-b - s) / a;
    let t1 = (-b + s) / a;
    (t1 > 0.0).then_some((t0.max(0.0), t1))
}

/// The ground: a base height, a gentle mound under the rig and a few gentle waves.
#[derive(Debug, Clone, PartialEq)]
pub struct Ground {
    pub base: f64,
    /// Extra height at the rig, fading with horizontal distance (e-folding 12 m).
    pub mound: f64,
    /// (kx, ky, phase, amplitude) of each wave.
    pub waves: Vec<(f64, f64, f64, f64)>,
    /// Heights sampled on a 1 m grid over ±GRID_HALF m (for fast ray casting).
    grid: Vec<f64>,
}

const GRID_HALF: i64 = 160;
const GRID_N: usize = (2 * GRID_HALF + 1) as usize;

impl Ground {
    /// A ground from its base height and waves.
    pub fn new(base: f64, mound: f64, waves: Vec<(f64, f64, f64, f64)>) -> Self {
        let mut g = Self {
            base,
            mound,
            waves,
            grid: Vec::new(),
        };
        let mut grid = Vec::with_capacity(GRID_N * GRID_N);
        for j in 0..GRID_N {
            for i in 0..GRID_N {
                let x = i as f64 - GRID_HALF as f64;
                let y = j as f64 - GRID_HALF as f64;
                grid.push(g.height(x, y));
            }
        }
        g.grid = grid;
        g
    }

    /// Height by bilinear interpolation of the grid (exact formula outside it).
    pub fn height_fast(&self, x: f64, y: f64) -> f64 {
        let fx = x + GRID_HALF as f64;
        let fy = y + GRID_HALF as f64;
        let lim = (GRID_N - 1) as f64;
        if !(fx >= 0.0 && fy >= 0.0 && fx < lim && fy < lim) || self.grid.len() != GRID_N * GRID_N {
            return self.height(x, y);
        }
        let (i, j) = (fx as usize, fy as usize);
        let (u, v) = (fx - i as f64, fy - j as f64);
        let k = j * GRID_N + i;
        let (a, b) = (self.grid[k], self.grid[k + 1]);
        let (c, d) = (self.grid[k + GRID_N], self.grid[k + GRID_N + 1]);
        (a * (1.0 - u) + b * u) * (1.0 - v) + (c * (1.0 - u) + d * u) * v
    }

    /// Ground height at (x, y).
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let r2 = (x * x + y * y) / 144.0;
        self.base
            + self.mound * (-r2).exp()
            + self
                .waves
                .iter()
                .map(|&(kx, ky, ph, a)| a * (kx * x + ky * y + ph).sin())
                .sum::<f64>()
    }

    /// Distance along the ray to the ground, if it goes down and meets it.
    pub fn intersect(&self, o: &Point, d: &Vec3) -> Option<f64> {
        self.intersect_raw(&v3(o), &[d.x, d.y, d.z])
    }

    fn intersect_raw(&self, o: &V3, d: &V3) -> Option<f64> {
        if d[2] > -1e-4 {
            return None;
        }
        let mut t = (self.base + self.mound - o[2]) / d[2];
        if t <= 0.0 {
            return None;
        }
        // Fixed-point iteration on the height; halved steps where it would not contract
        // (grazing rays).
        let mut last = f64::INFINITY;
        for _ in 0..5 {
            let (x, y) = (o[0] + d[0] * t, o[1] + d[1] * t);
            let tn = ((self.height_fast(x, y) - o[2]) / d[2]).clamp(0.5 * t, 2.0 * t);
            let step = tn - t;
            t += if step.abs() < last.abs() {
                step
            } else {
                0.5 * step
            };
            last = step;
        }
        (t > 0.0).then_some(t)
    }
}

/// What a ray hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HitKind {
    Ground,
    Building,
    Low,
    Tree,
    Rig,
    Uav,
    Bird,
    Walker,
    Car,
}

/// A static object of the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticObject {
    pub shape: Shape,
    pub kind: HitKind,
    /// Probability that a ray passes through (vegetation); 0 for solids.
    pub porosity: f64,
}

/// A moving object at one instant (the UAV, a bird, a walker, a car).
#[derive(Debug, Clone, PartialEq)]
pub struct DynObject {
    pub shape: Shape,
    pub kind: HitKind,
    /// Probability that a ray hitting it gives a return (dark surfaces absorb).
    pub reflect_prob: f64,
    raw: RawShape,
    bound: (V3, f64),
}

impl DynObject {
    pub fn new(shape: Shape, kind: HitKind, reflect_prob: f64) -> Self {
        let (c, r) = shape.bound();
        Self {
            raw: RawShape::from(&shape),
            shape,
            kind,
            reflect_prob,
            bound: (v3(&c), r),
        }
    }

    /// Quick test: can the ray from `o` along `d` pass within the bounding sphere?
    fn may_hit(&self, o: &V3, d: &V3) -> bool {
        let (c, r) = self.bound;
        let oc = [c[0] - o[0], c[1] - o[1], c[2] - o[2]];
        let tc = oc[0] * d[0] + oc[1] * d[1] + oc[2] * d[2];
        if tc < -r {
            return false;
        }
        oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - tc * tc <= r * r
    }

    /// Entry distance of the ray from `o` along unit `d`, if it hits.
    pub fn entry(&self, o: &Point, d: &Vec3) -> Option<f64> {
        let (o, d) = (v3(o), [d.x, d.y, d.z]);
        if !self.may_hit(&o, &d) {
            return None;
        }
        self.raw.intersect(&o, &d).map(|(t0, _)| t0)
    }
}

/// One return of a ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub t: f64,
    pub kind: HitKind,
    /// Incidence: |cos| of the angle between the ray and the surface normal where known
    /// (ground only); 1 otherwise.
    pub grazing_sin: f64,
}

const BINS: usize = 720;

/// The static world.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub ground: Ground,
    pub objects: Vec<StaticObject>,
    raw: Vec<RawShape>,
    bins: Vec<Vec<u32>>,
}

fn az_bin(az: f64) -> usize {
    let u = (az.rem_euclid(TAU)) / TAU;
    ((u * BINS as f64) as usize).min(BINS - 1)
}

impl Scene {
    /// A scene from its parts (indexes the objects by azimuth).
    pub fn new(ground: Ground, objects: Vec<StaticObject>) -> Self {
        let mut bins = vec![Vec::new(); BINS];
        for (i, obj) in objects.iter().enumerate() {
            let (c, r) = obj.shape.bound();
            let h = c.x.hypot(c.y);
            let idx = i as u32;
            if h <= r + 0.5 {
                for b in bins.iter_mut() {
                    b.push(idx);
                }
                continue;
            }
            let half = (r / h).min(1.0).asin() + 1.0f64.to_radians();
            let az = c.y.atan2(c.x);
            let n = ((2.0 * half) / TAU * BINS as f64).ceil() as usize + 2;
            let first = az_bin(az - half);
            for k in 0..n.min(BINS) {
                bins[(first + k) % BINS].push(idx);
            }
        }
        Self {
            ground,
            raw: objects.iter().map(|o| RawShape::from(&o.shape)).collect(),
            objects,
            bins,
        }
    }

    /// Casts a ray from `o` (near the origin) along unit `d` against the scene and `dynamic`,
    /// up to `max_t`. Porous crowns let it pass with their porosity (it then goes on), dark
    /// moving objects absorb it with 1 − reflect_prob (no return).
    pub fn cast<R: Rng>(
        &self,
        o: &Point,
        d: &Vec3,
        max_t: f64,
        dynamic: &[DynObject],
        rng: &mut R,
    ) -> Option<Hit> {
        self.cast_az(o, d, d.y.atan2(d.x), max_t, dynamic, rng)
    }

    /// [`Scene::cast`] with the ray's azimuth already known (radians).
    pub fn cast_az<R: Rng>(
        &self,
        o: &Point,
        d: &Vec3,
        az: f64,
        max_t: f64,
        dynamic: &[DynObject],
        rng: &mut R,
    ) -> Option<Hit> {
        let (o, d) = (&v3(o), &[d.x, d.y, d.z]);
        let mut best: Option<Hit> = self.ground.intersect_raw(o, d).and_then(|t| {
            (t <= max_t).then_some(Hit {
                t,
                kind: HitKind::Ground,
                grazing_sin: -d[2],
            })
        });
        let mut limit = best.map_or(max_t, |h| h.t);
        // Porous objects are resolved after the solids, nearest first.
        let mut porous: [(f64, f64, f64); 8] = [(0.0, 0.0, 0.0); 8];
        let mut np = 0usize;
        for &i in &self.bins[az_bin(az)] {
            let (Some(obj), Some(raw)) = (self.objects.get(i as usize), self.raw.get(i as usize))
            else {
                debug_assert!(false, "bin entry {i} of {} objects", self.objects.len());
                continue;
            };
            if let Some((t0, t1)) = raw.intersect(o, d) {
                if t0 >= limit {
                    continue;
                }
                if obj.porosity > 0.0 {
                    if np < porous.len() {
                        porous[np] = (t0, t1, obj.porosity);
                        np += 1;
                    }
                } else {
                    limit = t0;
                    best = Some(Hit {
                        t: t0,
                        kind: obj.kind,
                        grazing_sin: 1.0,
                    });
                }
            }
        }
        let mut dyn_best: Option<(f64, &DynObject)> = None;
        for obj in dynamic {
            if !obj.may_hit(o, d) {
                continue;
            }
            if let Some((t0, _)) = obj.raw.intersect(o, d) {
                if t0 < limit && dyn_best.is_none_or(|(t, _)| t0 < t) {
                    dyn_best = Some((t0, obj));
                }
            }
        }
        let porous = &mut porous[..np];
        porous.sort_by(|a, b| a.0.total_cmp(&b.0));
        for &(t0, t1, p) in porous.iter() {
            if t0 >= limit || dyn_best.is_some_and(|(t, _)| t <= t0) {
                break;
            }
            if rng.random::<f64>() < p {
                continue;
            }
            // A noisy blob: the return comes from somewhere inside the crown.
            let u: f64 = rng.random::<f64>().max(1e-12);
            let depth = (-0.7 * u.ln()).min(t1 - t0);
            let t = t0 + depth;
            if dyn_best.is_some_and(|(td, _)| td <= t) {
                break;
            }
            return Some(Hit {
                t,
                kind: HitKind::Tree,
                grazing_sin: 1.0,
            });
        }
        if let Some((t, obj)) = dyn_best {
            if rng.random::<f64>() < obj.reflect_prob {
                return Some(Hit {
                    t,
                    kind: obj.kind,
                    grazing_sin: 1.0,
                });
            }
            return None;
        }
        best
    }

    /// A random scene around the rig with the real sample's profile (see the crate docs).
    pub fn generate<R: Rng>(rng: &mut R) -> Self {
        Self::generate_dense(1.0, rng)
    }

    /// [`Scene::generate`] with `density` times as many buildings, low objects and trees
    /// (rounded; the draws of the first ones are those of the default scene).
    pub fn generate_dense<R: Rng>(density: f64, rng: &mut R) -> Self {
        let ground = random_ground(rng);
        let mut objects = Vec::new();
        let place = Placer {
            ground: &ground,
            max_el: 48f64.to_radians().tan(),
            density: if density.is_finite() {
                density.clamp(0.0, 5.0)
            } else {
                1.0
            },
        };
        objects.push(place.rig_structure(rng));
        place.buildings(&mut objects, rng);
        place.low_objects(&mut objects, rng);
        place.trees(&mut objects, rng);
        Scene::new(ground, objects)
    }
}

/// A random ground: base height, mound and three gentle waves.
fn random_ground<R: Rng>(rng: &mut R) -> Ground {
    let base = rng.random_range(-1.25..-1.1);
    let mound = rng.random_range(0.25..0.4);
    let waves = (0..3)
        .map(|_| {
            let wl = rng.random_range(12.0..50.0);
            let dir = rng.random_range(0.0..TAU);
            let k = TAU / wl;
            (
                k * dir.cos(),
                k * dir.sin(),
                rng.random_range(0.0..TAU),
                rng.random_range(0.05..0.15),
            )
        })
        .collect();
    Ground::new(base, mound, waves)
}

/// Places the static objects of a random scene on its ground.
struct Placer<'g> {
    ground: &'g Ground,
    /// Tangent of the highest elevation an object reaches as seen from the rig.
    max_el: f64,
    /// Scale of the object counts.
    density: f64,
}

impl Placer<'_> {
    /// `n` objects scaled by the density.
    fn scaled(&self, n: usize) -> usize {
        (n as f64 * self.density).round() as usize
    }

    /// The rig's own structure: a post a couple of metres away.
    fn rig_structure<R: Rng>(&self, rng: &mut R) -> StaticObject {
        let az = rng.random_range(0.0..TAU);
        let h = rng.random_range(1.6..2.2);
        let (cx, cy) = (h * az.cos(), h * az.sin());
        let w = rng.random_range(0.08..0.18);
        let g = self.ground.height(cx, cy);
        StaticObject {
            shape: Shape::Box(Aabb {
                min: Point::new(cx - w, cy - w, g),
                max: Point::new(cx + w, cy + w, rng.random_range(-0.35..-0.05)),
            }),
            kind: HitKind::Rig,
            porosity: 0.0,
        }
    }

    /// A solid box of footprint `sx` × `sy` centred `h` metres away at azimuth `az`, from
    /// below the ground up to `height` above the ground's base (lower where it would rise
    /// past the highest elevation).
    fn block(
        &self,
        (h, az): (f64, f64),
        (sx, sy): (f64, f64),
        height: f64,
        kind: HitKind,
    ) -> StaticObject {
        let (cx, cy) = (h * az.cos(), h * az.sin());
        let near = (h - 0.5 * sx.hypot(sy)).max(1.0);
        let g = self.ground.height(cx, cy) - 0.3;
        let top = (self.ground.base + height).min(near * self.max_el);
        StaticObject {
            shape: Shape::Box(Aabb {
                min: Point::new(cx - sx / 2.0, cy - sy / 2.0, g),
                max: Point::new(cx + sx / 2.0, cy + sy / 2.0, top),
            }),
            kind,
            porosity: 0.0,
        }
    }

    /// Buildings: a few boxes 25-65 m away, mostly low, the first one tall.
    fn buildings<R: Rng>(&self, objects: &mut Vec<StaticObject>, rng: &mut R) {
        let n_build = self.scaled(rng.random_range(4..=5));
        for k in 0..n_build {
            let h = rng.random_range(25.0..65.0);
            let az = rng.random_range(0.0..TAU);
            let sx = rng.random_range(5.0..13.0);
            let sy = rng.random_range(5.0..13.0);
            let height = if k == 0 {
                rng.random_range(16.0..30.0)
            } else {
                rng.random_range(3.0..12.0)
            };
            objects.push(self.block((h, az), (sx, sy), height, HitKind::Building));
        }
    }

    /// Low objects: hedges, walls, parked cars, 9.5-31.5 m away.
    fn low_objects<R: Rng>(&self, objects: &mut Vec<StaticObject>, rng: &mut R) {
        let n_low = self.scaled(rng.random_range(10..=12));
        for _ in 0..n_low {
            let h = 9.5 + 22.0 * rng.random::<f64>().powf(1.5);
            let az = rng.random_range(0.0..TAU);
            let long = rng.random_range(1.0..5.0);
            let short = rng.random_range(0.4..2.0);
            let (sx, sy) = if rng.random_bool(0.5) {
                (long, short)
            } else {
                (short, long)
            };
            let height = rng.random_range(0.6..2.2);
            objects.push(self.block((h, az), (sx, sy), height, HitKind::Low));
        }
    }

    /// Trees, 11-50 m away: a solid trunk and a porous ellipsoid crown on it.
    fn trees<R: Rng>(&self, objects: &mut Vec<StaticObject>, rng: &mut R) {
        let n_tree = self.scaled(rng.random_range(13..=16));
        for _ in 0..n_tree {
            let h: f64 = 11.0 + 39.0 * rng.random::<f64>().powf(1.2);
            let az = rng.random_range(0.0..TAU);
            let (cx, cy) = (h * az.cos(), h * az.sin());
            let g = self.ground.height(cx, cy);
            let rh: f64 = rng.random_range(1.2..3.0);
            let rv: f64 = rng.random_range(1.2..2.8);
            let near = (h - rh).max(1.0);
            let mut cz = g + if rng.random_bool(0.3) {
                rng.random_range(6.0..11.0)
            } else {
                rng.random_range(2.5..6.0)
            };
            cz = cz.min(near * self.max_el - rv);
            let tr = rng.random_range(0.12..0.3);
            objects.push(StaticObject {
                shape: Shape::Box(Aabb {
                    min: Point::new(cx - tr, cy - tr, g - 0.3),
                    max: Point::new(cx + tr, cy + tr, cz),
                }),
                kind: HitKind::Tree,
                porosity: 0.0,
            });
            objects.push(StaticObject {
                shape: Shape::Ellipsoid {
                    c: Point::new(cx, cy, cz),
                    r: Vec3::new(rh, rh, rv),
                },
                kind: HitKind::Tree,
                porosity: rng.random_range(0.2..0.5),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_and_ellipsoid_intersections() {
        let o = Point::origin();
        let d = Vec3::x();
        let b = Shape::Box(Aabb {
            min: Point::new(2.0, -1.0, -1.0),
            max: Point::new(3.0, 1.0, 1.0),
        });
        let (t0, t1) = b.intersect(&o, &d).unwrap();
        assert!((t0 - 2.0).abs() < 1e-12 && (t1 - 3.0).abs() < 1e-12);
        assert!(b.intersect(&o, &-d).is_none());
        let e = Shape::Ellipsoid {
            c: Point::new(10.0, 0.0, 0.0),
            r: Vec3::new(1.0, 2.0, 2.0),
        };
        let (t0, t1) = e.intersect(&o, &d).unwrap();
        assert!((t0 - 9.0).abs() < 1e-9 && (t1 - 11.0).abs() < 1e-9);
        assert!(e.intersect(&o, &Vec3::y()).is_none());
    }

    #[test]
    fn ground_is_hit_below_and_not_above() {
        let g = Ground::new(-1.2, 0.2, vec![(0.3, 0.1, 0.0, 0.1)]);
        let d = Vec3::new(1.0, 0.0, -0.1).normalize();
        let t = g.intersect(&Point::origin(), &d).unwrap();
        let p = Point::origin() + d * t;
        assert!((p.z - g.height(p.x, p.y)).abs() < 0.02, "{p:?}");
        assert!(g.intersect(&Point::origin(), &Vec3::z()).is_none());
    }
}
