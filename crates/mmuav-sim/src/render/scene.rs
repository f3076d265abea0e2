//! What the camera sees of one sequence, apart from the moving objects: the rig, the site's
//! skyline and this sequence's sky and clouds (the background, precomputed), and the sensor's
//! noise. [`CameraScene::render`] makes a frame from it and a list of objects.

use mmuav_camera::Rig;

use super::background::{Background, Clouds};
use super::draw::{draw, Object};
use super::sensor::SensorNoise;
use super::site::Site;
use super::sky::Sky;
use crate::config::CameraSimConfig;
use crate::seed;

/// A sequence's camera scene.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraScene {
    pub rig: Rig,
    /// The site's index (sequences of one site share skyline and weather).
    pub site: usize,
    /// This sequence's sky (the site's, slightly varied).
    pub sky: Sky,
    background: Background,
    noise: SensorNoise,
    frame_seed: u64,
}

impl CameraScene {
    /// The scene of the sequence with seed `sequence_seed` at `site`, through `rig`, with
    /// the camera settings `cfg` (noise and vignetting). Draws from the sequence's
    /// `camera-scene` stream only.
    pub fn new(rig: Rig, cfg: &CameraSimConfig, site: &Site, sequence_seed: u64) -> Self {
        let mut rng = seed::rng(seed::stream_seed(sequence_seed, "camera-scene"));
        let sky = site.sky.varied(&mut rng);
        let clouds = Clouds::draw(sky.cover, &mut rng);
        let noise = SensorNoise::new(cfg.noise_sigma, &mut rng);
        let vignetting = if cfg.vignetting.is_finite() {
            cfg.vignetting.clamp(0.0, 1.0) as f32
        } else {
            0.0
        };
        let background = Background::new(&rig, &sky, &site.skyline, clouds, vignetting);
        CameraScene {
            rig,
            site: site.index,
            sky,
            background,
            noise,
            frame_seed: seed::stream_seed(sequence_seed, "camera-frame"),
        }
    }

    /// Image size (width, height).
    pub fn size(&self) -> (usize, usize) {
        self.background.size()
    }

    /// Frame `k` at `secs` seconds into the sequence with `objects` in it: the background,
    /// the objects (far ones first) in every view that sees them, then the sensor's noise.
    /// RGB, row-major.
    pub fn render(&self, secs: f64, objects: &[Object], k: usize) -> Vec<u8> {
        let mut img = Vec::new();
        self.render_into(secs, objects, k, &mut img);
        img
    }

    /// [`CameraScene::render`] into `img`, which must be empty or hold an earlier frame of
    /// this scene (reusing it saves clearing and allocating 7 MB a frame).
    pub fn render_into(&self, secs: f64, objects: &[Object], k: usize, img: &mut Vec<u8>) {
        self.background.paint(secs, img);
        let mut order: Vec<&Object> = objects.iter().collect();
        order.sort_by(|a, b| {
            let d = |o: &Object| o.pose.position.coords.norm();
            d(b).total_cmp(&d(a))
        });
        let width = self.background.size().0;
        for obj in order {
            for (view, cam) in self.rig.cameras.iter().enumerate() {
                draw(img, width, &self.background, view, cam, obj, &self.sky);
            }
        }
        let mut rng = seed::frame_rng(self.frame_seed, k);
        self.noise.apply(img, self.background.lit_spans(), &mut rng);
    }
}
