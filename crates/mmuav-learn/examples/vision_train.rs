//! Training time of the image networks with their default configs on synthetic data: the crop
//! classifier on ~2,000 crops (4 types × 10 groups × 50), the spotter on 200 views of 320×240
//! (180 with a blob, 20 empty). Targets on one core: ≤ 2 min each. Prints the epochs run, the
//! time and the last validation numbers. Run with
//! `RAYON_NUM_THREADS=1 taskset -c 0 cargo run -p mmuav-learn --release --example vision_train`
//! (arguments `crops` or `spotter` run one of the two; `EPOCHS=n` caps the epochs, e.g. for a
//! profile).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

#[path = "../tests/common/shapes.rs"]
mod shapes;

use std::time::Instant;

use mmuav_core::UavType;
use mmuav_learn::vision::{
    CropClassifier, CropConfig, CropSample, CropTrainConfig, Spotter, SpotterConfig, SpotterSample,
    SpotterTrainConfig,
};
use mmuav_learn::{EpochReport, TrainEvent};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn report(name: &str, t: f64, last: Option<EpochReport>) {
    let Some(r) = last else {
        println!("{name}: no epoch ran");
        return;
    };
    println!(
        "{name}: {} epochs in {t:.1} s ({:.2} s/epoch); last: train loss {:.4}, val loss {:?}, val accuracy {:?}, val metrics {:?}, val rmse {:?}",
        r.epoch,
        t / r.epoch as f64,
        r.train_loss,
        r.val_loss,
        r.val_accuracy,
        r.val_metrics.map(|m| (m.precision, m.recall)),
        r.val_rmse
    );
}

fn crops() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut samples = Vec::new();
    for g in 0..10u32 {
        for uav in UavType::ALL {
            let tint = rng.random_range(-1.0..1.0);
            for _ in 0..50 {
                let image = shapes::uav_crop(&mut rng, uav, tint);
                let group = g * 4 + u32::from(uav.index());
                samples.push(CropSample { image, uav, group });
            }
        }
    }
    let mut last = None;
    let t0 = Instant::now();
    let mut cfg = CropTrainConfig::default();
    if let Ok(e) = std::env::var("EPOCHS") {
        cfg.schedule.epochs = e.parse().unwrap();
    }
    CropClassifier::fit(&samples, &CropConfig::default(), &cfg, &mut |e| {
        if let TrainEvent::Epoch(r) = e {
            last = Some(r);
        }
    })
    .unwrap();
    let name = format!("crop classifier, {} crops", samples.len());
    report(&name, t0.elapsed().as_secs_f64(), last);
}

fn spotter() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut samples: Vec<SpotterSample> = (0..180)
        .map(|_| {
            let (image, t) = shapes::spotter_view(&mut rng, 320, 240);
            SpotterSample {
                image,
                targets: vec![t],
            }
        })
        .collect();
    samples.extend((0..20).map(|_| SpotterSample {
        image: shapes::empty_view(&mut rng, 320, 240),
        targets: vec![],
    }));
    let mut last = None;
    let t0 = Instant::now();
    let mut cfg = SpotterTrainConfig::default();
    if let Ok(e) = std::env::var("EPOCHS") {
        cfg.schedule.epochs = e.parse().unwrap();
    }
    Spotter::fit(&samples, &SpotterConfig::default(), &cfg, &mut |e| {
        if let TrainEvent::Epoch(r) = e {
            last = Some(r);
        }
    })
    .unwrap();
    let name = format!("spotter, {} views of 320x240", samples.len());
    report(&name, t0.elapsed().as_secs_f64(), last);
}

fn main() {
    let what: Vec<String> = std::env::args().skip(1).collect();
    let want = |w: &str| what.is_empty() || what.iter().any(|a| a == w);
    if want("crops") {
        crops();
    }
    if want("spotter") {
        spotter();
    }
}
