//! The `TrackMerger` concept: track coalescence. Two live tracks that follow the same object
//! (a duplicate born from a stray return that then drifted onto the target, or a split) share
//! the target's detections between them, both collect misses, and the better one can die of
//! coasting while the duplicate survives. After every scan the merger looks for such pairs and
//! names the duplicate to delete ([`crate::DeleteReason::Merged`]).
//!
//! [`CoalescenceMerger`] (the default) calls a pair *coincident* in a scan when, both predicted
//! to the scan time,
//!
//! * the squared Mahalanobis distance of their position difference with the summed position
//!   covariances is at most `gate` (3 degrees of freedom), and
//! * their Euclidean distance is at most `max_distance_m`, and
//! * both were hit within the last `max_since_hit_s` seconds (a coasting track's inflated
//!   covariance would pass any Mahalanobis gate; a track that lost its object is left to the
//!   deleter, not merged).
//!
//! Only scans in which at least one of the two tracks was hit count: a coincident counted
//! scan extends the pair's streak, a non-coincident one resets it. A streak of
//! `consecutive_scans` merges the pair. Targets that merely cross pass each other within a
//! scan or two and keep their identities.
//!
//! The survivor is the track with the longer confirmed history: confirmed before tentative,
//! then the earlier confirmation time, then the earlier birth, then more hits, then the higher
//! score, then the lower id.
//!
//! Cost: candidates are the live tracks (only the confirmed ones with `only_confirmed`),
//! sorted by predicted `x`; a pair is only tested when `x` differs by at most
//! `max_distance_m`, so the work is `O(C log C + close pairs)`.

use std::cmp::Ordering;

use mmuav_core::Timestamp;
use nalgebra::Cholesky;
use serde::{Deserialize, Serialize};

use crate::models::{symmetrise, GaussianState};
use crate::predictor::Predictor;
use crate::track::{Track, TrackId};

/// Track coalescence settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MergeConfig {
    /// Off: tracks are never merged.
    pub enabled: bool,
    /// Chi-square gate (3 dof) on the position difference with summed position covariances.
    pub gate: f64,
    /// Largest Euclidean distance between the two positions, metres.
    pub max_distance_m: f64,
    /// Coincident counted scans in a row needed to merge.
    pub consecutive_scans: u32,
    /// Both tracks must have been hit within this many seconds of the scan.
    pub max_since_hit_s: f64,
    /// Only confirmed tracks take part (tentative ones are cheap to leave to M-of-N).
    pub only_confirmed: bool,
}

impl Default for MergeConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            gate: 11.34,
            max_distance_m: 1.0,
            consecutive_scans: 3,
            max_since_hit_s: 0.3,
            only_confirmed: true,
        }
    }
}

impl MergeConfig {
    /// Merging switched off.
    pub fn disabled() -> Self {
        Self {
            enabled: false,
            ..Self::default()
        }
    }

    pub(crate) fn validate(&self) -> Result<(), String> {
        if !(self.gate.is_finite() && self.gate > 0.0) {
            return Err("merging.gate must be finite and > 0".into());
        }
        if !(self.max_distance_m.is_finite() && self.max_distance_m > 0.0) {
            return Err("merging.max_distance_m must be finite and > 0".into());
        }
        if self.consecutive_scans == 0 {
            return Err("merging.consecutive_scans must be >= 1".into());
        }
        if !(self.max_since_hit_s.is_finite() && self.max_since_hit_s >= 0.0) {
            return Err("merging.max_since_hit_s must be finite and >= 0".into());
        }
        Ok(())
    }
}

/// One merge decided by a [`TrackMerger`]: `absorbed` is deleted in favour of `survivor`
/// (indices into the slice handed to [`TrackMerger::merge`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Merge {
    pub absorbed: usize,
    pub survivor: usize,
}

/// Finds duplicate tracks after each scan.
pub trait TrackMerger: Send {
    /// `live` are the tracks alive after the scan's updates (deleted ones may be among them
    /// and must be ignored), in order of id; the scan's detections lie in
    /// `scan_start..=scan_end`. Writes the merges into `out` (cleared first); a track takes
    /// part in at most one merge per scan.
    fn merge(
        &mut self,
        live: &[Track],
        predictor: &dyn Predictor,
        scan_start: Timestamp,
        scan_end: Timestamp,
        out: &mut Vec<Merge>,
    );
}

/// The default merger (see the module doc).
#[derive(Debug, Clone, Default)]
pub struct CoalescenceMerger {
    pub config: MergeConfig,
    /// Current streaks, sorted by pair (lower id first).
    streaks: Vec<(TrackId, TrackId, u32)>,
    next: Vec<(TrackId, TrackId, u32)>,
    cand: Vec<(f64, usize, GaussianState)>,
    ready: Vec<(u32, usize, usize)>,
    taken: Vec<bool>,
}

impl CoalescenceMerger {
    pub fn new(config: MergeConfig) -> Self {
        Self {
            config,
            ..Self::default()
        }
    }

    fn streak(&self, a: TrackId, b: TrackId) -> u32 {
        self.streaks
            .binary_search_by(|(x, y, _)| (*x, *y).cmp(&(a, b)))
            .map_or(0, |i| self.streaks[i].2)
    }
}

/// Squared Mahalanobis distance and Euclidean distance of two positions.
fn pair_distance(a: &GaussianState, b: &GaussianState) -> Option<(f64, f64)> {
    let r = a.position() - b.position();
    let s = symmetrise(&(a.position_covariance() + b.position_covariance()));
    let chol = Cholesky::new(s)?;
    let d2 = r.dot(&chol.solve(&r));
    d2.is_finite().then_some((d2, r.norm()))
}

/// `Less` when `a` should survive a merge with `b` (see the module doc).
pub fn survivor_order(a: &Track, b: &Track) -> Ordering {
    b.is_confirmed()
        .cmp(&a.is_confirmed())
        .then_with(|| match (a.confirmed_at(), b.confirmed_at()) {
            (Some(x), Some(y)) => x.cmp(&y),
            _ => Ordering::Equal,
        })
        .then_with(|| a.start_time().cmp(&b.start_time()))
        .then_with(|| b.hits().cmp(&a.hits()))
        .then_with(|| b.score().total_cmp(&a.score()))
        .then_with(|| a.id().cmp(&b.id()))
}

impl TrackMerger for CoalescenceMerger {
    fn merge(
        &mut self,
        live: &[Track],
        predictor: &dyn Predictor,
        scan_start: Timestamp,
        scan_end: Timestamp,
        out: &mut Vec<Merge>,
    ) {
        out.clear();
        let cfg = self.config;
        if !cfg.enabled {
            self.streaks.clear();
            return;
        }
        self.cand.clear();
        for (i, t) in live.iter().enumerate() {
            if !t.is_alive() || (cfg.only_confirmed && !t.is_confirmed()) {
                continue;
            }
            if scan_end.secs_since(t.last_hit()) > cfg.max_since_hit_s {
                continue;
            }
            let Some(state) = t.state() else { continue };
            let p = predictor.predict(state, scan_end);
            let x = p.mean[0];
            if x.is_finite() {
                self.cand.push((x, i, p));
            }
        }
        self.cand
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));

        self.next.clear();
        let mut ready = std::mem::take(&mut self.ready);
        ready.clear();
        for ai in 0..self.cand.len() {
            let (xa, ia, ref pa) = self.cand[ai];
            for (xb, ib, pb) in &self.cand[ai + 1..] {
                if xb - xa > cfg.max_distance_m {
                    break;
                }
                let (ta, tb) = (&live[ia], &live[*ib]);
                let hit_now = ta.last_hit() >= scan_start || tb.last_hit() >= scan_start;
                let (lo, hi) = if ta.id() < tb.id() {
                    (ta.id(), tb.id())
                } else {
                    (tb.id(), ta.id())
                };
                let old = self.streak(lo, hi);
                let close = pair_distance(pa, pb)
                    .is_some_and(|(d2, d)| d2 <= cfg.gate && d <= cfg.max_distance_m);
                let n = match (close, hit_now) {
                    (true, true) => old + 1,
                    (true, false) => old,
                    (false, _) => 0,
                };
                if n > 0 {
                    self.next.push((lo, hi, n));
                }
                if n >= cfg.consecutive_scans {
                    ready.push((n, ia, *ib));
                }
            }
        }
        self.next.sort_unstable_by_key(|&(a, b, _)| (a, b));
        std::mem::swap(&mut self.streaks, &mut self.next);

        // Longest streaks first, then by ids: deterministic.
        ready.sort_unstable_by(|a, b| {
            b.0.cmp(&a.0)
                .then_with(|| {
                    live[a.1]
                        .id()
                        .min(live[a.2].id())
                        .cmp(&live[b.1].id().min(live[b.2].id()))
                })
                .then_with(|| {
                    live[a.1]
                        .id()
                        .max(live[a.2].id())
                        .cmp(&live[b.1].id().max(live[b.2].id()))
                })
        });
        self.taken.clear();
        self.taken.resize(live.len(), false);
        for &(_, i, j) in &ready {
            if self.taken[i] || self.taken[j] {
                continue;
            }
            let (survivor, absorbed) = match survivor_order(&live[i], &live[j]) {
                Ordering::Greater => (j, i),
                _ => (i, j),
            };
            // One merge per track and scan: the survivor may absorb another one next scan.
            self.taken[absorbed] = true;
            self.taken[survivor] = true;
            out.push(Merge { absorbed, survivor });
        }
        self.ready = ready;
        if !out.is_empty() {
            let gone: Vec<TrackId> = out.iter().map(|m| live[m.absorbed].id()).collect();
            self.streaks
                .retain(|(a, b, _)| !gone.contains(a) && !gone.contains(b));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::{StateMatrix, StateVector};
    use crate::predictor::KalmanPredictor;
    use crate::track::{StepKind, TrackStep};
    use mmuav_core::{Point, Sensor};

    fn step(t_us: i64, x: f64, hit: bool) -> TrackStep {
        let mut mean = StateVector::zeros();
        mean[0] = x;
        let t = Timestamp::from_micros(t_us);
        let state = GaussianState::new(t, mean, StateMatrix::identity() * 0.01);
        TrackStep {
            t,
            kind: if hit {
                StepKind::Hit {
                    sensor: Sensor::Lidar360,
                    measurement: Point::new(x, 0.0, 0.0),
                    detection_score: 1.0,
                    mahalanobis_sq: 0.0,
                }
            } else {
                StepKind::Miss
            },
            predicted: None,
            filtered: state,
        }
    }

    fn rebuilt(id: TrackId, steps: Vec<TrackStep>, score: f64, confirmed_at: i64) -> Track {
        Track::from_history(
            id,
            steps,
            score,
            Some(Timestamp::from_micros(confirmed_at)),
            None,
        )
        .unwrap()
    }

    /// A confirmed track born at `born_us` at `x`.
    fn track(id: u64, born_us: i64, x: f64) -> Track {
        rebuilt(TrackId(id), vec![step(born_us, x, true)], 0.0, born_us)
    }

    /// Moves the track to `x` with a hit at `t_us`.
    fn hit(t: &mut Track, t_us: i64, x: f64) {
        let mut steps = t.steps().to_vec();
        steps.push(step(t_us, x, true));
        let born = t.confirmed_at().map_or(0, |c| c.micros());
        *t = rebuilt(t.id(), steps, t.score(), born);
    }

    #[test]
    fn merges_after_k_coincident_scans_into_the_older_track() {
        let p = KalmanPredictor::new(1.0);
        let mut m = CoalescenceMerger::new(MergeConfig::default());
        let mut live = vec![track(0, 0, 0.0), track(1, 50_000, 5.0)];
        let mut out = Vec::new();
        // Apart, then coincident: the third coincident scan merges 1 into 0.
        let xs = [(5.0, 0), (0.05, 0), (0.02, 0), (0.03, 1)];
        for (k, (x1, n)) in xs.iter().enumerate() {
            let t = 100_000 * (k as i64 + 1);
            hit(&mut live[0], t, 0.0);
            hit(&mut live[1], t, *x1);
            let ts = Timestamp::from_micros(t);
            m.merge(&live, &p, ts, ts, &mut out);
            assert_eq!(out.len(), *n, "scan {k}");
        }
        assert_eq!(
            out[0],
            Merge {
                absorbed: 1,
                survivor: 0
            }
        );
    }

    #[test]
    fn a_short_crossing_is_no_merge_and_coasting_tracks_are_skipped() {
        let p = KalmanPredictor::new(1.0);
        let mut m = CoalescenceMerger::new(MergeConfig::default());
        let mut live = vec![track(0, 0, 0.0), track(1, 0, 5.0)];
        let mut out = Vec::new();
        // Two coincident scans, one apart, two coincident: never three in a row.
        for (k, x1) in [0.0, 0.01, 3.0, 0.0, 0.01, 3.0].iter().enumerate() {
            let t = 100_000 * (k as i64 + 1);
            hit(&mut live[0], t, 0.0);
            hit(&mut live[1], t, *x1);
            let ts = Timestamp::from_micros(t);
            m.merge(&live, &p, ts, ts, &mut out);
            assert!(out.is_empty(), "scan {k}");
        }
        // A track without a hit for longer than max_since_hit_s is not merged, even on top
        // of another.
        live[1] = rebuilt(
            TrackId(1),
            vec![step(300_000, 5.0, true), step(700_000, 0.0, false)],
            0.0,
            0,
        );
        for k in 7..12 {
            let t = 100_000 * k;
            hit(&mut live[0], t, 0.0);
            let ts = Timestamp::from_micros(t);
            m.merge(&live, &p, ts, ts, &mut out);
            assert!(out.is_empty(), "scan {k}");
        }
        // Disabled: nothing.
        let mut off = CoalescenceMerger::new(MergeConfig::disabled());
        let ts = Timestamp::from_micros(100_000 * 12);
        off.merge(&live, &p, ts, ts, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn survivor_is_the_longer_confirmed_history() {
        let a = track(3, 0, 0.0);
        let b_steps = (0..50).map(|k| step(100_000 + k, 0.0, true)).collect();
        let b = rebuilt(TrackId(1), b_steps, 1e3, 100_000);
        assert_eq!(b.hits(), 50);
        // Confirmed earlier wins over more hits, higher score and lower id.
        assert_eq!(survivor_order(&a, &b), Ordering::Less);
        let c = Track::from_history(a.id(), a.steps().to_vec(), a.score(), None, None).unwrap();
        assert!(!c.is_confirmed());
        assert_eq!(survivor_order(&c, &b), Ordering::Greater);
    }
}
