//! How long loading the whole real sample takes (target: < 0.1 s on one core).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion};
use mmuav_core::Modality;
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

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = load_sample
}
criterion_main!(benches);
