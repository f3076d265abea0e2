//! Choosing THE output track (the UAV) among all tracks, and stitching compatible,
//! non-overlapping confirmed fragments of it into one trajectory.
//!
//! * [`best_track`]: among confirmed tracks with at least `min_hits` hits, the one with the
//!   highest track score, preferring tracks that moved at least `min_extent_m` (static
//!   clutter such as a building corner scores as well as a UAV but does not move); a
//!   radar-only track that stays within a share of its range (a fixed reflector seen through
//!   the radar's angle noise, [`SelectionConfig::is_still_radar`]) gives way to the best
//!   track a lidar saw that moved by that share of its own range, else to the best radar-only
//!   track of at least [`SelectionConfig::radar_moving_rival_min_hits`] hits over at least
//!   [`SelectionConfig::radar_moving_rival_min_s`] that did (moving by that share, or by a
//!   significant drift of its measured range, [`SelectionConfig::radar_trend_t`]), else, when
//!   it lies low ([`SelectionConfig::airborne_min_z_m`]), to the best such still radar-only
//!   track higher up; a low one that none of these stands against is no pick at all where
//!   [`SelectionConfig::low_still_radar_is_no_pick`] says so; any low still pick (neither
//!   spread nor drifting in range) gives way to a sustained moving lidar track in the air,
//!   vouched for by the classifier, where
//!   [`SelectionConfig::low_still_gives_way_to_airborne_lidar`] says so.
//! * [`stitch`]: from a seed track, repeatedly joins the confirmed fragment that starts after
//!   the chain's last hit (or ends before its first step) within `max_gap_s`, whose boundary
//!   state agrees with the chain's predicted by the motion model within a chi-square gate;
//!   the closest such fragment wins. Fragments that overlap in time are joined too when only
//!   their parts unsupported by the anchor sensors (the lidars by default) overlap: the
//!   earlier one then ends at its last lidar hit, the later one starts at its first (a track
//!   born from a radar return elsewhere that took over the target keeps no wrong head). Where
//!   the gate refuses, [`StitchConfig::reach_mps`] may still join two lidar-bounded fragments
//!   of like score that a UAV's speed connects (a sharp climb or turn leaves the gate).

use nalgebra::Cholesky;
use serde::{Deserialize, Serialize};

use std::sync::Arc;

use crate::config::{SelectionConfig, StitchConfig};
use crate::error::TrackError;
use crate::models::{symmetrise, GaussianState, SensorSet};
use crate::predictor::Predictor;
use crate::smoother::{RtsSmoother, Smoother};
use crate::track::{StepKind, Track, TrackId, TrackPoint, TrackStep};

/// The best track by the rule above; ties go to the lower id. Tracks deleted as duplicates
/// ([`crate::DeleteReason::Merged`]) are never picked: their survivor stands for them. `None` when
/// no confirmed track has enough hits, or when the only candidate is a low still radar-only
/// track and [`SelectionConfig::low_still_radar_is_no_pick`] is set.
pub fn best_track<'a, I>(tracks: I, selection: &SelectionConfig) -> Option<&'a Track>
where
    I: IntoIterator<Item = &'a Track>,
{
    let mut best_moving: Option<&Track> = None;
    let mut best_any: Option<&Track> = None;
    let mut best_lidar_moving: Option<&Track> = None;
    let mut best_radar_moving: Option<&Track> = None;
    let mut best_airborne_still: Option<&Track> = None;
    let mut best_airborne_lidar: Option<&Track> = None;
    let better = |cand: &Track, cur: Option<&Track>| match cur {
        None => true,
        Some(c) => cand.score() > c.score() || (cand.score() == c.score() && cand.id() < c.id()),
    };
    for t in tracks {
        if !selection.eligible(t) {
            continue;
        }
        if better(t, best_any) {
            best_any = Some(t);
        }
        if selection.airborne_min_z_m > 0.0
            && selection.is_still_radar(t)
            && selection.sustained(t)
            && selection.airborne(t)
            && better(t, best_airborne_still)
        {
            best_airborne_still = Some(t);
        }
        if !selection.is_static(t) {
            if better(t, best_moving) {
                best_moving = Some(t);
            }
            if selection.lidar_moves(t) && better(t, best_lidar_moving) {
                best_lidar_moving = Some(t);
            }
            if (selection.low_still_gives_way_to_airborne_lidar
                || selection.low_short_gives_way_ratio > 0.0)
                && selection.lidar_moves(t)
                && selection.airborne(t)
                && t.hit_span_s() >= selection.radar_moving_rival_min_s
                && selection.vouched_lidar_hits(t) >= selection.radar_moving_rival_min_hits as usize
                && better(t, best_airborne_lidar)
            {
                best_airborne_lidar = Some(t);
            }
            if selection.radar_moving_rival_min_hits > 0
                && !crate::config::has_lidar_hits(t)
                && selection.sustained(t)
                && selection.radar_moves(t)
                && better(t, best_radar_moving)
            {
                best_radar_moving = Some(t);
            }
        }
    }
    match best_moving.or(best_any) {
        Some(t) if selection.is_still_radar(t) => {
            let low = selection.low(t);
            let rival = best_lidar_moving.or(best_radar_moving).or(if low {
                best_airborne_still
            } else {
                None
            });
            if low && selection.low_still_radar_is_no_pick {
                rival
            } else {
                rival.or(Some(t))
            }
        }
        Some(t)
            if selection.low_still_gives_way_to_airborne_lidar
                && !selection.radar_moves(t)
                && selection.low(t) =>
        {
            best_airborne_lidar.or(Some(t))
        }
        Some(t) if selection.low_short_gives_way_ratio > 0.0 && selection.low(t) => {
            match best_airborne_lidar {
                Some(a)
                    if a.hit_span_s() >= selection.low_short_gives_way_ratio * t.hit_span_s() =>
                {
                    Some(a)
                }
                _ => Some(t),
            }
        }
        other => other,
    }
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
    model: &dyn Predictor,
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

/// The parts of a fragment that stitching uses: step indices of its last hit and of its first
/// and last supported hit (by an anchor sensor; first step and last hit without any).
#[derive(Debug, Clone, Copy)]
struct Span {
    core_first: usize,
    core_last: usize,
    last_hit: usize,
}

fn span(t: &Track, anchors: SensorSet) -> Option<Span> {
    let last_hit = t.last_hit_index()?;
    let anchored =
        |s: &TrackStep| matches!(s.kind, StepKind::Hit { sensor, .. } if anchors.contains(sensor));
    Some(
        match (
            t.steps().iter().position(anchored),
            t.steps().iter().rposition(anchored),
        ) {
            (Some(a), Some(b)) => Span {
                core_first: a,
                core_last: b,
                last_hit,
            },
            _ => Span {
                core_first: 0,
                core_last: last_hit,
                last_hit,
            },
        },
    )
}

/// A possible join of `a` (earlier) and `b` (later): squared boundary distance, last step of
/// `a` and first step of `b` used.
#[derive(Debug, Clone, Copy)]
struct Join {
    d2: f64,
    a_to: usize,
    b_from: usize,
}

/// `a` then `b`: end to end when `b` starts after `a`'s last hit, else (or when that fails the
/// gate) supported span to supported span when those do not overlap.
fn join(
    model: &dyn Predictor,
    cfg: &StitchConfig,
    a: (&Track, Span),
    b: (&Track, Span),
) -> Option<Join> {
    let try_join = |a_to: usize, b_from: usize| -> Option<Join> {
        let end = &a.0.steps().get(a_to)?.filtered;
        let first = &b.0.steps().get(b_from)?.filtered;
        let gap_s = first.t.secs_since(end.t);
        if first.t <= end.t || gap_s > cfg.max_gap_s {
            return None;
        }
        let apart = (first.position() - end.position()).norm();
        if cfg.max_speed_mps > 0.0 && apart > cfg.max_speed_mps * gap_s + cfg.max_speed_margin_m {
            return None;
        }
        let d2 = boundary_distance(model, end, first)?;
        let within_reach = || {
            let lidar = |t: &Track, i: usize| {
                t.steps().get(i).is_some_and(
                    |s| matches!(s.kind, StepKind::Hit { sensor, .. } if sensor.is_lidar()),
                )
            };
            let (sa, sb) = (a.0.score().max(0.0), b.0.score().max(0.0));
            let reach = cfg.reach_mps * gap_s + cfg.reach_margin_m;
            cfg.reach_mps > 0.0
                && lidar(a.0, a_to)
                && lidar(b.0, b_from)
                && sb >= cfg.reach_min_score_ratio * sa
                && sa >= cfg.reach_min_score_ratio * sb
                && apart <= reach
        };
        (d2 <= cfg.gate || within_reach()).then_some(Join { d2, a_to, b_from })
    };
    try_join(a.1.last_hit, 0).or_else(|| {
        let (a_to, b_from) = (a.1.core_last, b.1.core_first);
        if a_to == a.1.last_hit && b_from == 0 {
            None
        } else {
            try_join(a_to, b_from)
        }
    })
}

/// One fragment of a chain: track index and the steps used.
#[derive(Debug, Clone, Copy)]
struct Piece {
    track: usize,
    from: usize,
    to: usize,
}

/// Joins compatible fragments around `seed` (see the module doc). Fragments are points up to
/// their last hit, smoothed by `smoother` when given.
///
/// A fragment may also be joined to one it overlaps in time when only their unsupported parts
/// overlap (see [`StitchConfig::anchor_sensors`]): e.g. a track born from a radar return
/// elsewhere that then took over the target, after the target's lidar-supported track was
/// pulled away. The earlier fragment is then cut after its last supported hit and the later
/// one starts at its first supported hit.
pub fn stitch(
    tracks: &[Track],
    seed: TrackId,
    model: &dyn Predictor,
    cfg: &StitchConfig,
    smoother: Option<&dyn Smoother>,
) -> Result<Stitched, TrackError> {
    let seed_idx = tracks
        .iter()
        .position(|t| t.id() == seed)
        .ok_or(TrackError::BadHistory("seed track not found"))?;
    let spans: Vec<Option<Span>> = tracks.iter().map(|t| span(t, cfg.anchor_sensors)).collect();
    let usable = |i: usize| tracks[i].is_confirmed() && spans[i].is_some();
    let seed_span = spans[seed_idx].ok_or(TrackError::BadHistory("seed track without hit"))?;
    let mut used = vec![false; tracks.len()];
    used[seed_idx] = true;
    let mut chain = std::collections::VecDeque::from([Piece {
        track: seed_idx,
        from: 0,
        to: seed_span.last_hit,
    }]);

    // Forward.
    while let Some(&last) = chain.back() {
        let Some(ls) = spans[last.track] else { break };
        let mut best: Option<(Join, usize)> = None;
        for (i, c) in tracks.iter().enumerate() {
            if used[i] || !usable(i) {
                continue;
            }
            let Some(cs) = spans[i] else { continue };
            let Some(j) = join(model, cfg, (&tracks[last.track], ls), (c, cs)) else {
                continue;
            };
            let key = (j.d2, c.start_time(), c.id());
            let better = match &best {
                None => true,
                Some((bj, bi)) => {
                    let b = &tracks[*bi];
                    key < (bj.d2, b.start_time(), b.id())
                }
            };
            if better {
                best = Some((j, i));
            }
        }
        match best {
            Some((j, i)) => {
                used[i] = true;
                if let Some(l) = chain.back_mut() {
                    l.to = j.a_to.min(l.to);
                }
                chain.push_back(Piece {
                    track: i,
                    from: j.b_from,
                    to: spans[i].map_or(0, |s| s.last_hit),
                });
            }
            None => break,
        }
    }
    // Backward.
    while let Some(&first) = chain.front() {
        let Some(fs) = spans[first.track] else { break };
        let mut best: Option<(Join, usize)> = None;
        for (i, c) in tracks.iter().enumerate() {
            if used[i] || !usable(i) {
                continue;
            }
            let Some(cs) = spans[i] else { continue };
            let Some(j) = join(model, cfg, (c, cs), (&tracks[first.track], fs)) else {
                continue;
            };
            let better = match &best {
                None => true,
                Some((bj, bi)) => (j.d2, c.id()) < (bj.d2, tracks[*bi].id()),
            };
            if better {
                best = Some((j, i));
            }
        }
        match best {
            // The first piece keeps its end: it can only have been cut by a later join,
            // and b_from never passes the supported span.
            Some((j, i)) if j.b_from <= first.to => {
                used[i] = true;
                if let Some(f) = chain.front_mut() {
                    f.from = j.b_from.max(f.from);
                }
                chain.push_front(Piece {
                    track: i,
                    from: 0,
                    to: j.a_to,
                });
            }
            _ => break,
        }
    }

    let mut points = Vec::new();
    let mut track_ids = Vec::with_capacity(chain.len());
    for piece in &chain {
        let t = &tracks[piece.track];
        track_ids.push(t.id());
        let steps = t
            .steps()
            .get(piece.from..=piece.to)
            .ok_or(TrackError::BadHistory("stitch piece out of range"))?;
        match smoother {
            Some(sm) => points.extend(sm.smooth_points(steps)?),
            None => points.extend(steps.iter().map(TrackPoint::from_step)),
        }
    }
    Ok(Stitched { track_ids, points })
}

/// Picks and assembles the UAV's trajectory from a tracker's tracks, with the tracker's own
/// predictor (see [`crate::Tracker::picker`]): the best track (by `selection`) stitched with
/// its compatible fragments (by `stitching`), RTS-smoothed on request.
#[derive(Clone)]
pub struct TrajectoryPicker {
    predictor: Arc<dyn Predictor>,
    pub selection: SelectionConfig,
    pub stitching: StitchConfig,
}

impl std::fmt::Debug for TrajectoryPicker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrajectoryPicker")
            .field("selection", &self.selection)
            .field("stitching", &self.stitching)
            .finish_non_exhaustive()
    }
}

impl TrajectoryPicker {
    pub fn new(
        predictor: Arc<dyn Predictor>,
        selection: SelectionConfig,
        stitching: StitchConfig,
    ) -> Self {
        Self {
            predictor,
            selection,
            stitching,
        }
    }

    /// The best track among `tracks` (see [`best_track`]).
    pub fn best_track<'a>(&self, tracks: &'a [Track]) -> Option<&'a Track> {
        best_track(tracks, &self.selection)
    }

    /// The UAV's trajectory, RTS-smoothed when `smooth`; `None` without a best track.
    pub fn trajectory(
        &self,
        tracks: &[Track],
        smooth: bool,
    ) -> Result<Option<Stitched>, TrackError> {
        match self.best_track(tracks) {
            Some(best) => self.trajectory_from(tracks, best.id(), smooth).map(Some),
            None => Ok(None),
        }
    }

    /// The trajectory stitched around `seed` (picked by some other rule, e.g. a learned judge),
    /// RTS-smoothed when `smooth`.
    pub fn trajectory_from(
        &self,
        tracks: &[Track],
        seed: TrackId,
        smooth: bool,
    ) -> Result<Stitched, TrackError> {
        let rts = RtsSmoother::new(Arc::clone(&self.predictor));
        let smoother: Option<&dyn Smoother> = if smooth { Some(&rts) } else { None };
        stitch(
            tracks,
            seed,
            self.predictor.as_ref(),
            &self.stitching,
            smoother,
        )
    }

    /// `track`'s points up to its last hit, RTS-smoothed when `smooth` (empty without a hit).
    pub fn points(&self, track: &Track, smooth: bool) -> Result<Vec<TrackPoint>, TrackError> {
        let steps = track.steps_until_last_hit();
        if smooth {
            RtsSmoother::new(Arc::clone(&self.predictor)).smooth_points(steps)
        } else {
            Ok(steps.iter().map(TrackPoint::from_step).collect())
        }
    }

    /// Whether `track` may be picked at all ([`SelectionConfig::eligible`]).
    pub fn eligible(&self, track: &Track) -> bool {
        self.selection.eligible(track)
    }
}
