//! `--method seed` on the real sample with the public code's shipped weights, against that
//! code's own tracker output (`../shared/data/seed-reference/result/`, 76 files).

use std::path::{Path, PathBuf};

use mmuav_core::{Modality, Point, Stamped, Timestamp};
use mmuav_io::{npy, Sequence};
use mmuav_learn::seed::SeedLstm;
use mmuav_pipeline::seed::run_seed_sequence;
use mmuav_smooth::{interpolate_linear, LinearEnds};

fn shared() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
}

/// The reference output: stems as the public code wrote them (a float's repr), parsed exactly.
fn reference() -> Vec<Stamped<Point>> {
    let dir = shared().join("seed-reference/result");
    let mut out: Vec<Stamped<Point>> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| {
            let path = e.unwrap().path();
            let stem = path.file_stem().unwrap().to_str().unwrap().to_string();
            let t = Timestamp::parse(&stem).unwrap();
            Stamped::new(t, npy::read_position(&path).unwrap())
        })
        .collect();
    out.sort_by_key(|s| s.t);
    out
}

#[test]
fn seed_reproduces_the_public_output_on_the_real_sample() {
    let model = SeedLstm::load(&shared().join("seed-reference/lstm_model.pth")).unwrap();
    let seq = Sequence::open(&shared().join("mmaud-val-seq1")).unwrap();
    let queries: Vec<Timestamp> = seq.frames(Modality::Lidar360).iter().map(|f| f.t).collect();
    let run = run_seed_sequence(&seq, &queries, &model).unwrap();
    let reference = reference();
    assert_eq!(reference.len(), 76);
    eprintln!("stats {:?}", run.stats);
    eprintln!("ours {} states, fallback {:?}", run.result.track.len(), run.result.fallback);

    // Every reference stem has a state of ours within 1 ms.
    let mut errors = Vec::new();
    for r in &reference {
        let near = run
            .result
            .track
            .iter()
            .min_by_key(|s| s.t.abs_diff(r.t))
            .unwrap();
        assert!(
            near.t.abs_diff(r.t) <= 1_000,
            "no state of ours within 1 ms of the reference stem {}",
            r.t
        );
        let e = (near.value - r.value).norm();
        eprintln!("{} {:.3} ours {:?} ref {:?}", r.t, e, near.value, r.value);
        errors.push(e);
    }
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let max = errors.iter().cloned().fold(0.0, f64::max);
    eprintln!("tracker output: mean {mean:.4} m, max {max:.4} m");
    assert!(mean <= 0.05, "mean {mean}");
    assert!(max <= 0.3, "max {max}");

    // The submission at the Mid-360 stems against the same interpolation of the reference.
    let expected = interpolate_linear(&reference, &queries, LinearEnds::Extend).unwrap();
    let sub: Vec<f64> = run
        .result
        .positions
        .iter()
        .zip(&expected)
        .map(|(a, b)| (a - b).norm())
        .collect();
    let sub_mean = sub.iter().sum::<f64>() / sub.len() as f64;
    eprintln!("submission: mean {sub_mean:.4} m over {} stems", sub.len());
    assert!(sub_mean <= 0.05, "submission mean {sub_mean}");
}
