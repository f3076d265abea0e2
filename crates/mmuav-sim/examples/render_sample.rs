//! Sample camera frames, for looking at: `cargo run --release -p mmuav-sim --example
//! render_sample -- OUT_DIR [SEED]` writes `OUT_DIR/<type>_<range>m.png`, each UAV type
//! hovering at 6 m and at 15 m in one sequence's scene (site `SEED`), and prints how long a
//! frame took to render and to encode, and its size.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_camera::Rig;
use mmuav_core::{Point, UavType};
use mmuav_sim::render::{encode_png, site_seed, uav_model, CameraScene, Object, Pose, Site};
use mmuav_sim::{CameraSimConfig, Split};
use nalgebra::Vector3;
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let out = std::path::PathBuf::from(args.next().expect("usage: render_sample OUT_DIR [SEED]"));
    let seed: u64 = args
        .next()
        .map_or(5, |s| s.parse().expect("SEED is a number"));
    std::fs::create_dir_all(&out).unwrap();
    let cfg = CameraSimConfig::default();
    let site = Site::draw(0, site_seed(seed, Split::Train, 0));
    let t = Instant::now();
    let scene = CameraScene::new(Rig::mmaud_default(), &cfg, &site, seed);
    println!(
        "site {seed}: {:?} sky; background in {:.0} ms",
        scene.sky.kind,
        t.elapsed().as_secs_f64() * 1e3
    );
    for (k, uav) in UavType::ALL.into_iter().enumerate() {
        for range in [6.0, 15.0] {
            // Up and off towards +x and +y, 50 degrees above the horizon, moving at 4 m/s.
            let el = 50f64.to_radians();
            let az = 0.6 + k as f64;
            let p = Point::new(
                range * el.cos() * az.cos(),
                range * el.cos() * az.sin(),
                0.3 + range * el.sin(),
            );
            let obj = Object {
                model: uav_model(uav, uav.diagonal_m()),
                pose: Pose::level(p, az + 1.0),
                travel: Vector3::new(-az.sin(), az.cos(), 0.0) * 4.0 * 0.005,
            };
            let t = Instant::now();
            let rgb = scene.render(1.0, &[obj], k);
            let render_ms = t.elapsed().as_secs_f64() * 1e3;
            let t = Instant::now();
            let png = encode_png(&rgb, 2560, 960).unwrap();
            let png_ms = t.elapsed().as_secs_f64() * 1e3;
            let name = format!("{}_{}m.png", uav.name().replace(' ', ""), range);
            std::fs::write(out.join(&name), &png).unwrap();
            // A close-up of the left view around the UAV, 4x enlarged.
            if let Some(px) = scene.rig.cameras[0].project(&p) {
                let img = image::RgbImage::from_raw(2560, 960, rgb.clone()).unwrap();
                let (x, y) = (
                    (px.u as i64 - 40).clamp(0, 1200) as u32,
                    (px.v as i64 - 40).clamp(0, 880) as u32,
                );
                let crop = image::imageops::crop_imm(&img, x, y, 80, 80).to_image();
                let big =
                    image::imageops::resize(&crop, 320, 320, image::imageops::FilterType::Nearest);
                big.save(out.join(format!("crop_{name}"))).unwrap();
            }
            println!(
                "{name}: render {render_ms:.1} ms, png {png_ms:.1} ms, {:.2} MB",
                png.len() as f64 / 1e6
            );
        }
    }
}
