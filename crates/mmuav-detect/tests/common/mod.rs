//! Synthetic scenes for the detection tests: Livox-like partial, random coverage of fixed
//! structure each frame, plus labelled movers.
#![allow(dead_code)]

use mmuav_core::{Point, Stamped, Timestamp, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

pub const GROUND_Z: f64 = -1.5;
pub const T0: i64 = 1_706_255_621_600_227;
pub const DT: i64 = 100_000;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Src {
    Ground,
    Wall,
    Tree,
    MovingUav,
    HoverUav,
    Walker,
    Car,
    Bird,
}

impl Src {
    pub fn is_static(self) -> bool {
        matches!(self, Src::Ground | Src::Wall | Src::Tree)
    }
}

pub struct Scene {
    pub frames: Vec<Stamped<Vec<Point>>>,
    pub labels: Vec<Vec<Src>>,
    /// True centre of the moving UAV per frame.
    pub moving_uav: Vec<Point>,
    /// True centre of the hovering UAV per frame.
    pub hover_uav: Vec<Point>,
}

pub struct SceneSpec {
    pub n_frames: usize,
    /// The hovering UAV holds still for frames `0..hover_until`, then flies off.
    pub hover_until: usize,
    /// Where it hovers.
    pub hover_base: Point,
    /// From this frame on it hovers this far from `hover_base` instead (a second hover spot).
    pub hover_shift: Option<(usize, Vec3)>,
    pub seed: u64,
}

impl Default for SceneSpec {
    fn default() -> Self {
        Self {
            n_frames: 80,
            hover_until: 50,
            hover_base: HOVER_BASE,
            hover_shift: None,
            seed: 1,
        }
    }
}

pub fn moving_uav_at(k: usize) -> Point {
    let t = k as f64 * 0.1;
    Point::new(
        6.0 + 4.0 * (0.4 * t).cos(),
        -5.0 + 4.0 * (0.4 * t).sin(),
        3.0 + 0.2 * t,
    )
}

/// Where the hovering UAV of the default scene hovers (no ground returns under it).
pub const HOVER_BASE: Point = Point::new(-4.0, -7.0, 2.5);

pub fn hover_at(k: usize, hover_until: usize, base: Point) -> Point {
    if k < hover_until {
        base
    } else {
        base + Vec3::new(0.0, -1.5, 0.3) * ((k - hover_until) as f64 * 0.1)
    }
}

/// One frame being built: its points and the source of each.
#[derive(Default)]
struct FrameBuf {
    pts: Vec<Point>,
    lab: Vec<Src>,
}

impl FrameBuf {
    fn push(&mut self, p: Point, s: Src) {
        self.pts.push(p);
        self.lab.push(s);
    }
}

/// `n` points of source `s` uniform in a box of half-sides `r`, `r`, `r / 2` around `c`.
fn blob(rng: &mut ChaCha8Rng, (c, r, n): (Point, f64, usize), s: Src, out: &mut FrameBuf) {
    for _ in 0..n {
        let d = Vec3::new(
            rng.random_range(-r..r),
            rng.random_range(-r..r),
            rng.random_range(-r * 0.5..r * 0.5),
        );
        out.push(c + d, s);
    }
}

/// Ground: annulus 8..45 m (the Mid-360 sees no ground near the rig), random each frame.
fn ground(rng: &mut ChaCha8Rng, noise: &Normal<f64>, out: &mut FrameBuf) {
    for _ in 0..1500 {
        let r = rng.random_range(8.0f64..45.0);
        let a = rng.random_range(0.0..std::f64::consts::TAU);
        let p = Point::new(r * a.cos(), r * a.sin(), GROUND_Z + noise.sample(rng));
        out.push(p, Src::Ground);
    }
}

/// Wall x = 18, |y| < 10, ground to 4 m; only ~a third of it covered per frame.
fn wall(rng: &mut ChaCha8Rng, noise: &Normal<f64>, out: &mut FrameBuf) {
    let y0 = rng.random_range(-10.0..4.0);
    for _ in 0..300 {
        let p = Point::new(
            18.0 + noise.sample(rng),
            rng.random_range(y0..y0 + 6.0),
            rng.random_range(GROUND_Z..4.0),
        );
        out.push(p, Src::Wall);
    }
}

/// Tree at (-10, 9): trunk and a crown blob, sparse.
fn tree(rng: &mut ChaCha8Rng, out: &mut FrameBuf) {
    for _ in 0..25 {
        let p = Point::new(
            -10.0 + rng.random_range(-0.2..0.2),
            9.0 + rng.random_range(-0.2..0.2),
            rng.random_range(GROUND_Z..2.0),
        );
        out.push(p, Src::Tree);
    }
    for _ in 0..120 {
        let d = Vec3::new(
            rng.random_range(-2.0..2.0),
            rng.random_range(-2.0..2.0),
            rng.random_range(-1.5..1.5),
        );
        if d.norm() < 2.0 {
            out.push(Point::new(-10.0, 9.0, 3.5) + d, Src::Tree);
        }
    }
}

/// Two walkers at 1.3 m/s, at frame `k`.
fn walkers(rng: &mut ChaCha8Rng, k: usize, out: &mut FrameBuf) {
    for (w, (x0, y0, vx, vy)) in [(12.0, -12.0, -1.3, 0.0), (-12.0, -3.0, 0.0, 1.3)]
        .iter()
        .enumerate()
    {
        let t = k as f64 * 0.1;
        let c = Point::new(x0 + vx * t, y0 + vy * t + w as f64 * 0.0, GROUND_Z);
        for _ in 0..40 {
            let p = c + Vec3::new(
                rng.random_range(-0.25..0.25),
                rng.random_range(-0.25..0.25),
                rng.random_range(0.0..1.75),
            );
            out.push(p, Src::Walker);
        }
    }
}

/// A car at 6 m/s along y = 25, at frame `k`.
fn car(rng: &mut ChaCha8Rng, k: usize, out: &mut FrameBuf) {
    let cx = -30.0 + 6.0 * k as f64 * 0.1;
    for _ in 0..150 {
        let p = Point::new(
            cx + rng.random_range(-2.25..2.25),
            25.0 + rng.random_range(-0.9..0.9),
            GROUND_Z + rng.random_range(0.2..1.5),
        );
        out.push(p, Src::Car);
    }
}

/// A bird at ~9 m/s, erratic: moves `bird` on by one frame.
fn bird(rng: &mut ChaCha8Rng, bird: &mut Point, out: &mut FrameBuf) {
    *bird += Vec3::new(
        rng.random_range(0.5..1.2),
        rng.random_range(-0.5..0.5),
        rng.random_range(-0.2..0.2),
    );
    for _ in 0..3 {
        let p = *bird
            + Vec3::new(
                rng.random_range(-0.1..0.1),
                rng.random_range(-0.1..0.1),
                rng.random_range(-0.05..0.05),
            );
        out.push(p, Src::Bird);
    }
}

pub fn scene(spec: &SceneSpec) -> Scene {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let noise = Normal::new(0.0, 0.02).unwrap_or_else(|_| unreachable!());
    let mut frames = Vec::new();
    let mut labels = Vec::new();
    let mut moving = Vec::new();
    let mut hover = Vec::new();
    let mut bird_at = Point::new(-15.0, 12.0, 9.0);
    for k in 0..spec.n_frames {
        let mut f = FrameBuf::default();
        ground(&mut rng, &noise, &mut f);
        wall(&mut rng, &noise, &mut f);
        tree(&mut rng, &mut f);
        // Moving UAV (~12 points a frame).
        let m = moving_uav_at(k);
        moving.push(m);
        blob(&mut rng, (m, 0.25, 12), Src::MovingUav, &mut f);
        // Hovering UAV.
        let base = match spec.hover_shift {
            Some((from, d)) if k >= from => spec.hover_base + d,
            _ => spec.hover_base,
        };
        let h = hover_at(k, spec.hover_until, base);
        hover.push(h);
        blob(&mut rng, (h, 0.25, 12), Src::HoverUav, &mut f);
        walkers(&mut rng, k, &mut f);
        car(&mut rng, k, &mut f);
        bird(&mut rng, &mut bird_at, &mut f);
        frames.push(Stamped::new(
            Timestamp::from_micros(T0 + k as i64 * DT + (k as i64 % 3) * 37),
            f.pts,
        ));
        labels.push(f.lab);
    }
    Scene {
        frames,
        labels,
        moving_uav: moving,
        hover_uav: hover,
    }
}

/// Minimal reader for the sample's float64 `(N,3)` (or `(0,)`) npy files, padding dropped.
pub fn read_npy(path: &std::path::Path) -> Option<Vec<Point>> {
    let bytes = std::fs::read(path).ok()?;
    if bytes.get(..6)? != b"\x93NUMPY" {
        return None;
    }
    let (hlen, start) = if *bytes.get(6)? == 1 {
        (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10)
    } else {
        (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        )
    };
    let data = bytes.get(start + hlen..)?;
    let vals: Vec<f64> = data
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
        .collect();
    Some(
        vals.chunks_exact(3)
            .map(|c| Point::new(c[0], c[1], c[2]))
            .filter(|p| !(p.x == 0.0 && p.y == 0.0 && p.z == 0.0))
            .collect(),
    )
}

/// A sensor folder of the real sample, time-sorted; `None` when the sample is not there.
pub fn real_sensor(folder: &str) -> Option<Vec<Stamped<Vec<Point>>>> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/mmaud-val-seq1")
        .join(folder);
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).ok()?.flatten() {
        let p = e.path();
        let t = Timestamp::parse(p.file_stem()?.to_str()?).ok()?;
        out.push(Stamped::new(t, read_npy(&p)?));
    }
    out.sort_by_key(|s| s.t);
    Some(out)
}

/// The "identical dense frames" hostile input: `copies` consecutive frames (`DT` apart) that are
/// one and the same frame of 20,064 points (a padded Mid-360 frame's size) uniform in
/// `x, y in [-half, half)`, `z in [0, height)`, the way static scenery repeats frame after frame.
pub fn repeated_uniform_frames(copies: usize, half: f64, height: f64) -> Vec<Stamped<Vec<Point>>> {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let frame: Vec<Point> = (0..20_064)
        .map(|_| {
            Point::new(
                rng.random_range(-half..half),
                rng.random_range(-half..half),
                rng.random_range(0.0..height),
            )
        })
        .collect();
    (0..copies)
        .map(|k| Stamped::new(Timestamp::from_micros(T0 + k as i64 * DT), frame.clone()))
        .collect()
}
