//! Hostile input: a window of identical dense frames (static scenery repeated frame after
//! frame, here one frame of uniform random points copied). The detection stage's output, and so
//! the work of everything downstream of it, must stay linear in the points it is given.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

mod common;

use common::repeated_uniform_frames;
use mmuav_detect::{detect_candidates, DetectConfig};

/// Runs the stage on `copies` repeats of one uniform frame and checks its output sizes against
/// bounds that follow from the windowing alone (module doc of `window`), whatever the data:
///
/// * a frame's candidates come from the one window serving it, whose clusters are disjoint and
///   each leaves at least one point in that frame: at most as many candidates as dynamic points;
/// * a candidate's sequence is its cluster's points over its window; a point lies in at most
///   `ceil((frames + stride - 1) / stride)` windows, and in each its cluster makes at most
///   `stride` candidates: the sequences hold at most `(frames + 2 stride) * points` points.
///
/// Returns (dynamic points, candidates).
fn check_bounded(copies: usize) -> (usize, usize) {
    let frames = repeated_uniform_frames(copies, 50.0, 50.0);
    let cfg = DetectConfig::default();
    let d = detect_candidates(&frames, &[], &[], &cfg).unwrap();
    let s = d.stats.mid360;
    assert_eq!(s.points_in, copies * 20_064);
    let dynamic = s.points_dynamic;
    assert!(
        d.candidates.len() <= dynamic,
        "{copies} copies: {} candidates from {dynamic} points",
        d.candidates.len()
    );
    let seq_points: usize = d
        .candidates
        .iter()
        .map(|c| c.seq.all_points().count())
        .sum();
    let per_point = cfg.mid360.frames + 2 * cfg.mid360.stride;
    assert!(
        seq_points <= per_point * dynamic,
        "{copies} copies: {seq_points} sequence points from {dynamic} points"
    );
    // Every candidate's own points are its frame's share of its sequence.
    for c in &d.candidates {
        assert!(!c.points.is_empty() && c.points.len() <= c.seq.all_points().count());
    }
    (dynamic, d.candidates.len())
}

#[test]
fn repeated_dense_frames_give_output_linear_in_points() {
    let (dyn4, cand4) = check_bounded(4);
    let (dyn8, cand8) = check_bounded(8);
    let (dyn20, cand20) = check_bounded(20);
    // The input is hostile indeed: from 8 copies on, every repeated point is a DBSCAN core
    // (8 coincident copies >= min_points 6) and most of the cloud survives as small
    // free-floating objects, so there are many candidates, yet no more than the bounds allow.
    assert!(
        cand4 < 2_000,
        "4 copies: {cand4} candidates from {dyn4} points"
    );
    assert!(
        cand8 > 10_000,
        "8 copies: only {cand8} candidates from {dyn8} points"
    );
    assert!(
        cand20 > cand8 && dyn20 > dyn8,
        "20 copies: {cand20} candidates from {dyn20} points, 8 copies: {cand8}"
    );
}
