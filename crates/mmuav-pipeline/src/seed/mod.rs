//! `--method seed`: the public code's pose method, step by step (`../shared/docs/seed-method.md`;
//! the challenge winner's published code, github.com/dtc111111/Multi-Modal-UAV, MIT).
//!
//! 1. [`avia`]: every Avia frame thinned to 100 points by farthest-point sampling;
//! 2. [`windows`]: Mid-360 windows of 20 frames, DBSCAN(2 m, 10), the 9 raw features per
//!    frame, the plain LSTM ([`mmuav_learn::seed::SeedLstm`]); the UAV clusters' points;
//! 3. [`fusion`]: both merged by time, one DBSCAN(1 m, 10) over all their points;
//! 4. tracking ([`mmuav_track::SeedTracker`]): per fused frame, DBSCAN(1 m, 1) centroids as
//!    detections, Stone Soup's tracker loop;
//! 5. the output: every state of the tracks alive at the end ([`tracker_output`]), linearly
//!    interpolated at the query times and extended at both ends.
//!
//! Where the public code is random or order-dependent, this module picks a rule: the
//! farthest-point sampling starts at the first point; at a stem where several surviving tracks
//! have a state, the public code keeps whichever it wrote last (a Python `set`'s order); here
//! the track with the most updates wins (ties: the earlier born), the one most likely to be
//! the UAV.
//!
//! `train.rs` builds the public code's training samples and fits the LSTM with its recipe.

pub mod avia;
pub mod fusion;
pub mod train;
pub mod windows;

use std::time::Instant;

use mmuav_core::{Detection, Point, Stamped, Timestamp};
use mmuav_detect::Dbscan;
use mmuav_io::Sequence;
use mmuav_learn::seed::SeedLstm;
use mmuav_smooth::{interpolate_linear, LinearEnds};
use mmuav_track::{SeedTrack, SeedTracker, SeedTrackerConfig};
use serde::Serialize;

use crate::run::{SequenceResult, Timings};
use crate::sensors::SensorData;
use crate::PipelineError;

/// DBSCAN radius of the per-frame detections, metres.
pub const DETECTION_EPS_M: f64 = 1.0;
/// DBSCAN points of the per-frame detections (every point is a cluster of its own or joins one).
pub const DETECTION_MIN_POINTS: usize = 1;

/// Distance from the answer within which a detection counts as used, metres (as
/// [`crate::config::USED_RADIUS_M`]).
const USED_RADIUS_M: f64 = crate::config::USED_RADIUS_M;

/// What each step of a seed run handled.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SeedStats {
    /// Avia points after thinning.
    pub avia_points: usize,
    /// Mid-360 windows with points, their clusters, and those the LSTM called the UAV.
    pub windows: usize,
    pub clusters: usize,
    pub uav_clusters: usize,
    /// Fused frames (non-empty before the fusion DBSCAN) and the points the DBSCAN kept.
    pub fused_frames: usize,
    pub fused_points: usize,
    /// Per-frame centroids given to the tracker.
    pub detections: usize,
    /// Tracks alive at the end.
    pub tracks: usize,
}

fn us(since: Instant) -> u64 {
    u64::try_from(since.elapsed().as_micros()).unwrap_or(u64::MAX)
}

/// The states of the surviving `tracks`, one per stem, ascending in time: where several
/// tracks have a state at one stem, the one with the most updates (ties: the earlier born).
pub fn tracker_output(tracks: &[SeedTrack]) -> Vec<Stamped<Point>> {
    let mut order: Vec<&SeedTrack> = tracks.iter().collect();
    // Ascending priority: the last written wins.
    order.sort_by(|a, b| a.updates.cmp(&b.updates).then(b.id.cmp(&a.id)));
    let mut by_stem: std::collections::BTreeMap<Timestamp, Point> = Default::default();
    for tr in order {
        for s in &tr.states {
            by_stem.insert(s.t, s.position());
        }
    }
    by_stem
        .into_iter()
        .map(|(t, p)| Stamped::new(t, p))
        .collect()
}

/// The centroids of one frame's clusters under DBSCAN(1 m, 1), in cluster order, with their
/// point counts.
pub fn frame_detections(dbscan: &mut Dbscan, points: &[Point]) -> Vec<(Point, usize)> {
    let clustering = dbscan.run(points);
    let mut sums = vec![(Point::origin().coords, 0usize); clustering.n_clusters];
    for (p, l) in points.iter().zip(&clustering.labels) {
        if let Some(s) = l.and_then(|l| sums.get_mut(l as usize)) {
            s.0 += p.coords;
            s.1 += 1;
        }
    }
    sums.into_iter()
        .filter(|(_, n)| *n > 0)
        .map(|(s, n)| (Point::from(s / n as f64), n))
        .collect()
}

/// A seed run's answer and what it handled.
#[derive(Debug, Clone)]
pub struct SeedRun {
    pub result: SequenceResult,
    pub stats: SeedStats,
}

/// Loads and runs one sequence with the seed method.
pub fn run_seed_sequence(
    seq: &Sequence,
    queries: &[Timestamp],
    model: &SeedLstm,
) -> Result<SeedRun, PipelineError> {
    let clock = Instant::now();
    let data = SensorData::load(seq).map_err(|e| e.in_sequence(&seq.name))?;
    let load_us = us(clock);
    let mut run =
        run_seed_loaded(&seq.name, &data, queries, model).map_err(|e| e.in_sequence(&seq.name))?;
    run.result.timings.load_us = load_us;
    Ok(run)
}

/// Runs one sequence already in memory with the seed method. Its timings: `detect_us` is
/// steps 1 to 3 (the LSTM runs inside the windows' step; `score_us` stays 0), `track_us` the
/// detections and the tracker, `finish_us` the interpolation.
pub fn run_seed_loaded(
    name: &str,
    data: &SensorData,
    queries: &[Timestamp],
    model: &SeedLstm,
) -> Result<SeedRun, PipelineError> {
    let mut timings = Timings::default();
    let mut stats = SeedStats::default();

    let clock = Instant::now();
    let avia = avia::thin(&data.avia);
    stats.avia_points = avia.iter().map(|f| f.value.len()).sum();
    let mid = windows::uav_points(&data.mid360, model)?;
    stats.windows = mid.windows;
    stats.clusters = mid.clusters;
    stats.uav_clusters = mid.uav_clusters;
    let mid360: Vec<Stamped<Vec<Point>>> = data
        .mid360
        .iter()
        .zip(mid.frames)
        .filter_map(|(f, pts)| pts.map(|p| Stamped::new(f.t, p)))
        .collect();
    let fused = fusion::fuse(&avia, &mid360)?;
    timings.detect_us = us(clock);

    let clock = Instant::now();
    let mut detections: Vec<Detection> = Vec::new();
    let mut skipped = None;
    let mut tracks = Vec::new();
    match fused {
        fusion::Fused::TooManyPoints(n) => {
            skipped = Some(format!(
                "seed: {n} processed points, at least {} (the public code does not process \
                 such a sequence); answering the rig's origin",
                fusion::FUSION_MAX_POINTS
            ));
        }
        fusion::Fused::Frames(frames) => {
            stats.fused_frames = frames.len();
            stats.fused_points = frames.iter().map(|f| f.frame.value.len()).sum();
            if frames.first().is_some_and(|f| f.frame.value.is_empty()) {
                skipped = Some(
                    "seed: the first fused frame is empty after the fusion DBSCAN (the public \
                     code skips such a sequence); answering the rig's origin"
                        .to_string(),
                );
            } else {
                let mut tracker = SeedTracker::new(SeedTrackerConfig::default())?;
                let mut dbscan = Dbscan::new(DETECTION_EPS_M, DETECTION_MIN_POINTS)?;
                for f in &frames {
                    if f.frame.value.is_empty() {
                        continue;
                    }
                    let found = frame_detections(&mut dbscan, &f.frame.value);
                    let centroids: Vec<Point> = found.iter().map(|(p, _)| *p).collect();
                    tracker.step(f.frame.t, &centroids)?;
                    detections.extend(found.iter().map(|&(position, n_points)| Detection {
                        t: f.frame.t,
                        position,
                        sensor: f.sensor,
                        score: 1.0,
                        n_points,
                    }));
                }
                tracks = tracker.into_live_tracks();
            }
        }
    }
    stats.detections = detections.len();
    stats.tracks = tracks.len();
    let track = tracker_output(&tracks);
    timings.track_us = us(clock);

    let clock = Instant::now();
    let (positions, fallback) = if track.is_empty() {
        let why = skipped.unwrap_or_else(|| {
            "seed: no track survived to the end; answering the rig's origin".to_string()
        });
        (vec![Point::origin(); queries.len()], Some(why))
    } else {
        (
            interpolate_linear(&track, queries, LinearEnds::Extend)?,
            None,
        )
    };
    let used: Vec<bool> = match interpolate_linear(
        &track,
        &detections.iter().map(|d| d.t).collect::<Vec<_>>(),
        LinearEnds::Extend,
    ) {
        Ok(at) => detections
            .iter()
            .zip(at)
            .map(|(d, a)| (a - d.position).norm() < USED_RADIUS_M)
            .collect(),
        Err(_) => vec![false; detections.len()],
    };
    timings.finish_us = us(clock);
    Ok(SeedRun {
        result: SequenceResult {
            name: name.to_string(),
            queries: queries.to_vec(),
            positions,
            class: None,
            detections,
            used,
            track,
            fallback,
            timings,
            lidar_type: None,
            type_stage: None,
            candidate_cap: None,
        },
        stats,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmuav_track::models::{GaussianState, StateMatrix, StateVector};

    fn track(id: u64, updates: usize, states: &[(i64, f64)]) -> SeedTrack {
        SeedTrack {
            id,
            updates,
            states: states
                .iter()
                .map(|&(t, x)| {
                    let mut m = StateVector::zeros();
                    m[0] = x;
                    GaussianState::new(Timestamp::from_micros(t), m, StateMatrix::identity())
                })
                .collect(),
        }
    }

    #[test]
    fn at_a_shared_stem_the_track_with_more_updates_wins() {
        let a = track(0, 2, &[(0, 1.0), (100, 1.0)]);
        let b = track(1, 5, &[(100, 2.0), (200, 2.0)]);
        let c = track(2, 5, &[(200, 3.0)]);
        let out = tracker_output(&[a, b, c]);
        let xs: Vec<(i64, f64)> = out.iter().map(|s| (s.t.micros(), s.value.x)).collect();
        // Stem 100: b (5 updates) over a (2); stem 200: b and c tie, the earlier born wins.
        assert_eq!(xs, [(0, 1.0), (100, 2.0), (200, 2.0)]);
    }

    #[test]
    fn frame_detections_are_cluster_centroids() {
        let mut db = Dbscan::new(DETECTION_EPS_M, DETECTION_MIN_POINTS).unwrap();
        let pts = [
            Point::new(0.0, 0.0, 0.0),
            Point::new(0.8, 0.0, 0.0),
            Point::new(10.0, 0.0, 0.0),
        ];
        let d = frame_detections(&mut db, &pts);
        assert_eq!(
            d,
            vec![
                (Point::new(0.4, 0.0, 0.0), 2),
                (Point::new(10.0, 0.0, 0.0), 1)
            ]
        );
    }
}
