//! DBSCAN on a uniform grid, exact and deterministic.
//!
//! Why hand-written: no well-kept Rust DBSCAN crate runs on a kiddo index or on a grid with
//! the exact, order-independent labelling the oracle tests need (the ones on crates.io either
//! pull their own spatial index, allocate per query, or label border points by visiting
//! order).
//!
//! Why a grid and not a k-d tree: the neighbourhood radius is fixed, so hashing every point into
//! a cubic cell of side `eps` makes every `eps`-neighbourhood a scan of 27 cells, with no tree
//! descent and no per-query allocation. Building is one hash look-up per point (open
//! addressing, with a one-entry cache: consecutive Livox points share cells), a counting sort
//! of the points by cell (stable, so within a cell indices ascend) into one contiguous array,
//! and the occupied-neighbour list of every cell (a merge over the sorted cell keys, no
//! hashing). The inputs here are background-suppressed windows: a few hundred to ~80k points,
//! spread thinly, which is where a grid is at its best.
//!
//! One grid serves many windows: [`Dbscan::prepare`] builds it over a sensor's whole buffer of
//! dynamic points (frame after frame), and [`Dbscan::run_range`] clusters any contiguous index
//! range of it, each cell's share of the range being a sub-range of the cell's points found by
//! binary search. The result is the same as clustering that slice alone.
//!
//! A run is five passes over the range's cells: range selection (each cell's share of the
//! range), the core pass (which points are core, and each cell's list of them), cluster
//! expansion (components of core points), border assignment, and numbering the clusters.
//! The expansion keeps, per cell, the list of its core points that have no component yet; a
//! core point being expanded scans only those lists in its 27 cells, and each core found leaves
//! its list, so the work shrinks as clusters grow. Border points scan only core points.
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
use crate::voxel::{cell_of, neighbour_lists, pack, KeyTable};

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
///
/// The grid is built once per point set ([`Dbscan::prepare`]); any contiguous index range of
/// that set can then be clustered ([`Dbscan::run_range`]) without rebuilding it, which is how
/// the overlapping windows of one sensor share one grid.
#[derive(Debug, Default, Clone)]
pub struct Dbscan {
    eps: f64,
    min_points: usize,
    grid: GridIndex,
    work: RangeWork,
}

/// Points bucketed by cell of side `eps`: per cell, its points in ascending index order.
#[derive(Debug, Default, Clone)]
struct GridIndex {
    /// Number of points the grid was built on.
    n: usize,
    /// Per sorted position: the point's index in the input.
    idx: Vec<u32>,
    /// Per sorted position: the point.
    pts: Vec<Point>,
    /// Per cell: its range of sorted positions is `start[c]..start[c + 1]`.
    start: Vec<u32>,
    /// Per cell: its neighbour list is `adj[adj_off[c]..adj_off[c + 1]]`: the non-empty cells
    /// of the 27 around it, itself first.
    adj_off: Vec<u32>,
    adj: Vec<u32>,
    /// Scratch: per point, its cell (NONE for invalid points); cell keys; key -> cell id.
    point_cell: Vec<u32>,
    keys: Vec<u64>,
    ids: KeyTable,
}

impl GridIndex {
    fn build(&mut self, points: &[Point], eps: f64) {
        self.n = points.len();
        self.assign_cells(points, 1.0 / eps);
        self.sort_by_cell(points);
        // Adjacency: per cell its non-empty neighbour cells, itself first.
        let (off, ids) = neighbour_lists(&self.keys, true);
        self.adj_off = off;
        self.adj = ids;
    }

    /// The cell of every point (`point_cell`), cell ids in order of first appearance, and the
    /// cells' keys (`keys`).
    fn assign_cells(&mut self, points: &[Point], inv: f64) {
        let n = points.len();
        self.ids.reset((n / 32).max(64));
        self.keys.clear();
        self.point_cell.clear();
        self.point_cell.reserve(n);
        // Consecutive points are often in one cell: a one-entry cache saves the look-up.
        let mut last: Option<(u64, u32)> = None;
        for p in points {
            // A point with a non-finite coordinate (or past the key range) has no cell.
            let Some(key) = cell_of(p, inv).map(pack) else {
                self.point_cell.push(NONE);
                continue;
            };
            let id = match last {
                Some((k, id)) if k == key => id,
                _ => {
                    let next = self.keys.len() as u32;
                    let id = self.ids.get_or_insert(key, next);
                    if id == next {
                        self.keys.push(key);
                    }
                    last = Some((key, id));
                    id
                }
            };
            self.point_cell.push(id);
        }
    }

    /// Counting sort of the points by cell (`start`, `idx`, `pts`), stable: within a cell
    /// indices ascend. Points without a cell are left out.
    fn sort_by_cell(&mut self, points: &[Point]) {
        let n_cells = self.keys.len();
        self.start.clear();
        self.start.resize(n_cells + 1, 0);
        for &c in &self.point_cell {
            // NONE (no cell) falls outside `start` and is not counted.
            if let Some(s) = self.start.get_mut(c as usize + 1) {
                *s += 1;
            }
        }
        for c in 0..n_cells {
            let prev = self.start.get(c).copied().unwrap_or(0);
            if let Some(s) = self.start.get_mut(c + 1) {
                *s += prev;
            }
        }
        let total = self.start.get(n_cells).copied().unwrap_or(0) as usize;
        self.idx.clear();
        self.idx.resize(total, 0);
        self.pts.clear();
        self.pts.resize(total, Point::origin());
        // Fill cursor per cell.
        let mut cursor: Vec<u32> = self.start.get(..n_cells).unwrap_or(&[]).to_vec();
        for (i, (&c, p)) in self.point_cell.iter().zip(points).enumerate() {
            // A point without a cell (NONE) has no cursor: it is in no cell.
            let Some(cur) = cursor.get_mut(c as usize) else {
                continue;
            };
            let s = *cur as usize;
            *cur += 1;
            if let (Some(d), Some(q)) = (self.idx.get_mut(s), self.pts.get_mut(s)) {
                *d = i as u32;
                *q = *p;
            } else {
                debug_assert!(false, "cell {c} fills position {s} of {total}");
            }
        }
    }

    /// The non-empty cells around cell `c`, itself first.
    #[inline]
    fn adj(&self, c: u32) -> &[u32] {
        let c = c as usize;
        match (self.adj_off.get(c), self.adj_off.get(c + 1)) {
            (Some(&a), Some(&b)) => self.adj.get(a as usize..b as usize).unwrap_or(&[]),
            _ => &[],
        }
    }

    fn n_cells(&self) -> usize {
        self.adj_off.len().saturating_sub(1)
    }
}

const NONE: u32 = u32::MAX;

/// Squared distance, the same bits as nalgebra's `(q - p).norm_squared()`:
/// `(dx*dx + dy*dy) + dz*dz` (symmetric in `p`, `q`).
#[inline(always)]
fn dist2(p: &Point, q: &Point) -> f64 {
    let dx = q.x - p.x;
    let dy = q.y - p.y;
    let dz = q.z - p.z;
    dx * dx + dy * dy + dz * dz
}

/// The working state of one [`Dbscan::run_range`], kept between runs for its buffers.
///
/// "Positions" are sorted positions in the grid ([`GridIndex::pts`]); the per-position
/// vectors are valid for the range's points only.
#[derive(Debug, Default, Clone)]
struct RangeWork {
    /// Per cell: the range's sub-range of the cell's points (sorted positions).
    win: Vec<(u32, u32)>,
    /// Cells holding range points, ascending.
    active: Vec<u32>,
    /// Scratch: the range's sub-ranges of the occupied cells around one cell.
    near: Vec<(u32, u32)>,
    /// Per cell: (start, length) of its core list in `cores`.
    cores_rng: Vec<(u32, u32)>,
    /// Per cell: (start, length) of its cores still without a component in `open`.
    open_rng: Vec<(u32, u32)>,
    /// Per cell, ascending: positions of the range's core points.
    cores: Vec<u32>,
    /// Like `cores`, but reordered as cores get a component (the first `open_rng.1` of each
    /// cell's list are open).
    open: Vec<u32>,
    /// Per position: core flag and component.
    core: Vec<bool>,
    comp: Vec<u32>,
    /// Per range-local index: component.
    local_comp: Vec<u32>,
    stack: Vec<(u32, u32)>,
    remap: Vec<u32>,
}

impl RangeWork {
    /// The range `p0..p1`'s sub-range of each cell (`win`; indices ascend within a cell, so
    /// two binary searches find it) and the cells that hold some of it (`active`).
    fn select_range(&mut self, g: &GridIndex, p0: usize, p1: usize) {
        let n_cells = g.n_cells();
        let (lo_i, hi_i) = (p0 as u32, p1 as u32);
        let whole = p0 == 0 && p1 == g.n;
        self.win.clear();
        self.win.resize(n_cells, (0, 0));
        self.active.clear();
        for c in 0..n_cells {
            let s = g.start.get(c).copied().unwrap_or(0) as usize;
            let e = g.start.get(c + 1).copied().unwrap_or(0) as usize;
            let (a, b) = if whole {
                (s, e)
            } else {
                let Some(ix) = g.idx.get(s..e) else {
                    debug_assert!(false, "cell {c}: positions {s}..{e} past the grid");
                    continue;
                };
                (
                    s + ix.partition_point(|&i| i < lo_i),
                    s + ix.partition_point(|&i| i < hi_i),
                )
            };
            if a < b {
                if let Some(w) = self.win.get_mut(c) {
                    *w = (a as u32, b as u32);
                }
                self.active.push(c as u32);
            }
        }
        let total = g.pts.len();
        if self.core.len() < total {
            self.core.resize(total, false);
            self.comp.resize(total, NONE);
        }
    }

    /// Core pass: flags each point of the range as core or not and lists each cell's cores
    /// (`cores`, `cores_rng`); every component is reset to none.
    fn mark_cores(&mut self, g: &GridIndex, eps2: f64, min: usize) {
        self.cores_rng.clear();
        self.cores_rng.resize(g.n_cells(), (0, 0));
        self.cores.clear();
        for &c in &self.active {
            let (a, b) = self.win.get(c as usize).copied().unwrap_or((0, 0));
            let cs = self.cores.len() as u32;
            let (Some(mine), Some(core), Some(comp)) = (
                g.pts.get(a as usize..b as usize),
                self.core.get_mut(a as usize..b as usize),
                self.comp.get_mut(a as usize..b as usize),
            ) else {
                debug_assert!(false, "cell {c}: positions {a}..{b} past the grid");
                continue;
            };
            // The range's points of the cells around, as slices (empty cells left out).
            self.near.clear();
            self.near.extend(
                g.adj(c)
                    .iter()
                    .filter_map(|&nc| self.win.get(nc as usize).copied())
                    .filter(|&(x, y)| x < y),
            );
            for (((s, p), core), comp) in (a..b).zip(mine).zip(core).zip(comp) {
                *core = has_min_neighbours(p, &self.near, &g.pts, eps2, min);
                *comp = NONE;
                if *core {
                    self.cores.push(s);
                }
            }
            if let Some(r) = self.cores_rng.get_mut(c as usize) {
                *r = (cs, self.cores.len() as u32 - cs);
            }
        }
    }

    /// Cluster expansion: connects the core points into components, numbered in order of
    /// discovery; returns how many. Each component grows from a core still open (without a
    /// component), scanning only the open cores of the cells around.
    fn connect_cores(&mut self, g: &GridIndex, eps2: f64) -> u32 {
        self.open.clear();
        self.open.extend_from_slice(&self.cores);
        self.open_rng.clear();
        self.open_rng.extend_from_slice(&self.cores_rng);
        let mut n_comp = 0u32;
        let active = std::mem::take(&mut self.active);
        let mut stack = std::mem::take(&mut self.stack);
        for &c in &active {
            while let Some(seed) = self.pop_open(c) {
                self.grow_component(g, eps2, (seed, c), n_comp, &mut stack);
                n_comp += 1;
            }
        }
        self.active = active;
        self.stack = stack;
        n_comp
    }

    /// Takes the last open core of cell `c` out of its open list, if it has one.
    fn pop_open(&mut self, c: u32) -> Option<u32> {
        let r = self.open_rng.get_mut(c as usize).filter(|r| r.1 > 0)?;
        r.1 -= 1;
        let seed = self.open.get((r.0 + r.1) as usize).copied();
        debug_assert!(seed.is_some(), "cell {c}: open list past `open`");
        seed
    }

    /// Gives component `id` to `seed` (a core of cell `seed.1`, out of its open list) and to
    /// every open core connected to it, each leaving its open list.
    fn grow_component(
        &mut self,
        g: &GridIndex,
        eps2: f64,
        seed: (u32, u32),
        id: u32,
        stack: &mut Vec<(u32, u32)>,
    ) {
        if let Some(v) = self.comp.get_mut(seed.0 as usize) {
            *v = id;
        }
        stack.clear();
        stack.push(seed);
        while let Some((i, ic)) = stack.pop() {
            let Some(p) = g.pts.get(i as usize) else {
                debug_assert!(false, "core position {i} past the grid");
                continue;
            };
            for &nc in g.adj(ic) {
                let Some(r) = self.open_rng.get_mut(nc as usize) else {
                    debug_assert!(false, "neighbour cell {nc} past the grid");
                    continue;
                };
                if r.1 == 0 {
                    // Every core of that cell has its component already.
                    continue;
                }
                let Some(list) = self.open.get_mut(r.0 as usize..(r.0 + r.1) as usize) else {
                    debug_assert!(false, "cell {nc}: open list past `open`");
                    continue;
                };
                let comp = &mut self.comp;
                r.1 = claim_within(list, p, &g.pts, eps2, |j| {
                    if let Some(v) = comp.get_mut(j as usize) {
                        *v = id;
                    }
                    stack.push((j, nc));
                });
            }
        }
    }

    /// Border assignment: gives each non-core point of the range the component of its
    /// lowest-index core neighbour (none: it stays noise).
    fn attach_borders(&mut self, g: &GridIndex, eps2: f64) {
        for &c in &self.active {
            let (a, b) = self.win.get(c as usize).copied().unwrap_or((0, 0));
            let adj = g.adj(c);
            for s in a..b {
                if self.core.get(s as usize).copied().unwrap_or(true) {
                    continue;
                }
                let Some(p) = g.pts.get(s as usize) else {
                    debug_assert!(false, "position {s} past the grid");
                    continue;
                };
                if let Some(j) = self.lowest_core_near(g, adj, p, eps2) {
                    let cm = self.comp.get(j as usize).copied().unwrap_or(NONE);
                    if let Some(v) = self.comp.get_mut(s as usize) {
                        *v = cm;
                    }
                }
            }
        }
    }

    /// The position of the lowest-index core point within `eps` of `p` in the cells `adj`.
    #[inline]
    fn lowest_core_near(&self, g: &GridIndex, adj: &[u32], p: &Point, eps2: f64) -> Option<u32> {
        let mut best = NONE;
        let mut best_pos = NONE;
        for &nc in adj {
            let Some(list) = self
                .cores_rng
                .get(nc as usize)
                .and_then(|&(ns, nl)| self.cores.get(ns as usize..(ns + nl) as usize))
            else {
                debug_assert!(false, "cell {nc}: core list past `cores`");
                continue;
            };
            // ascending index: the first core hit is the cell's lowest
            for &j in list {
                let ji = g.idx.get(j as usize).copied().unwrap_or(NONE);
                if ji >= best {
                    break;
                }
                if g.pts.get(j as usize).is_some_and(|q| dist2(p, q) <= eps2) {
                    best = ji;
                    best_pos = j;
                    break;
                }
            }
        }
        (best_pos != NONE).then_some(best_pos)
    }

    /// The labels of the range `p0..` into `out` (sized to the range): components renumbered
    /// by their lowest member index; `n_comp` components were found.
    fn number_clusters(&mut self, g: &GridIndex, p0: usize, n_comp: u32, out: &mut Clustering) {
        // Components by range-local index.
        self.local_comp.clear();
        self.local_comp.resize(out.labels.len(), NONE);
        for &c in &self.active {
            let (a, b) = self.win.get(c as usize).copied().unwrap_or((0, 0));
            for s in a as usize..b as usize {
                let (Some(&i), Some(&cm)) = (g.idx.get(s), self.comp.get(s)) else {
                    debug_assert!(false, "position {s} past the grid");
                    continue;
                };
                let local = (i as usize)
                    .checked_sub(p0)
                    .and_then(|l| self.local_comp.get_mut(l));
                debug_assert!(local.is_some(), "point {i} outside the range");
                if let Some(v) = local {
                    *v = cm;
                }
            }
        }
        self.remap.clear();
        self.remap.resize(n_comp as usize, NONE);
        let mut next = 0u32;
        for (l, &c) in out.labels.iter_mut().zip(&self.local_comp) {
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
}

/// Whether `p` has at least `min` points within `eps` (`eps2` squared) among the slices
/// `near` of `pts` (counting stops there).
#[inline]
fn has_min_neighbours(
    p: &Point,
    near: &[(u32, u32)],
    pts: &[Point],
    eps2: f64,
    min: usize,
) -> bool {
    let mut count = 0usize;
    for &(x, y) in near {
        for q in pts.get(x as usize..y as usize).unwrap_or(&[]) {
            if dist2(p, q) <= eps2 {
                count += 1;
                if count >= min {
                    return true;
                }
            }
        }
    }
    count >= min
}

/// Moves the positions of `list` whose points are within `eps` (`eps2` squared) of `p` to its
/// end, calling `claim` on each as it is found; returns how many are left at the front.
#[inline]
fn claim_within(
    list: &mut [u32],
    p: &Point,
    pts: &[Point],
    eps2: f64,
    mut claim: impl FnMut(u32),
) -> u32 {
    let mut len = list.len();
    let mut k = 0;
    while k < len {
        let Some(&j) = list.get(k) else {
            debug_assert!(false, "k < len <= list.len()");
            break;
        };
        if pts.get(j as usize).is_some_and(|q| dist2(p, q) <= eps2) {
            claim(j);
            len -= 1;
            list.swap(k, len);
        } else {
            k += 1;
        }
    }
    len as u32
}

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
        self.prepare(points);
        self.run_range(0, points.len(), out);
    }

    /// Builds the grid over `points` for later [`Dbscan::run_range`] calls.
    pub fn prepare(&mut self, points: &[Point]) {
        let n = points.len().min(u32::MAX as usize - 1);
        let points = points.get(..n).unwrap_or(points);
        self.grid.build(points, self.eps);
    }

    /// Clusters the points `p0..p1` of the set given to [`Dbscan::prepare`] into `out`, as
    /// [`Dbscan::run_into`] on that slice would (labels indexed from `p0`).
    pub fn run_range(&mut self, p0: usize, p1: usize, out: &mut Clustering) {
        let p1 = p1.min(self.grid.n);
        let p0 = p0.min(p1);
        out.labels.clear();
        out.labels.resize(p1 - p0, None);
        out.n_clusters = 0;
        if p0 == p1 {
            return;
        }
        let eps2 = self.eps * self.eps;
        let (grid, work) = (&self.grid, &mut self.work);
        work.select_range(grid, p0, p1);
        work.mark_cores(grid, eps2, self.min_points);
        let n_comp = work.connect_cores(grid, eps2);
        work.attach_borders(grid, eps2);
        work.number_clusters(grid, p0, n_comp, out);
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
    fn ranges_of_one_grid_match_clustering_the_slice() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut pts = random_set(&mut rng, 600, 6);
        pts[17] = Point::new(f64::NAN, 0.0, 0.0);
        let mut shared = Dbscan::new(1.5, 4).unwrap();
        shared.prepare(&pts);
        let mut fresh = Dbscan::new(1.5, 4).unwrap();
        let mut got = Clustering::default();
        let mut clustered = 0;
        for (p0, p1) in [
            (0, 600),
            (0, 1),
            (5, 5),
            (3, 250),
            (100, 420),
            (250, 600),
            (599, 700),
        ] {
            shared.run_range(p0, p1, &mut got);
            let want = fresh.run(&pts[p0.min(600)..p1.min(600)]);
            assert_eq!(got, want, "range {p0}..{p1}");
            assert_eq!(want, oracle(&pts[p0.min(600)..p1.min(600)], 1.5, 4));
            clustered += want.n_clusters;
        }
        assert!(clustered > 5);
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
