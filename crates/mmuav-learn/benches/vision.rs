//! Inference time of the image networks on one core: the crop classifier on a batch of 16
//! crops (10–30 px UAVs, 13–51 px crops; target ≤ 20 ms) and the spotter on one 320×240 view
//! (a 1280×960 fisheye view downscaled ×4; target ≤ 30 ms). The weights come from a one-epoch
//! training run: the time does not depend on their values.
//! `RAYON_NUM_THREADS=1 taskset -c 0 cargo bench -p mmuav-learn --bench vision`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

#[path = "../tests/common/shapes.rs"]
mod shapes;

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use image::RgbImage;
use mmuav_core::UavType;
use mmuav_learn::vision::{
    CropClassifier, CropConfig, CropSample, CropTrainConfig, DetectParams, Spotter, SpotterConfig,
    SpotterSample, SpotterTrainConfig,
};
use mmuav_learn::Schedule;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn one_epoch<T: Default>(schedule: impl FnOnce(&mut T) -> &mut Schedule) -> T {
    let mut t = T::default();
    let s = schedule(&mut t);
    s.epochs = 1;
    s.val_fraction = 0.0;
    t
}

fn crops(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let samples: Vec<CropSample> = (0..32)
        .map(|i| {
            let uav = UavType::ALL[i % 4];
            CropSample {
                image: shapes::uav_crop(&mut rng, uav, 0.0),
                uav,
                group: i as u32,
            }
        })
        .collect();
    let train: CropTrainConfig = one_epoch(|t: &mut CropTrainConfig| &mut t.schedule);
    let model = CropClassifier::fit(&samples, &CropConfig::default(), &train, &mut |_| {}).unwrap();
    let batch: Vec<RgbImage> = samples[..16].iter().map(|s| s.image.clone()).collect();
    c.bench_function("crop classifier, batch of 16 crops", |b| {
        b.iter(|| black_box(model.predict(black_box(&batch)).unwrap()))
    });
}

fn spotter(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let views: Vec<SpotterSample> = (0..4)
        .map(|_| {
            let (image, t) = shapes::spotter_view(&mut rng, 320, 240);
            SpotterSample {
                image,
                targets: vec![t],
            }
        })
        .collect();
    let train: SpotterTrainConfig = one_epoch(|t: &mut SpotterTrainConfig| &mut t.schedule);
    let model = Spotter::fit(&views, &SpotterConfig::default(), &train, &mut |_| {}).unwrap();
    let view = &views[0].image;
    let params = DetectParams::default();
    c.bench_function("spotter, one 320x240 view", |b| {
        b.iter(|| black_box(model.detect(black_box(view), &params).unwrap()))
    });
}

criterion_group!(benches, crops, spotter);
criterion_main!(benches);
