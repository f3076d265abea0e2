//! Figures of the camera frames: CPU time per frame of rendering and of PNG encoding (each
//! PNG filter with the fast compression), and the file size, for several noise levels.
//! `cargo run --release -p mmuav-sim --example render_figures [SITE_SEED]`.
//!
//! Times are this thread's CPU time (`/proc/thread-self/schedstat`) over 40 frames, so a busy
//! machine inflates them less than wall-clock times; the criterion bench `render` gives the
//! wall-clock figures.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};
use mmuav_camera::Rig;
use mmuav_core::{Point, UavType};
use mmuav_sim::render::{site_seed, uav_model, CameraScene, Object, Pose, Site};
use mmuav_sim::{CameraSimConfig, Split};
use nalgebra::Vector3;

const FRAMES: usize = 40;

fn cpu_ns() -> u64 {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").unwrap();
    s.split_whitespace().next().unwrap().parse().unwrap()
}

/// CPU milliseconds per call of `f` over `n` calls.
fn per_call(n: usize, mut f: impl FnMut(usize)) -> f64 {
    let t = cpu_ns();
    for k in 0..n {
        f(k);
    }
    (cpu_ns() - t) as f64 / 1e6 / n as f64
}

fn main() {
    let seed: u64 = std::env::args().nth(1).map_or(5, |s| s.parse().unwrap());
    let site = Site::draw(0, site_seed(seed, Split::Train, 0));
    let filters = [
        ("adaptive", FilterType::Adaptive),
        ("sub", FilterType::Sub),
        ("up", FilterType::Up),
        ("paeth", FilterType::Paeth),
    ];
    for sigma in [0.0, 0.3, 0.4, 0.6, 1.0] {
        let cfg = CameraSimConfig {
            noise_sigma: sigma,
            ..CameraSimConfig::default()
        };
        let mut scene = None;
        let setup = per_call(1, |_| {
            scene = Some(CameraScene::new(Rig::mmaud_default(), &cfg, &site, seed))
        });
        let scene = scene.unwrap();
        let obj = |k: usize| Object {
            model: uav_model(UavType::Mavic3, UavType::Mavic3.diagonal_m()),
            pose: Pose::level(Point::new(4.0 + 0.05 * k as f64, 3.0, 6.3), 0.5),
            travel: Vector3::new(0.025, 0.0, 0.0),
        };
        let mut img = Vec::new();
        let empty = per_call(FRAMES, |k| {
            scene.render_into(0.1 * k as f64, &[], k, &mut img)
        });
        let with = per_call(FRAMES, |k| {
            scene.render_into(0.1 * k as f64, &[obj(k)], k, &mut img)
        });
        print!("{:?} sky, noise {sigma}: set-up {setup:.0} ms; frame {empty:.1} ms, with a Mavic 3 at 8 m {with:.1} ms; PNG:", scene.sky.kind);
        for (name, f) in filters {
            let mut size = 0;
            let ms = per_call(FRAMES / 4, |_| {
                let mut out = Vec::new();
                PngEncoder::new_with_quality(&mut out, CompressionType::Fast, f)
                    .write_image(&img, 2560, 960, ExtendedColorType::Rgb8)
                    .unwrap();
                size = out.len();
            });
            print!(" {name} {ms:.1} ms {:.2} MB;", size as f64 / 1e6);
        }
        println!();
    }
}
