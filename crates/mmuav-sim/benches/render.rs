//! Time of one camera frame: rendering (background with drifting clouds, a UAV at ~8 m in
//! both views with motion blur, sensor noise) and the PNG encoding (fast compression), the
//! two together being what the simulator spends per frame. Target on one core: ≤ 20 ms
//! (`taskset -c 0 cargo bench -p mmuav-sim --bench render`). The per-sequence set-up (the
//! background's precomputation) is timed apart; it is paid once per sequence.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use mmuav_camera::Rig;
use mmuav_core::{Point, UavType};
use mmuav_sim::render::{encode_png, site_seed, uav_model, CameraScene, Object, Pose, Site};
use mmuav_sim::{CameraSimConfig, Split};
use nalgebra::Vector3;

fn make_scene() -> CameraScene {
    let site = Site::draw(0, site_seed(5, Split::Train, 0));
    CameraScene::new(Rig::mmaud_default(), &CameraSimConfig::default(), &site, 5)
}

/// A Mavic 3 about 8 m up and away, flying at 5 m/s.
fn uav() -> Object {
    Object {
        model: uav_model(UavType::Mavic3, UavType::Mavic3.diagonal_m()),
        pose: Pose::level(Point::new(4.0, 3.0, 6.3), 0.5),
        travel: Vector3::new(5.0 * 0.005, 0.0, 0.0),
    }
}

fn render(c: &mut Criterion) {
    let scene = make_scene();
    let objects = [uav()];
    let (w, h) = scene.size();
    let mut g = c.benchmark_group("camera frame");
    g.sample_size(30);
    let mut img = Vec::new();
    g.bench_function("render (background, UAV at 8 m, noise)", |b| {
        b.iter(|| scene.render_into(black_box(1.0), &objects, 3, black_box(&mut img)))
    });
    let rgb = scene.render(1.0, &objects, 3);
    eprintln!(
        "PNG of one frame: {} bytes",
        encode_png(&rgb, w as u32, h as u32).unwrap().len()
    );
    g.bench_function("PNG encoding (fast)", |b| {
        b.iter(|| black_box(encode_png(black_box(&rgb), w as u32, h as u32).unwrap()))
    });
    g.bench_function("render + PNG", |b| {
        b.iter(|| {
            scene.render_into(black_box(1.0), &objects, 3, &mut img);
            black_box(encode_png(&img, w as u32, h as u32).unwrap())
        })
    });
    g.finish();
    let mut g = c.benchmark_group("camera sequence set-up");
    g.sample_size(10);
    g.bench_function("background precomputation", |b| {
        b.iter(|| black_box(make_scene()))
    });
    g.finish();
}

criterion_group!(benches, render);
criterion_main!(benches);
