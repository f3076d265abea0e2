//! DBSCAN on a uniform grid, exact and deterministic.
//!
//! Why hand-written: no well-kept Rust DBSCAN crate runs on a kiddo index or on a grid with
//! the exact, order-independent labelling the oracle tests need (the ones on crates.io either
//! pull their own spatial index, allocate per query, or label border points by visiting
//! order).
//!
//! Why a grid and not a k-d tree: the neighbourhood radius is fixed, so hashing every point into
//! a cubic cell of side `eps` makes every `eps`-neighbourhood a scan of 27 cells, with no tree
//! descent and no per-query allocation. Building is one sort of the points by cell key (O(n log
//! n) with a tiny constant) plus one hash entry per occupied cell; a kiddo tree costs the same to
//! build and more per query. The inputs here are background-suppressed windows: a few hundred
//! to ~80k points, spread thinly, which is where a grid is at its best (a dense blob of many
//! points in one cell would favour a tree; that is not our data).
//!
//! # Definition (what the oracle in the tests implements too)
//!
//! * `N(p)` = all points within distance `eps` of `p` (inclusive), `p` itself included.
//! * `p` is a core point when `|N(p)| >= min_points`.
//! * Clusters are the connected components of core points, two core points being connected
//!   when within `eps`.
//! * A non-core point within `eps` of at least one core point is a border point; it joins the
//!   cluster of its **lowest-index** core neighbour. Other points are noise (`None`).
//! * Cluster ids are numbered 0, 1, ... in order of each cluster's lowest point index.
//!
//! Points with a non-finite coordinate are noise and neighbour nobody.

use mmuav_core::Point;

use crate::error::{positive, DetectError};
use crate::voxel::{cell_of, pack, shifted, unpack, KeyMap, NEIGHBOURS_26};

/// The result of a clustering: a label per input point.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Clustering {
    /// Cluster id per point, `None` for noise.
    pub labels: Vec<Option<u32>>,
    /// Number of clusters (ids are `0..n_clusters`).
    pub n_clusters: usize,
}

impl Clustering {
    /// Indices of the points of each cluster, ascending, per cluster id.
    pub fn members(&self) -> Vec<Vec<usize>> {
        let mut out = vec![Vec::new(); self.n_clusters];
        for (i, l) in self.labels.iter().enumerate() {
            if let Some(v) = l.and_then(|l| out.get_mut(l as usize)) {
                v.push(i);
            }
        }
        out
    }
}

/// Reusable DBSCAN state: run many clusterings without re-allocating.
#[derive(Debug, Default, Clone)]
pub struct Dbscan {
    eps: f64,
    min_points: usize,
    /// Point indices sorted by (cell key, index).
    order: Vec<u32>,
    /// Cell key per point (u64::MAX for invalid points).
    cell_key: Vec<u64>,
    /// Cell id per point (NONE for invalid points).
    point_cell: Vec<u32>,
    /// Cell key -> cell id (rebuilt per run).
    cell_ids: KeyMap<u32>,
    /// Per cell: range in `order`.
    ranges: Vec<(u32, u32)>,
    /// Per cell: the ids of the 27 cells around it (itself first), NONE where empty.
    adj: Vec<[u32; 27]>,
    /// Per cell: core points not yet given a component (the expansion skips cells at 0).
    open_cores: Vec<u32>,
    core: Vec<bool>,
    comp: Vec<u32>,
    stack: Vec<u32>,
    remap: Vec<u32>,
}

const NONE: u32 = u32::MAX;

impl Dbscan {
    /// A clusterer with radius `eps` (metres) and `min_points` (>= 1, the point itself counts).
    pub fn new(eps: f64, min_points: usize) -> Result<Self, DetectError> {
        positive("eps", eps)?;
        if min_points == 0 {
            return Err(DetectError::config("min_points", 0, "must be >= 1"));
        }
        Ok(Self {
            eps,
            min_points,
            ..Default::default()
        })
    }

    pub fn eps(&self) -> f64 {
        self.eps
    }

    pub fn min_points(&self) -> usize {
        self.min_points
    }

    /// Clusters `points`.
    pub fn run(&mut self, points: &[Point]) -> Clustering {
        let mut out = Clustering::default();
        self.run_into(points, &mut out);
        out
    }

    /// Clusters `points` into `out` (its buffers are reused).
    pub fn run_into(&mut self, points: &[Point], out: &mut Clustering) {
        let n = points.len().min(u32::MAX as usize - 1);
        let points = points.get(..n).unwrap_or(points);
        out.labels.clear();
        out.labels.resize(n, None);
        out.n_clusters = 0;
        if n == 0 {
            return;
        }
        self.index(points);
        let eps2 = self.eps * self.eps;
        let grid = Grid {
            order: &self.order,
            ranges: &self.ranges,
            adj: &self.adj,
            points,
            eps2,
        };

        // Core flags (counting stops at min_points).
        self.core.clear();
        self.core.resize(n, false);
        self.open_cores.clear();
        self.open_cores.resize(self.ranges.len(), 0);
        for (i, core) in self.core.iter_mut().enumerate() {
            let cell = self.point_cell.get(i).copied().unwrap_or(NONE);
            if cell == NONE {
                continue;
            }
            let mut count = 0usize;
            let min = self.min_points;
            grid.scan(i, cell, |_| {
                count += 1;
                count < min
            });
            if count >= min {
                *core = true;
                if let Some(c) = self.open_cores.get_mut(cell as usize) {
                    *c += 1;
                }
            }
        }

        // Components of core points.
        self.comp.clear();
        self.comp.resize(n, NONE);
        let mut n_comp = 0u32;
        let mut stack = std::mem::take(&mut self.stack);
        for start in 0..n {
            if !self.core.get(start).copied().unwrap_or(false)
                || self.comp.get(start).copied() != Some(NONE)
            {
                continue;
            }
            let id = n_comp;
            n_comp += 1;
            if let Some(c) = self.comp.get_mut(start) {
                *c = id;
            }
            if let Some(c) = self
                .point_cell
                .get(start)
                .and_then(|&c| self.open_cores.get_mut(c as usize))
            {
                *c = c.saturating_sub(1);
            }
            stack.clear();
            stack.push(start as u32);
            while let Some(i) = stack.pop() {
                let i = i as usize;
                let Some(&cell) = self.point_cell.get(i) else {
                    continue;
                };
                let core = &self.core;
                let comp = &mut self.comp;
                let point_cell = &self.point_cell;
                grid.expand(i, cell, &mut self.open_cores, |j, open| {
                    let ju = j as usize;
                    if !core.get(ju).copied().unwrap_or(false) {
                        return;
                    }
                    if let Some(c) = comp.get_mut(ju) {
                        if *c == NONE {
                            *c = id;
                            stack.push(j);
                            if let Some(o) =
                                point_cell.get(ju).and_then(|&pc| open.get_mut(pc as usize))
                            {
                                *o = o.saturating_sub(1);
                            }
                        }
                    }
                });
            }
        }
        self.stack = stack;

        // Border points: the component of the lowest-index core neighbour.
        for i in 0..n {
            if self.core.get(i).copied().unwrap_or(true) {
                continue;
            }
            let cell = self.point_cell.get(i).copied().unwrap_or(NONE);
            if cell == NONE {
                continue;
            }
            let mut best = NONE;
            let core = &self.core;
            grid.scan_cells(i, cell, |j| {
                // within a cell indices ascend: the first core hit is the cell's lowest
                if j < best && core.get(j as usize).copied().unwrap_or(false) {
                    best = j;
                    false
                } else {
                    true
                }
            });
            if best != NONE {
                let c = self.comp.get(best as usize).copied().unwrap_or(NONE);
                if let Some(v) = self.comp.get_mut(i) {
                    *v = c;
                }
            }
        }

        // Renumber by lowest member index.
        self.remap.clear();
        self.remap.resize(n_comp as usize, NONE);
        let mut next = 0u32;
        for (i, l) in out.labels.iter_mut().enumerate() {
            let c = self.comp.get(i).copied().unwrap_or(NONE);
            if c == NONE {
                continue;
            }
            if let Some(r) = self.remap.get_mut(c as usize) {
                if *r == NONE {
                    *r = next;
                    next += 1;
                }
                *l = Some(*r);
            }
        }
        out.n_clusters = next as usize;
    }

    /// Builds the grid: cell keys, indices sorted by key, cells, their neighbourhoods.
    fn index(&mut self, points: &[Point]) {
        let inv = 1.0 / self.eps;
        self.cell_key.clear();
        self.cell_key.extend(
            points
                .iter()
                .map(|p| cell_of(p, inv).map_or(u64::MAX, pack)),
        );
        self.order.clear();
        self.order.extend(0..points.len() as u32);
        let keys = &self.cell_key;
        self.order
            .sort_unstable_by_key(|&i| (keys.get(i as usize).copied().unwrap_or(u64::MAX), i));
        self.cell_ids.clear();
        self.ranges.clear();
        self.point_cell.clear();
        self.point_cell.resize(points.len(), NONE);
        let mut s = 0usize;
        while s < self.order.len() {
            let key = self.key_at(s);
            let mut e = s + 1;
            while e < self.order.len() && self.key_at(e) == key {
                e += 1;
            }
            if key != u64::MAX {
                let id = self.ranges.len() as u32;
                self.cell_ids.insert(key, id);
                self.ranges.push((s as u32, e as u32));
                for &i in self.order.get(s..e).unwrap_or(&[]) {
                    if let Some(pc) = self.point_cell.get_mut(i as usize) {
                        *pc = id;
                    }
                }
            }
            s = e;
        }
        self.adj.clear();
        let mut s = 0usize;
        while s < self.order.len() {
            let key = self.key_at(s);
            if key == u64::MAX {
                break;
            }
            let c = unpack(key);
            let mut a = [NONE; 27];
            a[0] = self.cell_ids.get(&key).copied().unwrap_or(NONE);
            for (slot, d) in a.iter_mut().skip(1).zip(NEIGHBOURS_26) {
                *slot = shifted(c, d)
                    .and_then(|k| self.cell_ids.get(&k))
                    .copied()
                    .unwrap_or(NONE);
            }
            self.adj.push(a);
            let (_, e) = self
                .ranges
                .get(self.adj.len() - 1)
                .copied()
                .unwrap_or((0, 0));
            s = (e as usize).max(s + 1);
        }
    }

    fn key_at(&self, pos: usize) -> u64 {
        self.order
            .get(pos)
            .and_then(|&i| self.cell_key.get(i as usize))
            .copied()
            .unwrap_or(u64::MAX)
    }
}

/// Read-only view of the grid for neighbourhood scans.
struct Grid<'a> {
    order: &'a [u32],
    ranges: &'a [(u32, u32)],
    adj: &'a [[u32; 27]],
    points: &'a [Point],
    eps2: f64,
}

impl Grid<'_> {
    /// The points of one cell.
    #[inline]
    fn cell(&self, c: u32) -> &[u32] {
        self.ranges
            .get(c as usize)
            .and_then(|&(s, e)| self.order.get(s as usize..e as usize))
            .unwrap_or(&[])
    }

    /// Calls `f(j)` for every point `j` within `eps` of point `i` (in cell `cell`),
    /// itself included; stops when `f` returns false.
    #[inline]
    fn scan(&self, i: usize, cell: u32, mut f: impl FnMut(u32) -> bool) {
        let Some(p) = self.points.get(i) else { return };
        let Some(adj) = self.adj.get(cell as usize) else {
            return;
        };
        for &c in adj {
            if c == NONE {
                continue;
            }
            for &j in self.cell(c) {
                let Some(q) = self.points.get(j as usize) else {
                    continue;
                };
                if (q - p).norm_squared() <= self.eps2 && !f(j) {
                    return;
                }
            }
        }
    }

    /// Like [`Grid::scan`], but `f` returning false only ends the scan of the current cell.
    #[inline]
    fn scan_cells(&self, i: usize, cell: u32, mut f: impl FnMut(u32) -> bool) {
        let Some(p) = self.points.get(i) else { return };
        let Some(adj) = self.adj.get(cell as usize) else {
            return;
        };
        for &c in adj {
            if c == NONE {
                continue;
            }
            for &j in self.cell(c) {
                let Some(q) = self.points.get(j as usize) else {
                    continue;
                };
                if (q - p).norm_squared() <= self.eps2 && !f(j) {
                    break;
                }
            }
        }
    }

    /// Expansion scan: calls `f(j, open)` for the neighbours `j` of point `i` (in cell
    /// `cell`) that lie in cells still holding core points without a component (`open` counts
    /// them per cell; `f` lowers it); a cell's scan ends when its count reaches 0.
    #[inline]
    fn expand(&self, i: usize, cell: u32, open: &mut [u32], mut f: impl FnMut(u32, &mut [u32])) {
        let Some(p) = self.points.get(i) else { return };
        let Some(adj) = self.adj.get(cell as usize) else {
            return;
        };
        for &c in adj {
            let cu = c as usize;
            if open.get(cu).copied().unwrap_or(0) == 0 {
                continue;
            }
            for &j in self.cell(c) {
                if open.get(cu).copied().unwrap_or(0) == 0 {
                    break;
                }
                let Some(q) = self.points.get(j as usize) else {
                    continue;
                };
                if (q - p).norm_squared() <= self.eps2 {
                    f(j, open);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Brute-force DBSCAN with the same definition (module doc), O(n^2).
    fn oracle(points: &[Point], eps: f64, min_points: usize) -> Clustering {
        let n = points.len();
        let ok = |p: &Point| p.x.is_finite() && p.y.is_finite() && p.z.is_finite();
        let near = |i: usize, j: usize| {
            ok(&points[i]) && ok(&points[j]) && (points[i] - points[j]).norm() <= eps
        };
        let core: Vec<bool> = (0..n)
            .map(|i| ok(&points[i]) && (0..n).filter(|&j| near(i, j)).count() >= min_points)
            .collect();
        // union-find over core pairs
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(p: &mut [usize], mut x: usize) -> usize {
            while p[x] != x {
                p[x] = p[p[x]];
                x = p[x];
            }
            x
        }
        for i in 0..n {
            for j in 0..i {
                if core[i] && core[j] && near(i, j) {
                    let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                    parent[a.max(b)] = a.min(b);
                }
            }
        }
        let mut root: Vec<Option<usize>> = vec![None; n];
        for i in 0..n {
            if core[i] {
                root[i] = Some(find(&mut parent, i));
            } else if let Some(j) = (0..n).find(|&j| core[j] && near(i, j)) {
                root[i] = Some(find(&mut parent, j));
            }
        }
        let mut ids: Vec<(usize, u32)> = Vec::new();
        let mut labels = vec![None; n];
        for i in 0..n {
            if let Some(r) = root[i] {
                let id = match ids.iter().find(|(rr, _)| *rr == r) {
                    Some((_, id)) => *id,
                    None => {
                        let id = ids.len() as u32;
                        ids.push((r, id));
                        id
                    }
                };
                labels[i] = Some(id);
            }
        }
        Clustering {
            n_clusters: ids.len(),
            labels,
        }
    }

    fn random_set(rng: &mut ChaCha8Rng, n: usize, blobs: usize) -> Vec<Point> {
        let centres: Vec<Point> = (0..blobs)
            .map(|_| {
                Point::new(
                    rng.random_range(-20.0..20.0),
                    rng.random_range(-20.0..20.0),
                    rng.random_range(-5.0..15.0),
                )
            })
            .collect();
        (0..n)
            .map(|i| {
                if i % 3 == 0 || centres.is_empty() {
                    Point::new(
                        rng.random_range(-25.0..25.0),
                        rng.random_range(-25.0..25.0),
                        rng.random_range(-6.0..16.0),
                    )
                } else {
                    let c = centres[rng.random_range(0..centres.len())];
                    let s = rng.random_range(0.2..2.5);
                    c + mmuav_core::Vec3::new(
                        rng.random_range(-s..s),
                        rng.random_range(-s..s),
                        rng.random_range(-s..s),
                    )
                }
            })
            .collect()
    }

    #[test]
    fn matches_brute_force_oracle() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut db = Dbscan::default();
        let mut total_clusters = 0;
        for trial in 0..40 {
            let n = rng.random_range(0..400);
            let blobs = rng.random_range(0..8);
            let mut pts = random_set(&mut rng, n, blobs);
            if trial % 5 == 0 && n > 3 {
                pts[1] = Point::new(f64::NAN, 0.0, 0.0);
                pts[n / 2] = Point::new(0.0, f64::INFINITY, 1.0);
            }
            for (eps, min_points) in [(0.3, 1), (0.5, 3), (1.0, 5), (2.0, 10), (0.8, 2)] {
                db.eps = eps;
                db.min_points = min_points;
                let got = db.run(&pts);
                let want = oracle(&pts, eps, min_points);
                assert_eq!(got, want, "trial {trial}, eps {eps}, min {min_points}");
                total_clusters += want.n_clusters;
            }
        }
        assert!(
            total_clusters > 60,
            "the random sets exercised few clusters"
        );
    }

    #[test]
    fn exact_on_grid_boundaries() {
        // Points at exactly eps spacing, straddling cell boundaries: a chain is one cluster.
        let pts: Vec<Point> = (0..10)
            .map(|i| Point::new(i as f64 * 0.5 - 1.0, -0.5, 0.5))
            .collect();
        let mut db = Dbscan::new(0.5, 2).unwrap();
        let c = db.run(&pts);
        assert_eq!(c.n_clusters, 1);
        assert!(c.labels.iter().all(|l| *l == Some(0)));
        let c = Dbscan::new(0.49, 2).unwrap().run(&pts);
        assert_eq!(c.n_clusters, 0);
    }

    #[test]
    fn border_rule_and_ids() {
        // two cores, a border point between them at equal distance: lowest-index core wins.
        let pts = vec![
            Point::new(10.0, 0.0, 0.0), // 0: core of cluster A (with 1)
            Point::new(10.1, 0.0, 0.0), // 1
            Point::new(0.0, 0.0, 0.0),  // 2: core of cluster B (with 3)
            Point::new(-0.1, 0.0, 0.0), // 3
            Point::new(5.0, 0.0, 0.0),  // 4: noise
        ];
        let c = Dbscan::new(0.2, 2).unwrap().run(&pts);
        assert_eq!(
            c.labels,
            vec![Some(0), Some(0), Some(1), Some(1), None],
            "ids follow the first point"
        );
        let pts = vec![
            Point::new(-1.0, 0.0, 0.0),
            Point::new(-1.4, 0.0, 0.0),
            Point::new(-1.4, 0.1, 0.0),
            Point::new(-1.2, 0.1, 0.0),
            Point::new(0.0, 0.0, 0.0), // 4: border of both, at distance 1 from 0 and 5
            Point::new(1.0, 0.0, 0.0),
            Point::new(1.4, 0.0, 0.0),
            Point::new(1.4, 0.1, 0.0),
            Point::new(1.2, 0.1, 0.0),
        ];
        let c = Dbscan::new(1.0, 4).unwrap().run(&pts);
        assert_eq!(c.n_clusters, 2);
        assert_eq!(c.labels[4], Some(0));
        assert_eq!(c.members()[1], vec![5, 6, 7, 8]);
    }

    #[test]
    fn rejects_bad_config() {
        assert!(Dbscan::new(0.0, 3).is_err());
        assert!(Dbscan::new(f64::NAN, 3).is_err());
        assert!(Dbscan::new(1.0, 0).is_err());
    }
}
