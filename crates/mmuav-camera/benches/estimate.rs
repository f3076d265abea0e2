//! Time of `estimate` on 2,000 correspondences per view (two views, 20 % outliers, 10 %
//! missed, 1 px noise, from a hidden rig): the simulator's equidistant rig with focal lengths
//! and principal points free, and an omni-radtan rig with given intrinsics (extrinsics only).
//! Target: well under a second per view on one core (`cargo bench -p mmuav-camera`).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use mmuav_camera::{estimate, Correspondence, FitOptions, Rig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Correspondences from a hidden version of `initial`, about `per_view` per view.
fn scene(initial: &Rig, intrinsics: bool, per_view: usize) -> Vec<Correspondence> {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let hidden = common::hide(initial, &mut rng, intrinsics);
    // Each point is detected in a view nine times in ten.
    let points = common::flights(&mut rng, per_view * 10 / 9);
    common::detect(&hidden, &points, &mut rng)
}

fn fit(c: &mut Criterion) {
    let cases = [
        ("equidistant, intrinsics free", Rig::mmaud_default(), true),
        ("omni-radtan, extrinsics only", common::omni_rig(), false),
    ];
    for (name, initial, intrinsics) in cases {
        let data = scene(&initial, intrinsics, 2000);
        let options = FitOptions::default();
        let est = estimate(&initial, &data, &options).unwrap();
        for f in &est.fits {
            eprintln!(
                "{name}, view {}: {} correspondences, {} inliers, median {:.2} px, \
                 {} rounds, {} iterations",
                f.view, f.correspondences, f.inliers, f.median_px, f.rounds, f.iterations
            );
        }
        c.bench_function(&format!("estimate 2 views x ~2000, {name}"), |b| {
            b.iter(|| estimate(black_box(&initial), black_box(&data), &options).unwrap())
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = fit
}
criterion_main!(benches);
