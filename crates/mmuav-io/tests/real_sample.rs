//! What the real validation sample `../shared/data/mmaud-val-seq1/` holds, read through the data
//! layer. The expected counts were measured independently with numpy.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::path::PathBuf;

use mmuav_core::Modality;
use mmuav_io::{Dataset, Sequence};

fn sample() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/mmaud-val-seq1")
}

fn real_counts(m: Modality) -> Vec<usize> {
    let seq = Sequence::open(&sample()).expect("the real sample must be readable");
    let (frames, notes) = seq.load_points(m).unwrap();
    assert_eq!(notes.non_finite_rows, 0);
    frames.iter().map(|f| f.value.len()).collect()
}

#[test]
fn mid360_frames_and_points() {
    let c = real_counts(Modality::Lidar360);
    assert_eq!(c.len(), 88);
    assert_eq!(*c.iter().min().unwrap(), 3912);
    assert_eq!(*c.iter().max().unwrap(), 4406);
}

#[test]
fn avia_frames_and_points() {
    let c = real_counts(Modality::Avia);
    assert_eq!(c.len(), 88);
    assert_eq!(*c.iter().min().unwrap(), 0);
    assert_eq!(*c.iter().max().unwrap(), 178);
    assert_eq!(c.iter().filter(|&&n| n == 0).count(), 39);
}

#[test]
fn radar_frames_points_and_empties() {
    let c = real_counts(Modality::Radar);
    assert_eq!(c.len(), 132);
    assert_eq!(*c.iter().max().unwrap(), 20);
    assert_eq!(c.iter().filter(|&&n| n == 0).count(), 54);
}

#[test]
fn index_is_time_sorted_exact_and_unlabelled() {
    let ds = Dataset::open(&sample()).unwrap();
    assert_eq!(ds.sequences.len(), 1);
    let seq = &ds.sequences[0];
    assert_eq!(seq.name, "mmaud-val-seq1");
    let f = seq.frames(Modality::Lidar360);
    assert_eq!(f[0].t.to_string(), "1706255621.600227");
    assert!(f.windows(2).all(|w| w[0].t < w[1].t));
    assert_eq!(seq.skipped().count(), 0);
    assert!(!seq.has(Modality::GroundTruth));
    assert!(seq.ground_truth().unwrap().is_empty());
    assert_eq!(seq.class().unwrap(), None);
    // Every stem round-trips exactly through the integer timestamp.
    for m in Modality::POINT_SENSORS {
        for fr in seq.frames(m) {
            let stem = fr.path.file_stem().unwrap().to_string_lossy().into_owned();
            assert_eq!(fr.t.to_string(), stem);
        }
    }
}

#[test]
fn stats_of_the_sample() {
    let st = mmuav_io::stats::sequence_stats(&sample()).unwrap();
    let mid = st.stream(Modality::Lidar360).unwrap();
    assert_eq!((mid.rows_min, mid.rows_max), (19968, 20064));
    assert!((mid.rate_hz - 10.0).abs() < 0.3, "{}", mid.rate_hz);
    let radar = st.stream(Modality::Radar).unwrap();
    assert!((radar.rate_hz - 15.0).abs() < 0.5, "{}", radar.rate_hz);
    assert_eq!(radar.empty_frames, 54);
    // The documented profile: z p1/p50 of Mid-360 ≈ -1.5 / -0.1 m, horizontal range median ≈ 17.5 m.
    assert!((mid.z_p1_50_95_99[0] + 1.5).abs() < 0.2);
    assert!((mid.hrange_p5_50_95[1] - 17.5).abs() < 1.0);
}
