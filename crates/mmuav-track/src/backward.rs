//! The backward pass: the picked trajectory extended into the past by a tracker run on the
//! detections in reversed time (issue 9's "linked offline": the challenge answers for a whole
//! sequence at once, so the future may vouch for the past).
//!
//! A forward tracker can only start a track where the classifier vouches for a detection; with
//! the score hysteresis ([`crate::HysteresisHypothesiser`]) a confirmed track then lives on
//! through detections the classifier doubts, but only forward in time. A UAV the classifier
//! accepts only once it hovers, late in a sequence, and doubts while it flies before, is
//! tracked from the hover on, and the flight before is back-extrapolation. Run backwards, the
//! same tracker starts the track on the hover's vouched detections and carries it back through
//! the doubted flight.
//!
//! [`extend_back`] mirrors time about a reference a little after the trajectory's start
//! (`t' = 2 ref - t`: the constant-velocity model is the same model in reversed time, with the
//! velocity negated), runs a fresh [`Tracker`] with the forward pass's configuration on the
//! detections up to the reference, takes the backward track that shares the most hits with the
//! trajectory's first fragment (the same detections: same time, sensor and measurement), and
//! returns its part before the trajectory's start, mirrored back. Written here because no
//! tracking crate offers a reversed-time pass over this tracker's parts.

use mmuav_core::{Detection, Timestamp};

use crate::error::TrackError;
use crate::models::StateMatrix;
use crate::selection::Stitched;
use crate::track::{StepKind, Track, TrackPoint};
use crate::tracker::Tracker;
use crate::TrackerConfig;

/// How far the backward pass reaches into the trajectory it extends, and how much it must share
/// with it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BackwardConfig {
    /// The backward pass sees the detections up to this long after the trajectory's first
    /// point, seconds: enough for the M-of-N confirmation on the trajectory's own detections.
    pub overlap_s: f64,
    /// The least number of hits the backward track must share with the trajectory's first
    /// fragment.
    pub min_shared_hits: usize,
    /// The head ends before the first gap between its hits (from the trajectory's start
    /// backwards) longer than this, seconds: across a longer silence the backward track's
    /// next hit is a guess (a UAV standing on the ground is no detection at all).
    pub max_gap_s: f64,
}

/// `t` mirrored about `reference`.
fn mirror(t: Timestamp, reference: Timestamp) -> Timestamp {
    Timestamp::from_micros(2 * reference.micros() - t.micros())
}

/// A hit's identity: time, sensor, measurement bits.
type HitKey = (i64, mmuav_core::Sensor, [u64; 3]);

fn hit_key(t: Timestamp, step_kind: &StepKind) -> Option<HitKey> {
    match step_kind {
        StepKind::Hit {
            sensor,
            measurement,
            ..
        } => Some((
            t.micros(),
            *sensor,
            [
                measurement.x.to_bits(),
                measurement.y.to_bits(),
                measurement.z.to_bits(),
            ],
        )),
        StepKind::Miss => None,
    }
}

/// The state of a mirrored-time point in forward time: the velocity and the position-velocity
/// covariance change sign.
fn unmirror(p: &TrackPoint, reference: Timestamp) -> TrackPoint {
    let mut j = StateMatrix::identity();
    for i in 3..6 {
        j[(i, i)] = -1.0;
    }
    TrackPoint {
        t: mirror(p.t, reference),
        position: p.position,
        velocity: -p.velocity,
        covariance: j * p.covariance * j,
        kind: p.kind,
    }
}

/// The part before `trajectory`'s start of the backward track that continues `first` (the
/// trajectory's first fragment), in forward time order, RTS-smoothed when `smooth`; empty when
/// no backward track shares [`BackwardConfig::min_shared_hits`] of `first`'s hits or none
/// reaches before the start. `detections` are the forward pass's, time-sorted.
pub fn extend_back(
    detections: &[Detection],
    trajectory: &Stitched,
    first: &Track,
    config: &TrackerConfig,
    backward: &BackwardConfig,
    smooth: bool,
) -> Result<Vec<TrackPoint>, TrackError> {
    let Some(start) = trajectory.points.first().map(|p| p.t) else {
        return Ok(Vec::new());
    };
    let reach = (backward.overlap_s.max(0.0) * 1e6).round() as i64;
    let reference = Timestamp::from_micros(start.micros() + reach);
    let shared: std::collections::BTreeSet<HitKey> = first
        .steps()
        .iter()
        .filter(|s| s.t >= start && s.t <= reference)
        .filter_map(|s| hit_key(mirror(s.t, reference), &s.kind))
        .collect();
    if shared.len() < backward.min_shared_hits {
        return Ok(Vec::new());
    }
    // The lidars that vouched for the first fragment: the radar's returns carry no verdict of
    // the classifier, and a head carried back by them in dense radar clutter wanders.
    let sensors = first
        .trusted()
        .intersection(crate::SensorSet::of(&mmuav_core::Sensor::LIDARS));
    let mirrored: Vec<Detection> = detections
        .iter()
        .rev()
        .filter(|d| d.t <= reference && sensors.contains(d.sensor))
        .map(|d| Detection {
            t: mirror(d.t, reference),
            ..d.clone()
        })
        .collect();
    let mut tracker = Tracker::new(config.clone())?;
    tracker.process(&mirrored)?;
    let picker = tracker.picker();
    let tracks = tracker.into_tracks();
    let count = |t: &Track| {
        t.steps()
            .iter()
            .filter_map(|s| hit_key(s.t, &s.kind))
            .filter(|k| shared.contains(k))
            .count()
    };
    // The most shared hits; ties go to the longer reach, then the lower id.
    let best = tracks
        .iter()
        .filter(|t| t.is_confirmed())
        .map(|t| (count(t), t))
        .filter(|(n, _)| *n >= backward.min_shared_hits)
        .max_by(|(na, a), (nb, b)| {
            na.cmp(nb)
                .then(a.last_hit().cmp(&b.last_hit()))
                .then(b.id().cmp(&a.id()))
        });
    let Some((_, track)) = best else {
        return Ok(Vec::new());
    };
    let points = picker.points(track, smooth)?;
    // In mirrored time, from the trajectory's start on: up to the last hit before a gap.
    let mirrored_start = mirror(start, reference);
    let mut last_hit = mirrored_start;
    let mut keep = 0;
    for (i, p) in points.iter().enumerate() {
        if p.t <= mirrored_start || p.kind == crate::track::PointKind::Miss {
            continue;
        }
        if p.t.secs_since(last_hit) > backward.max_gap_s {
            break;
        }
        last_hit = p.t;
        keep = i + 1;
    }
    let mut before: Vec<TrackPoint> = points
        .iter()
        .take(keep)
        .filter(|p| p.t > mirrored_start)
        .map(|p| unmirror(p, reference))
        .collect();
    before.reverse();
    Ok(before)
}
