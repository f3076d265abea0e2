//! Choosing THE output track (the UAV) among all tracks, and stitching compatible,
//! non-overlapping confirmed fragments of it into one trajectory.
//!
//! * [`best_track`]: among confirmed tracks with at least `min_hits` hits, the one with the
//!   highest track score, preferring tracks that moved at least `min_extent_m` (static
//!   clutter such as a building corner scores as well as a UAV but does not move).
//! * [`stitch`]: from a seed track, repeatedly joins the confirmed fragment that starts after
//!   the chain's last hit (or ends before its first step) within `max_gap_s`, whose boundary
//!   state agrees with the chain's predicted by the motion model within a chi-square gate;
//!   the closest such fragment wins.

use nalgebra::Cholesky;
use serde::{Deserialize, Serialize};

use crate::config::{SelectionConfig, StitchConfig, TrackerConfig};
use crate::error::TrackError;
use crate::models::{symmetrise, ConstantVelocity, GaussianState};
use crate::smoother::{RtsSmoother, Smoother};
use crate::track::{Track, TrackId, TrackPoint};

/// The best track by the rule above; ties go to the lower id. `None` when no confirmed track
/// has enough hits.
pub fn best_track<'a, I>(tracks: I, selection: &SelectionConfig) -> Option<&'a Track>
where
    I: IntoIterator<Item = &'a Track>,
{
    let mut best_moving: Option<&Track> = None;
    let mut best_any: Option<&Track> = None;
    let better = |cand: &Track, cur: Option<&Track>| match cur {
        None => true,
        Some(c) => cand.score > c.score || (cand.score == c.score && cand.id < c.id),
    };
    for t in tracks {
        if !t.confirmed || t.hits < selection.min_hits || t.score.is_nan() {
            continue;
        }
        if better(t, best_any) {
            best_any = Some(t);
        }
        if t.extent() >= selection.min_extent_m && better(t, best_moving) {
            best_moving = Some(t);
        }
    }
    best_moving.or(best_any)
}

/// A trajectory made of one or more track fragments.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stitched {
    /// The fragments, in time order.
    pub track_ids: Vec<TrackId>,
    /// Their points up to each fragment's last hit, in time order.
    pub points: Vec<TrackPoint>,
}

/// Squared Mahalanobis distance between the positions of `earlier` predicted to the time of
/// `later` and `later`, with both covariances summed. `None` if not computable.
fn boundary_distance(
    model: &ConstantVelocity,
    earlier: &GaussianState,
    later: &GaussianState,
) -> Option<f64> {
    let p = model.predict(earlier, later.t);
    let r = later.position() - p.position();
    let s = symmetrise(&(p.position_covariance() + later.position_covariance()));
    let chol = Cholesky::new(s)?;
    let d2 = r.dot(&chol.solve(&r));
    d2.is_finite().then_some(d2)
}

fn last_hit_state(t: &Track) -> Option<&GaussianState> {
    t.last_hit_index()
        .and_then(|i| t.steps.get(i))
        .map(|s| &s.filtered)
}

/// Joins compatible fragments around `seed` (see the module doc). Fragments are points up to
/// their last hit, smoothed by `smoother` when given.
pub fn stitch(
    tracks: &[Track],
    seed: TrackId,
    model: &ConstantVelocity,
    cfg: &StitchConfig,
    smoother: Option<&dyn Smoother>,
) -> Result<Stitched, TrackError> {
    let seed_idx = tracks
        .iter()
        .position(|t| t.id == seed)
        .ok_or(TrackError::BadHistory("seed track not found"))?;
    let usable = |t: &Track| t.confirmed && t.last_hit_index().is_some();
    let mut used = vec![false; tracks.len()];
    used[seed_idx] = true;
    let mut chain = std::collections::VecDeque::from([seed_idx]);

    // Forward.
    while let Some(&last) = chain.back() {
        let Some(end) = last_hit_state(&tracks[last]) else {
            break;
        };
        let mut best: Option<(f64, usize)> = None;
        for (i, c) in tracks.iter().enumerate() {
            if used[i] || !usable(c) {
                continue;
            }
            let Some(first) = c.steps.first().map(|s| &s.filtered) else {
                continue;
            };
            if first.t <= end.t || first.t.secs_since(end.t) > cfg.max_gap_s {
                continue;
            }
            if let Some(d2) = boundary_distance(model, end, first) {
                let key = (d2, first.t, c.id);
                let better = match best {
                    None => true,
                    Some((bd, bi)) => {
                        let b = &tracks[bi];
                        key < (bd, b.start_time().unwrap_or(first.t), b.id)
                    }
                };
                if d2 <= cfg.gate && better {
                    best = Some((d2, i));
                }
            }
        }
        match best {
            Some((_, i)) => {
                used[i] = true;
                chain.push_back(i);
            }
            None => break,
        }
    }
    // Backward.
    while let Some(&first_idx) = chain.front() {
        let Some(start) = tracks[first_idx].steps.first().map(|s| &s.filtered) else {
            break;
        };
        let mut best: Option<(f64, usize)> = None;
        for (i, c) in tracks.iter().enumerate() {
            if used[i] || !usable(c) {
                continue;
            }
            let Some(end) = last_hit_state(c) else {
                continue;
            };
            if end.t >= start.t || start.t.secs_since(end.t) > cfg.max_gap_s {
                continue;
            }
            if let Some(d2) = boundary_distance(model, end, start) {
                let better = match best {
                    None => true,
                    Some((bd, bi)) => (d2, c.id) < (bd, tracks[bi].id),
                };
                if d2 <= cfg.gate && better {
                    best = Some((d2, i));
                }
            }
        }
        match best {
            Some((_, i)) => {
                used[i] = true;
                chain.push_front(i);
            }
            None => break,
        }
    }

    let mut points = Vec::new();
    let mut track_ids = Vec::with_capacity(chain.len());
    for &i in &chain {
        let t = &tracks[i];
        track_ids.push(t.id);
        let n = t.last_hit_index().map_or(0, |k| k + 1);
        match smoother {
            Some(sm) => {
                let mut p = t.smoothed_points(sm)?;
                p.truncate(n);
                points.extend(p);
            }
            None => points.extend(t.points_until_last_hit()),
        }
    }
    Ok(Stitched { track_ids, points })
}

/// The UAV's trajectory: the best track (by `config.selection`) stitched with its compatible
/// fragments (by `config.stitching`), RTS-smoothed when `smooth`. `None` without a best track.
pub fn best_trajectory(
    tracks: &[Track],
    config: &TrackerConfig,
    smooth: bool,
) -> Result<Option<Stitched>, TrackError> {
    let Some(best) = best_track(tracks, &config.selection) else {
        return Ok(None);
    };
    let model = ConstantVelocity::new(config.process_noise_q);
    let rts = RtsSmoother::new(config.process_noise_q);
    let smoother: Option<&dyn Smoother> = if smooth { Some(&rts) } else { None };
    stitch(tracks, best.id, &model, &config.stitching, smoother).map(Some)
}
