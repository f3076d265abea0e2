//! Minimum-cost assignment on a rectangular cost matrix: the O(n^2 m) Hungarian
//! (Kuhn–Munkres) algorithm in its shortest-augmenting-path form with row and column
//! potentials.
//!
//! Written here by hand because no well-kept crate in the workspace's allowed dependency list
//! fits: `pathfinding` (which has a Kuhn–Munkres) is not allowed and works on integer weights
//! only, and the others either want square matrices or allocate per call. This one takes
//! `f64` costs, treats `f64::INFINITY` as a forbidden pair (a gated-out track/detection
//! pair), reuses its buffers between calls and breaks ties deterministically by index.

/// Why an assignment could not be found.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HungarianError {
    #[error("cost matrix has {len} entries, expected {rows}x{cols}")]
    BadShape {
        rows: usize,
        cols: usize,
        len: usize,
    },
    #[error("cost matrix holds NaN or -inf")]
    BadCost,
    #[error("no assignment of size min(rows, cols) avoids the forbidden pairs")]
    Infeasible,
}

/// Reusable solver: keeps its work buffers between calls.
#[derive(Debug, Clone, Default)]
pub struct Hungarian {
    u: Vec<f64>,
    v: Vec<f64>,
    p: Vec<usize>,
    way: Vec<usize>,
    minv: Vec<f64>,
    used: Vec<bool>,
    transposed: Vec<f64>,
}

impl Hungarian {
    pub fn new() -> Self {
        Self::default()
    }

    /// Solves the assignment problem for the row-major `rows x cols` matrix `cost`.
    ///
    /// Returns, for every row, the column assigned to it. When `rows <= cols` every row is
    /// assigned; when `rows > cols` every column is assigned and `rows - cols` rows get
    /// `None`. The total cost of the assigned pairs is minimal among all assignments of size
    /// `min(rows, cols)` that use no forbidden (`+inf`) entry; `Infeasible` when none exists.
    pub fn solve(
        &mut self,
        cost: &[f64],
        rows: usize,
        cols: usize,
    ) -> Result<Vec<Option<usize>>, HungarianError> {
        let mut out = Vec::new();
        self.solve_into(cost, rows, cols, &mut out)?;
        Ok(out)
    }

    /// As [`Hungarian::solve`], writing into `out` (resized to `rows`).
    pub fn solve_into(
        &mut self,
        cost: &[f64],
        rows: usize,
        cols: usize,
        out: &mut Vec<Option<usize>>,
    ) -> Result<(), HungarianError> {
        if rows.checked_mul(cols) != Some(cost.len()) {
            return Err(HungarianError::BadShape {
                rows,
                cols,
                len: cost.len(),
            });
        }
        if cost.iter().any(|c| c.is_nan() || *c == f64::NEG_INFINITY) {
            return Err(HungarianError::BadCost);
        }
        out.clear();
        out.resize(rows, None);
        if rows == 0 || cols == 0 {
            return Ok(());
        }
        if rows <= cols {
            self.run(cost, rows, cols)?;
            // p[j] = 1-based row assigned to column j.
            for j in 1..=cols {
                let i = self.p[j];
                if i > 0 {
                    out[i - 1] = Some(j - 1);
                }
            }
        } else {
            let mut t = std::mem::take(&mut self.transposed);
            t.clear();
            t.resize(rows * cols, 0.0);
            for r in 0..rows {
                for c in 0..cols {
                    t[c * rows + r] = cost[r * cols + c];
                }
            }
            let res = self.run(&t, cols, rows);
            self.transposed = t;
            res?;
            // Now columns of the transposed problem are the original rows.
            for j in 1..=rows {
                let i = self.p[j];
                if i > 0 {
                    out[j - 1] = Some(i - 1);
                }
            }
        }
        Ok(())
    }

    /// Core for `n <= m`: assigns every row. Arrays are 1-based with index 0 as the virtual
    /// source column.
    fn run(&mut self, a: &[f64], n: usize, m: usize) -> Result<(), HungarianError> {
        let inf = f64::INFINITY;
        self.u.clear();
        self.u.resize(n + 1, 0.0);
        self.v.clear();
        self.v.resize(m + 1, 0.0);
        self.p.clear();
        self.p.resize(m + 1, 0);
        self.way.clear();
        self.way.resize(m + 1, 0);
        self.minv.resize(m + 1, inf);
        self.used.resize(m + 1, false);
        for i in 1..=n {
            self.p[0] = i;
            let mut j0 = 0usize;
            self.minv.iter_mut().for_each(|x| *x = inf);
            self.used.iter_mut().for_each(|x| *x = false);
            loop {
                self.used[j0] = true;
                let i0 = self.p[j0];
                let row = &a[(i0 - 1) * m..i0 * m];
                let ui0 = self.u[i0];
                let mut delta = inf;
                let mut j1 = 0usize;
                for j in 1..=m {
                    if self.used[j] {
                        continue;
                    }
                    let cur = row[j - 1] - ui0 - self.v[j];
                    if cur < self.minv[j] {
                        self.minv[j] = cur;
                        self.way[j] = j0;
                    }
                    if self.minv[j] < delta {
                        delta = self.minv[j];
                        j1 = j;
                    }
                }
                if j1 == 0 || !delta.is_finite() {
                    return Err(HungarianError::Infeasible);
                }
                for j in 0..=m {
                    if self.used[j] {
                        let pj = self.p[j];
                        self.u[pj] += delta;
                        self.v[j] -= delta;
                    } else {
                        self.minv[j] -= delta;
                    }
                }
                j0 = j1;
                if self.p[j0] == 0 {
                    break;
                }
            }
            loop {
                let j1 = self.way[j0];
                self.p[j0] = self.p[j1];
                j0 = j1;
                if j0 == 0 {
                    break;
                }
            }
        }
        Ok(())
    }
}

/// Total cost of an assignment (for tests and diagnostics).
pub fn assignment_cost(cost: &[f64], cols: usize, assignment: &[Option<usize>]) -> f64 {
    assignment
        .iter()
        .enumerate()
        .filter_map(|(r, c)| c.and_then(|c| cost.get(r * cols + c)))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Best cost over all injective maps of the smaller side into the larger, by brute force.
    fn brute_force(cost: &[f64], rows: usize, cols: usize) -> Option<f64> {
        fn rec(
            cost: &[f64],
            rows: usize,
            cols: usize,
            r: usize,
            used: &mut Vec<bool>,
            acc: f64,
            best: &mut Option<f64>,
        ) {
            if r == rows {
                if best.is_none_or(|b| acc < b) {
                    *best = Some(acc);
                }
                return;
            }
            for c in 0..cols {
                let x = cost[r * cols + c];
                if !used[c] && x.is_finite() {
                    used[c] = true;
                    rec(cost, rows, cols, r + 1, used, acc + x, best);
                    used[c] = false;
                }
            }
        }
        let (cost, rows, cols) = if rows <= cols {
            (cost.to_vec(), rows, cols)
        } else {
            let mut t = vec![0.0; rows * cols];
            for r in 0..rows {
                for c in 0..cols {
                    t[c * rows + r] = cost[r * cols + c];
                }
            }
            (t, cols, rows)
        };
        let mut best = None;
        rec(&cost, rows, cols, 0, &mut vec![false; cols], 0.0, &mut best);
        best
    }

    #[test]
    fn known_square_case() {
        let c = [4.0, 1.0, 3.0, 2.0, 0.0, 5.0, 3.0, 2.0, 2.0];
        let a = Hungarian::new().solve(&c, 3, 3).unwrap();
        assert_eq!(a, vec![Some(1), Some(0), Some(2)]);
        assert_eq!(assignment_cost(&c, 3, &a), 5.0);
    }

    #[test]
    fn matches_brute_force_on_random_rectangular_matrices() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut h = Hungarian::new();
        let mut infeasible_seen = 0;
        for case in 0..3000 {
            let rows = rng.random_range(0..=6);
            let cols = rng.random_range(0..=6);
            let p_forbid = if case % 3 == 0 { 0.0 } else { 0.4 };
            let integer = case % 5 == 0; // many ties
            let cost: Vec<f64> = (0..rows * cols)
                .map(|_| {
                    if rng.random_bool(p_forbid) {
                        f64::INFINITY
                    } else if integer {
                        f64::from(rng.random_range(0..4_i32))
                    } else {
                        rng.random_range(-5.0..10.0)
                    }
                })
                .collect();
            let oracle = brute_force(&cost, rows, cols);
            match (h.solve(&cost, rows, cols), oracle) {
                (Ok(a), Some(best)) => {
                    let k = rows.min(cols);
                    assert_eq!(a.iter().filter(|x| x.is_some()).count(), k);
                    let mut seen = vec![false; cols];
                    for c in a.iter().flatten() {
                        assert!(!seen[*c], "column used twice");
                        seen[*c] = true;
                    }
                    let got = assignment_cost(&cost, cols, &a);
                    assert!(got.is_finite(), "used a forbidden pair");
                    assert!(
                        (got - best).abs() < 1e-9,
                        "case {case}: {rows}x{cols} got {got}, oracle {best}"
                    );
                }
                (Err(HungarianError::Infeasible), None) => infeasible_seen += 1,
                (r, o) => panic!("case {case}: solver {r:?} vs oracle {o:?}"),
            }
        }
        assert!(
            infeasible_seen > 10,
            "test should cover infeasible matrices"
        );
    }

    #[test]
    fn rejects_bad_input() {
        let mut h = Hungarian::new();
        assert!(matches!(
            h.solve(&[1.0, 2.0], 2, 2),
            Err(HungarianError::BadShape { .. })
        ));
        assert_eq!(h.solve(&[f64::NAN], 1, 1), Err(HungarianError::BadCost));
        assert_eq!(h.solve(&[], 0, 3).unwrap(), Vec::<Option<usize>>::new());
        assert_eq!(h.solve(&[], 2, 0).unwrap(), vec![None, None]);
    }
}
