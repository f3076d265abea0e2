//! The `DataAssociator` concept: chooses at most one detection per track and at most one track
//! per detection from the gated hypotheses.
//!
//! * [`GnnAssociator`] is global nearest neighbour: the assignment of minimum total cost, where
//!   leaving a track unassigned costs the hypothesiser's miss cost, solved exactly with the
//!   Hungarian algorithm on each connected cluster of tracks and detections (clusters are
//!   independent, so this is exact and keeps the matrices small when clutter is far from the
//!   tracks).
//! * [`GreedyAssociator`] is Stone Soup's `NearestNeighbour`: the cheapest remaining pair
//!   first, as long as it is cheaper than a miss. Cheaper, not optimal: where two tracks
//!   compete for a detection, the first one to claim it keeps it.
//!
//! The GNN's cost is bounded: a cluster whose dense cost table would exceed
//! [`GnnAssociator::max_cells`] cells (tracks x (detections + tracks)) is assigned greedily
//! instead, and counted ([`DataAssociator::fallbacks`]). Real scenes never come near the
//! bound; a hostile input (thousands of coincident returns repeated frame after frame) made
//! one cluster of ~9,500 tracks and detections, a 1.4 GB table and seconds of Hungarian.

use mmuav_core::disjoint;

use crate::error::TrackError;
use crate::hungarian::Hungarian;
use crate::hypothesiser::Hypothesis;

/// Picks hypotheses (Stone Soup's `DataAssociator`).
pub trait DataAssociator: Send {
    /// `hypotheses` may be in any order, but each (track, detection) pair at most once.
    /// Writes into `out` (resized to `n_tracks`) the index into `hypotheses` chosen for each
    /// track, or `None` when the track is left without detection. A miss costs `miss_cost`.
    fn associate(
        &mut self,
        n_tracks: usize,
        n_detections: usize,
        hypotheses: &[Hypothesis],
        miss_cost: f64,
        out: &mut Vec<Option<usize>>,
    ) -> Result<(), TrackError>;

    /// Clusters this associator solved by a cheaper fallback than its own rule, so far.
    fn fallbacks(&self) -> u64 {
        0
    }
}

/// Greedy assignment of the hypotheses `order` indexes (sorted here by cost, then track, then
/// detection): each taken when its track and detection are both free and it costs less than a
/// miss. `taken` is indexed by detection and must be all false for the detections concerned.
fn greedy(
    hypotheses: &[Hypothesis],
    order: &mut [usize],
    miss_cost: f64,
    taken: &mut [bool],
    out: &mut [Option<usize>],
) {
    order.sort_unstable_by(|&a, &b| {
        let (x, y) = (&hypotheses[a], &hypotheses[b]);
        x.cost
            .total_cmp(&y.cost)
            .then(x.track.cmp(&y.track))
            .then(x.detection.cmp(&y.detection))
    });
    for &i in order.iter() {
        let h = &hypotheses[i];
        if h.cost < miss_cost && out[h.track].is_none() && !taken[h.detection] {
            out[h.track] = Some(i);
            taken[h.detection] = true;
        }
    }
}

/// The largest dense cost table (cells) the GNN solves exactly: 2^20 cells, 8 MB of costs,
/// a few milliseconds of Hungarian.
pub const DEFAULT_MAX_CELLS: usize = 1 << 20;

/// Global nearest neighbour by Hungarian assignment, cluster by cluster.
#[derive(Debug, Clone)]
pub struct GnnAssociator {
    /// Clusters whose cost table would have more cells are assigned greedily.
    pub max_cells: usize,
    fallbacks: u64,
    taken: Vec<bool>,
    hungarian: Hungarian,
    parent: Vec<usize>,
    order: Vec<usize>,
    track_local: Vec<usize>,
    det_local: Vec<usize>,
    tracks: Vec<usize>,
    dets: Vec<usize>,
    cost: Vec<f64>,
    solution: Vec<Option<usize>>,
    hyp_of: Vec<Option<usize>>,
    roots: Vec<usize>,
}

impl Default for GnnAssociator {
    fn default() -> Self {
        Self {
            max_cells: DEFAULT_MAX_CELLS,
            fallbacks: 0,
            taken: Vec::new(),
            hungarian: Hungarian::default(),
            parent: Vec::new(),
            order: Vec::new(),
            track_local: Vec::new(),
            det_local: Vec::new(),
            tracks: Vec::new(),
            dets: Vec::new(),
            cost: Vec::new(),
            solution: Vec::new(),
            hyp_of: Vec::new(),
            roots: Vec::new(),
        }
    }
}

impl GnnAssociator {
    pub fn new() -> Self {
        Self::default()
    }
}

impl DataAssociator for GnnAssociator {
    fn associate(
        &mut self,
        n_tracks: usize,
        n_detections: usize,
        hypotheses: &[Hypothesis],
        miss_cost: f64,
        out: &mut Vec<Option<usize>>,
    ) -> Result<(), TrackError> {
        out.clear();
        out.resize(n_tracks, None);
        if hypotheses.is_empty() {
            return Ok(());
        }
        // Union-find over nodes: tracks 0..n_tracks, detections n_tracks.. .
        let n = n_tracks + n_detections;
        self.parent.clear();
        self.parent.extend(0..n);
        for h in hypotheses {
            if h.track >= n_tracks || h.detection >= n_detections {
                return Err(TrackError::BadHistory("hypothesis index out of range"));
            }
            // Smaller root wins: deterministic.
            disjoint::union(&mut self.parent, h.track, n_tracks + h.detection);
        }
        // Hypotheses grouped by cluster root, then by track, then by detection.
        self.order.clear();
        self.order.extend(0..hypotheses.len());
        self.roots.clear();
        for h in hypotheses {
            let r = disjoint::find(&mut self.parent, h.track);
            self.roots.push(r);
        }
        let roots = &self.roots;
        self.order.sort_unstable_by_key(|&i| {
            let h = &hypotheses[i];
            (roots[i], h.track, h.detection)
        });
        self.track_local.clear();
        self.track_local.resize(n_tracks, usize::MAX);
        self.det_local.clear();
        self.det_local.resize(n_detections, usize::MAX);

        let mut start = 0;
        while start < self.order.len() {
            let root = self.roots[self.order[start]];
            let mut end = start;
            while end < self.order.len() && self.roots[self.order[end]] == root {
                end += 1;
            }
            // Local indices of the cluster's tracks and detections (ascending global order).
            self.tracks.clear();
            self.dets.clear();
            for &hi in &self.order[start..end] {
                let h = &hypotheses[hi];
                if self.track_local[h.track] == usize::MAX {
                    self.track_local[h.track] = self.tracks.len();
                    self.tracks.push(h.track);
                }
                self.dets.push(h.detection);
            }
            self.dets.sort_unstable();
            self.dets.dedup();
            for (k, &d) in self.dets.iter().enumerate() {
                self.det_local[d] = k;
            }
            let nt = self.tracks.len();
            let nd = self.dets.len();
            let cols = nd + nt;
            if nt.saturating_mul(cols) > self.max_cells {
                self.fallbacks += 1;
                self.taken.clear();
                self.taken.resize(n_detections, false);
                let cluster = &mut self.order[start..end];
                greedy(hypotheses, cluster, miss_cost, &mut self.taken, out);
                for &t in &self.tracks {
                    self.track_local[t] = usize::MAX;
                }
                for &d in &self.dets {
                    self.det_local[d] = usize::MAX;
                }
                start = end;
                continue;
            }
            // Columns: detections, then one private "miss" column per track.
            self.cost.clear();
            self.cost.resize(nt * cols, f64::INFINITY);
            self.hyp_of.clear();
            self.hyp_of.resize(nt * nd, None);
            for &hi in &self.order[start..end] {
                let h = &hypotheses[hi];
                let r = self.track_local[h.track];
                let c = self.det_local[h.detection];
                self.cost[r * cols + c] = h.cost;
                self.hyp_of[r * nd + c] = Some(hi);
            }
            for r in 0..nt {
                self.cost[r * cols + nd + r] = miss_cost;
            }
            self.hungarian
                .solve_into(&self.cost, nt, cols, &mut self.solution)?;
            for (r, sol) in self.solution.iter().enumerate() {
                if let Some(c) = *sol {
                    if c < nd {
                        out[self.tracks[r]] = self.hyp_of[r * nd + c];
                    }
                }
            }
            for &t in &self.tracks {
                self.track_local[t] = usize::MAX;
            }
            for &d in &self.dets {
                self.det_local[d] = usize::MAX;
            }
            start = end;
        }
        Ok(())
    }

    fn fallbacks(&self) -> u64 {
        self.fallbacks
    }
}

/// Greedy nearest neighbour: hypotheses in order of cost (ties: lower track, then lower
/// detection index), each taken when its track and detection are both still free and it
/// costs less than a miss.
#[derive(Debug, Clone, Default)]
pub struct GreedyAssociator {
    order: Vec<usize>,
    taken: Vec<bool>,
}

impl GreedyAssociator {
    pub fn new() -> Self {
        Self::default()
    }
}

impl DataAssociator for GreedyAssociator {
    fn associate(
        &mut self,
        n_tracks: usize,
        n_detections: usize,
        hypotheses: &[Hypothesis],
        miss_cost: f64,
        out: &mut Vec<Option<usize>>,
    ) -> Result<(), TrackError> {
        out.clear();
        out.resize(n_tracks, None);
        if hypotheses
            .iter()
            .any(|h| h.track >= n_tracks || h.detection >= n_detections)
        {
            return Err(TrackError::BadHistory("hypothesis index out of range"));
        }
        self.order.clear();
        self.order.extend(0..hypotheses.len());
        self.taken.clear();
        self.taken.resize(n_detections, false);
        greedy(hypotheses, &mut self.order, miss_cost, &mut self.taken, out);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A hypothesis whose cost, distance and Mahalanobis distance are all `cost`.
    fn h(track: usize, detection: usize, cost: f64) -> Hypothesis {
        Hypothesis {
            track,
            detection,
            cost,
            mahalanobis_sq: cost,
            distance: cost,
        }
    }

    /// Minimum over all partial matchings of sum(costs) + miss_cost * unassigned tracks.
    fn oracle(nt: usize, nd: usize, hyps: &[Hypothesis], miss: f64) -> f64 {
        fn rec(
            t: usize,
            nt: usize,
            used: &mut Vec<bool>,
            hyps: &[Hypothesis],
            miss: f64,
            acc: f64,
            best: &mut f64,
        ) {
            if t == nt {
                *best = best.min(acc);
                return;
            }
            rec(t + 1, nt, used, hyps, miss, acc + miss, best);
            for h in hyps.iter().filter(|h| h.track == t) {
                if !used[h.detection] {
                    used[h.detection] = true;
                    rec(t + 1, nt, used, hyps, miss, acc + h.cost, best);
                    used[h.detection] = false;
                }
            }
        }
        let mut best = f64::INFINITY;
        rec(0, nt, &mut vec![false; nd], hyps, miss, 0.0, &mut best);
        best
    }

    #[test]
    fn gnn_matches_oracle_with_gated_out_pairs() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut a = GnnAssociator::new();
        let mut out = Vec::new();
        for case in 0..2000 {
            let nt = rng.random_range(0..=6);
            let nd = rng.random_range(0..=6);
            let miss = 5.0;
            let mut hyps = Vec::new();
            for t in 0..nt {
                for d in 0..nd {
                    if rng.random_bool(0.45) {
                        let cost = rng.random_range(0.0..miss);
                        hyps.push(h(t, d, cost));
                    }
                }
            }
            // Any input order.
            if case % 2 == 1 {
                hyps.reverse();
            }
            a.associate(nt, nd, &hyps, miss, &mut out).unwrap();
            assert_eq!(out.len(), nt);
            let mut used = vec![false; nd];
            let mut total = 0.0;
            for (t, o) in out.iter().enumerate() {
                match o {
                    Some(hi) => {
                        let h = &hyps[*hi];
                        assert_eq!(h.track, t);
                        assert!(!used[h.detection], "detection assigned twice");
                        used[h.detection] = true;
                        total += h.cost;
                    }
                    None => total += miss,
                }
            }
            let best = oracle(nt, nd, &hyps, miss);
            assert!(
                (total - best).abs() < 1e-9,
                "case {case}: {total} vs {best}"
            );
        }
    }

    #[test]
    fn prefers_global_over_greedy() {
        // Greedy would give track 0 detection 0 (cost 1) and leave track 1 with a miss.
        let hyps = [h(0, 0, 1.0), h(0, 1, 2.0), h(1, 0, 1.5)];
        let mut out = Vec::new();
        GnnAssociator::new()
            .associate(2, 2, &hyps, 10.0, &mut out)
            .unwrap();
        assert_eq!(out, vec![Some(1), Some(2)]);
    }

    #[test]
    fn greedy_takes_the_cheapest_pair_first() {
        // The GNN answer of `prefers_global_over_greedy` is not the greedy one: track 0 takes
        // detection 0 (cost 1), track 1 is left with a miss.
        let hyps = [h(0, 0, 1.0), h(0, 1, 2.0), h(1, 0, 1.5)];
        let mut out = Vec::new();
        let mut g = GreedyAssociator::new();
        g.associate(2, 2, &hyps, 10.0, &mut out).unwrap();
        assert_eq!(out, vec![Some(0), None]);
        // A pair dearer than a miss is never taken.
        g.associate(2, 2, &hyps, 1.2, &mut out).unwrap();
        assert_eq!(out, vec![Some(0), None]);
        g.associate(2, 2, &hyps, 0.5, &mut out).unwrap();
        assert_eq!(out, vec![None, None]);
        // Out-of-range indices are an error.
        assert!(g.associate(1, 2, &hyps, 10.0, &mut out).is_err());
    }

    #[test]
    fn an_oversized_cluster_is_assigned_greedily_and_counted() {
        // One cluster of 2 tracks and 2 detections: a table of 2 x (2 + 2) = 8 cells.
        let hyps = [h(0, 0, 1.0), h(0, 1, 2.0), h(1, 0, 1.5)];
        let mut out = Vec::new();
        let mut small = GnnAssociator {
            max_cells: 7,
            ..GnnAssociator::new()
        };
        small.associate(2, 2, &hyps, 10.0, &mut out).unwrap();
        assert_eq!(out, vec![Some(0), None], "the greedy answer");
        assert_eq!(small.fallbacks(), 1);
        let mut fits = GnnAssociator {
            max_cells: 8,
            ..GnnAssociator::new()
        };
        fits.associate(2, 2, &hyps, 10.0, &mut out).unwrap();
        assert_eq!(out, vec![Some(1), Some(2)], "the optimal answer");
        assert_eq!(fits.fallbacks(), 0);
    }
}
