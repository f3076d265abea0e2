//! The full method with the shipped default models on the real validation sample
//! (`../shared/data/mmaud-val-seq1`): a continuous trajectory that stays within 1 m of the Avia
//! returns on the UAV wherever those exist.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::path::PathBuf;

use mmuav_core::Modality;
use mmuav_io::Sequence;
use mmuav_pipeline::{run_sequence, Method, PipelineConfig, PipelineModels};

fn sample() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/mmaud-val-seq1")
}

#[test]
fn trajectory_follows_the_avia_returns() {
    let seq = Sequence::open(&sample()).expect("the real sample");
    let models = PipelineModels::load(&mmuav_pipeline::models::default_dir())
        .expect("the shipped default models");
    // Answer at every Avia frame time, so the comparison needs no interpolation.
    let (avia, _) = seq.load_points(Modality::Avia).unwrap();
    let queries: Vec<_> = avia.iter().map(|f| f.t).collect();
    let r = run_sequence(
        &seq,
        &queries,
        &PipelineConfig::method(Method::Full),
        &models,
    )
    .unwrap();
    assert!(r.fallback.is_none(), "{:?}", r.fallback);
    assert_eq!(r.positions.len(), queries.len());
    // Continuous: no jump between consecutive 0.1 s answers bigger than a UAV can fly (10 m/s).
    for w in r.positions.windows(2) {
        assert!(
            (w[1] - w[0]).norm() < 1.0,
            "jump {} m",
            (w[1] - w[0]).norm()
        );
    }
    // The Avia faces the sky: its returns within 10 m of the rig are the UAV (the far ones are
    // spurious). Where a frame has at least 3 of them, their centroid is the UAV's surface.
    let mut checked = 0;
    for (f, p) in avia.iter().zip(&r.positions) {
        let near: Vec<_> = f.value.iter().filter(|q| q.coords.norm() < 10.0).collect();
        if near.len() < 3 {
            continue;
        }
        let c = near
            .iter()
            .fold(mmuav_core::Vec3::zeros(), |a, q| a + q.coords)
            / near.len() as f64;
        let d = (p.coords - c).norm();
        assert!(
            d < 1.0,
            "at {} the trajectory is {d:.2} m from the Avia returns",
            f.t
        );
        checked += 1;
    }
    assert!(checked >= 25, "only {checked} Avia frames on the UAV");
}
