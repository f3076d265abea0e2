//! How long loading the whole real sample takes (target: < 0.1 s on one core), and decoding
//! one full-size 2560×960 camera frame (a PNG written here: a sky-like gradient with mild
//! noise, the `image` crate's default PNG encoder), whole and downscaled by 4.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion};
use mmuav_core::Modality;
use mmuav_io::image::{read_frame, Downscale, ReadOptions, FRAME_SIZE};
use mmuav_io::Sequence;

fn sample() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/mmaud-val-seq1")
}

fn load_sample(c: &mut Criterion) {
    let path = sample();
    if !path.exists() {
        eprintln!(
            "real sample not found at {}: nothing to measure",
            path.display()
        );
        return;
    }
    c.bench_function("load real sample (index + all point clouds)", |b| {
        b.iter(|| {
            let seq = Sequence::open(&path).expect("open sample");
            let mut n = 0usize;
            for m in Modality::POINT_SENSORS {
                let (frames, _) = seq.load_points(m).expect("load");
                n += frames.iter().map(|f| f.value.len()).sum::<usize>();
            }
            n
        })
    });
}

/// A sky-like frame: blue brightening towards the horizon (the bottom rows), a little warmer
/// on the right view, with ±3 levels of noise from an integer hash (deterministic).
fn sky_frame() -> image::RgbImage {
    let (w, h) = FRAME_SIZE;
    image::RgbImage::from_fn(w, h, |x, y| {
        let mut k = u64::from(x).wrapping_mul(0x9e37_79b9_7f4a_7c15)
            ^ u64::from(y).wrapping_mul(0xc2b2_ae3d_27d4_eb4f);
        k ^= k >> 29;
        k = k.wrapping_mul(0xbf58_476d_1ce4_e5b9);
        let noise = (k >> 61) as i32 - 3;
        let t = (y * 100 / h) as i32;
        let warm = i32::from(x >= w / 2) * 6;
        let c = |base: i32| (base + noise).clamp(0, 255) as u8;
        image::Rgb([c(70 + t + warm), c(120 + t * 3 / 4), c(215 + t / 5)])
    })
}

fn decode_frame(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temporary folder");
    let path = dir.path().join("1706255621.600227.png");
    sky_frame().save(&path).expect("write the frame");
    let whole = ReadOptions::default();
    c.bench_function("decode one 2560x960 PNG frame", |b| {
        b.iter(|| read_frame(&path, &whole).expect("decode").len())
    });
    let quarter = ReadOptions {
        downscale: Downscale::X4,
        ..ReadOptions::default()
    };
    c.bench_function("decode one 2560x960 PNG frame, downscale 4", |b| {
        b.iter(|| read_frame(&path, &quarter).expect("decode").len())
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = load_sample, decode_frame
}
criterion_main!(benches);
