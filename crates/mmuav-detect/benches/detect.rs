//! Time of `detect_candidates` on the real sample, improved (`DetectConfig::default()`) and
//! original (`DetectConfig::original()`) modes. Targets on one core: improved <= 20 ms,
//! original <= 40 ms (`RAYON_NUM_THREADS=1 taskset -c 0 cargo bench -p mmuav-detect`).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion};
use mmuav_core::Modality;
use mmuav_detect::{detect_candidates, DetectConfig};
use mmuav_io::Sequence;

fn sample() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/mmaud-val-seq1")
}

fn detect(c: &mut Criterion) {
    let path = sample();
    if !path.exists() {
        eprintln!(
            "real sample not found at {}: nothing to measure",
            path.display()
        );
        return;
    }
    let seq = Sequence::open(&path).expect("open sample");
    let load = |m| seq.load_points(m).expect("load").0;
    let (mid, avia, radar) = (
        load(Modality::Lidar360),
        load(Modality::Avia),
        load(Modality::Radar),
    );
    for (name, cfg) in [
        ("improved", DetectConfig::default()),
        ("original", DetectConfig::original()),
    ] {
        c.bench_function(
            &format!("detect_candidates real sample, {name} mode"),
            |b| {
                b.iter(|| {
                    detect_candidates(black_box(&mid), &avia, &radar, &cfg)
                        .expect("detect")
                        .candidates
                        .len()
                })
            },
        );
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = detect
}
criterion_main!(benches);
