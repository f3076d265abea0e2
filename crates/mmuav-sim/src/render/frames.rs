//! A simulated sequence's frames: the UAV at its true trajectory position at each frame's
//! time ([`SimSequence::truth_at`]), turned by its flight and drawn at its world size
//! ([`crate::World::uav_diagonal_m`]), the world's birds and a few birds only the camera
//! sees, flapping; written as `Image/<stem>.png` on the camera's own clock.

use mmuav_camera::Rig;
use mmuav_core::{Modality, Point, Timestamp, Vec3};
use rand::Rng;
use rand_distr::{Distribution, Poisson};
use std::f64::consts::TAU;
use std::path::Path;

use super::colour::Rgb;
use super::draw::Object;
use super::model::{bird_model, uav_model, Model};
use super::pose::{bird_attitude, multirotor_attitude, Pose};
use super::scene::CameraScene;
use super::site::{site_seed, Site};
use super::sky::direction;
use crate::actors::Actor;
use crate::config::{CameraSimConfig, SimConfig};
use crate::sequence::SimSequence;
use crate::{seed, SimError};

/// A bird as the camera sees it: its path, size and wing beat.
#[derive(Debug, Clone, PartialEq)]
struct Bird {
    path: Actor,
    span_m: f64,
    flap_hz: f64,
    phase: f64,
    albedo: Rgb,
}

/// The site of sequence `index` ([`CameraSimConfig::sequences_per_site`]).
pub fn site_of(cfg: &CameraSimConfig, index: usize) -> usize {
    index / cfg.sequences_per_site.max(1)
}

/// Everything needed to render a sequence's frames.
#[derive(Debug, Clone)]
pub struct SequenceCamera<'a> {
    seq: &'a SimSequence,
    pub scene: CameraScene,
    uav: Model,
    /// Idle heading at the start (radians) and its turn rate (rad/s).
    heading: (f64, f64),
    birds: Vec<Bird>,
    exposure_us: i64,
}

impl<'a> SequenceCamera<'a> {
    /// The camera of `seq` simulated with `cfg`, rendering through `rig`. Draws from the
    /// sequence's camera streams and its site's seed only.
    pub fn new(seq: &'a SimSequence, cfg: &SimConfig, rig: &Rig) -> Self {
        let cam = &cfg.camera;
        let site = Site::draw(seq.site, site_seed(cfg.seed, seq.split, seq.site));
        let scene = CameraScene::new(rig.clone(), cam, &site, seq.seed);
        let mut rng = seed::rng(seed::stream_seed(seq.seed, "camera"));
        let heading = (rng.random_range(0.0..TAU), rng.random_range(-0.3..0.3));
        let mut birds: Vec<Bird> = seq
            .world
            .actors
            .iter()
            .filter(|a| matches!(a, Actor::Bird { .. }))
            .map(|a| bird(a.clone(), &mut rng))
            .collect();
        let extra = if cam.birds > 0.0 {
            Poisson::new(cam.birds.min(20.0)).map_or(0, |p| p.sample(&mut rng) as usize)
        } else {
            0
        };
        for _ in 0..extra {
            let path = camera_bird_path(&mut rng);
            birds.push(bird(path, &mut rng));
        }
        SequenceCamera {
            seq,
            scene,
            uav: uav_model(seq.uav, seq.world.uav_diagonal_m),
            heading,
            birds,
            exposure_us: (cam.exposure_ms.clamp(0.0, 100.0) * 1e3).round() as i64,
        }
    }

    /// The UAV and the birds at `t`.
    pub fn objects_at(&self, t: Timestamp) -> Vec<Object> {
        let s = t.secs_since(self.seq.start);
        let at = |dt_us: i64| self.seq.truth_at(t.offset(dt_us));
        let p = at(0);
        let v = (at(50_000) - at(-50_000)) / 0.1;
        let a = (at(50_000).coords - 2.0 * p.coords + at(-50_000).coords) / 0.0025;
        let idle = self.heading.0 + self.heading.1 * s;
        let half = self.exposure_us / 2;
        let mut out = vec![Object {
            model: self.uav.clone(),
            pose: Pose {
                position: p,
                rotation: multirotor_attitude(&v, &a, idle),
            },
            travel: at(half) - at(-half),
        }];
        let ground = &self.seq.world.scene.ground;
        for b in &self.birds {
            let c = |ds: f64| b.path.centre(s + ds, ground);
            let v: Vec3 = (c(0.05) - c(-0.05)) / 0.1;
            let flap = 0.7 * (TAU * b.flap_hz * s + b.phase).sin();
            out.push(Object {
                model: bird_model(b.span_m, flap, b.albedo),
                pose: Pose {
                    position: c(0.0),
                    rotation: bird_attitude(&v),
                },
                travel: c(half as f64 * 1e-6) - c(-(half as f64) * 1e-6),
            });
        }
        out
    }

    /// Frame `k` of the sequence's camera clock ([`SimSequence::image_times`]), RGB.
    pub fn frame(&self, k: usize) -> Option<Vec<u8>> {
        let mut img = Vec::new();
        self.frame_into(k, &mut img).then_some(img)
    }

    /// [`SequenceCamera::frame`] into `img` (empty or an earlier frame); `false` when there
    /// is no frame `k`.
    pub fn frame_into(&self, k: usize, img: &mut Vec<u8>) -> bool {
        let Some(&t) = self.seq.image_times.get(k) else {
            return false;
        };
        let secs = t.secs_since(self.seq.start);
        self.scene.render_into(secs, &self.objects_at(t), k, img);
        true
    }
}

/// A bird with a drawn size, wing beat and shade on `path`.
fn bird<R: Rng>(path: Actor, rng: &mut R) -> Bird {
    let radius = match &path {
        Actor::Bird { radius, .. } => *radius,
        _ => 0.12,
    };
    let shade = rng.random_range(0.06f32..0.2);
    Bird {
        path,
        span_m: 5.0 * radius,
        flap_hz: rng.random_range(2.5..7.0),
        phase: rng.random_range(0.0..TAU),
        albedo: [shade, shade * 0.95, shade * 0.9],
    }
}

/// A bird only the camera sees: 8–50 m from the rig, 15–75° up, crossing at 3–10 m/s.
fn camera_bird_path<R: Rng>(rng: &mut R) -> Actor {
    let range = rng.random_range(8.0..50.0);
    let dir = direction(
        rng.random_range(15.0f64..75.0).to_radians(),
        rng.random_range(0.0..TAU),
    );
    let heading = rng.random_range(0.0..TAU);
    let speed = rng.random_range(3.0..10.0);
    let osc = (0..2)
        .map(|_| {
            let w = rng.random_range(0.5..2.0);
            let a = Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-0.3..0.3),
            ) * (rng.random_range(0.3..1.5) / w);
            (a, w, rng.random_range(0.0..TAU))
        })
        .collect();
    Actor::Bird {
        c0: Point::from(dir * range),
        v: Vec3::new(
            speed * heading.cos(),
            speed * heading.sin(),
            rng.random_range(-0.3..0.3),
        ),
        osc,
        radius: rng.random_range(0.06..0.16),
    }
}

/// Renders and writes `seq`'s frames into `dir/Image/<stem>.png` (atomically, one frame at
/// a time); returns the files written.
pub fn write_images(
    seq: &SimSequence,
    cfg: &SimConfig,
    rig: &Rig,
    dir: &Path,
) -> Result<usize, SimError> {
    let sub = dir.join(Modality::Image.folder());
    if sub.exists() {
        std::fs::remove_dir_all(&sub).map_err(|e| crate::writer::io_err(&sub, e))?;
    }
    if !cfg.camera.enabled {
        return Ok(0);
    }
    std::fs::create_dir_all(&sub).map_err(|e| crate::writer::io_err(&sub, e))?;
    let camera = SequenceCamera::new(seq, cfg, rig);
    let (w, h) = camera.scene.size();
    let mut rgb = Vec::new();
    for (k, &t) in seq.image_times.iter().enumerate() {
        let path = sub.join(mmuav_io::stem_file_name(t, Modality::Image.extension()));
        camera.frame_into(k, &mut rgb);
        let png = super::sensor::encode_png(&rgb, w as u32, h as u32).map_err(|source| {
            SimError::Image {
                path: path.clone(),
                source,
            }
        })?;
        mmuav_core::atomic::write_bytes(&path, &png)
            .map_err(|e| crate::writer::io_err(&path, e))?;
    }
    Ok(seq.image_times.len())
}
