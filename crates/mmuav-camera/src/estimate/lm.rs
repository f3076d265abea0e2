//! Levenberg–Marquardt on one view's free parameters, with a Cauchy loss on the reprojection
//! errors and a Gaussian prior on the centre.
//!
//! The Jacobian is numeric (central differences): each free parameter moves the model once
//! each way and every active correspondence is projected through both, so it holds for either
//! lens model without per-model derivatives. The robust loss enters as iteratively reweighted
//! least squares: each linearisation weighs a correspondence by the Cauchy weight of its
//! current error, and a step is kept only where it lowers the true robust cost.

use nalgebra::{DMatrix, DVector, Vector3};

use super::model::{Layout, Model, Obs, Param};

/// The error charged to a correspondence that has no image under a trial model.
const NO_IMAGE_PX: f64 = 1e4;

/// A Gaussian prior pulling the centre towards `pos0`, `kappa` pixels of error per metre.
#[derive(Debug, Clone, Copy)]
pub(super) struct Prior {
    pub pos0: Vector3<f64>,
    pub kappa: f64,
}

/// One view's least-squares problem over the active correspondences.
pub(super) struct Problem<'a> {
    pub obs: &'a [Obs],
    pub active: &'a [usize],
    pub layout: &'a Layout,
    /// The Cauchy loss's scale, pixels.
    pub scale: f64,
    pub prior: Option<Prior>,
}

/// Where the minimisation stopped: the model, the iterations it took, the (reweighted)
/// normal matrix there (for the conditioning check and the standard errors) and whether it
/// converged.
pub(super) struct Solved {
    pub model: Model,
    pub iterations: usize,
    pub normal: DMatrix<f64>,
    pub converged: bool,
}

impl Problem<'_> {
    fn rho(&self, e2: f64) -> f64 {
        let s2 = self.scale * self.scale;
        0.5 * s2 * (e2 / s2).ln_1p()
    }

    fn weight(&self, e2: f64) -> f64 {
        1.0 / (1.0 + e2 / (self.scale * self.scale))
    }

    fn prior_cost(&self, m: &Model) -> f64 {
        self.prior
            .map_or(0.0, |p| 0.5 * (p.kappa * (m.pos - p.pos0).norm()).powi(2))
    }

    /// The robust cost of a model.
    pub fn cost(&self, m: &Model) -> f64 {
        let data: f64 = self
            .active
            .iter()
            .filter_map(|&i| self.obs.get(i))
            .map(|o| {
                let e2 = m
                    .error(o)
                    .map_or(NO_IMAGE_PX * NO_IMAGE_PX, |(u, v)| u * u + v * v);
                o.w * self.rho(e2)
            })
            .sum();
        data + self.prior_cost(m)
    }

    /// The reweighted normal matrix and gradient at `m`.
    pub fn linearise(&self, m: &Model) -> (DMatrix<f64>, DVector<f64>) {
        let k = self.layout.len();
        let probes: Vec<(Model, Model, f64)> = (0..k)
            .map(|j| {
                let h = self.layout.h(m, j);
                let mut d = vec![0.0; k];
                d[j] = h;
                let plus = self.layout.step(m, &d);
                d[j] = -h;
                (plus, self.layout.step(m, &d), h)
            })
            .collect();
        let mut a = DMatrix::zeros(k, k);
        let mut g = DVector::zeros(k);
        let (mut ju, mut jv) = (vec![0.0; k], vec![0.0; k]);
        for o in self.active.iter().filter_map(|&i| self.obs.get(i)) {
            let Some((eu, ev)) = m.error(o) else { continue };
            if !jacobian_row(&probes, o, &mut ju, &mut jv) {
                continue;
            }
            let w = o.w * self.weight(eu * eu + ev * ev);
            for r in 0..k {
                g[r] += w * (ju[r] * eu + jv[r] * ev);
                for c in r..k {
                    a[(r, c)] += w * (ju[r] * ju[c] + jv[r] * jv[c]);
                }
            }
        }
        for r in 0..k {
            for c in 0..r {
                a[(r, c)] = a[(c, r)];
            }
        }
        if let Some(p) = self.prior {
            for (j, (param, _)) in self.layout.params.iter().enumerate() {
                if let Param::Pos(axis) = *param {
                    a[(j, j)] += p.kappa * p.kappa;
                    g[j] += p.kappa * p.kappa * (m.pos[axis] - p.pos0[axis]);
                }
            }
        }
        (a, g)
    }
}

/// Fills one correspondence's Jacobian rows from the probe models; false where a probe has no
/// image of it.
fn jacobian_row(probes: &[(Model, Model, f64)], o: &Obs, ju: &mut [f64], jv: &mut [f64]) -> bool {
    for (j, (plus, minus, h)) in probes.iter().enumerate() {
        let (Some(p), Some(q)) = (plus.project(&o.p), minus.project(&o.p)) else {
            return false;
        };
        ju[j] = (p.0 - q.0) / (2.0 * h);
        jv[j] = (p.1 - q.1) / (2.0 * h);
    }
    true
}

/// Minimises the problem from `start`, for at most `max_iterations` linearisations.
pub(super) fn minimise(problem: &Problem, start: Model, max_iterations: usize) -> Solved {
    let layout = problem.layout;
    let mut m = start;
    let mut cost = problem.cost(&m);
    let mut lambda = 1e-3;
    for it in 1..=max_iterations {
        let (a, g) = problem.linearise(&m);
        let Some((next, next_cost, delta)) = descend(problem, &m, cost, &a, &g, &mut lambda) else {
            // No step lowers the cost: a minimum, to the precision of the arithmetic.
            return Solved {
                model: m,
                iterations: it,
                normal: a,
                converged: true,
            };
        };
        let small_step = delta
            .iter()
            .enumerate()
            .all(|(j, d)| d.abs() <= 1e-3 * layout.h(&m, j));
        let small_gain = cost - next_cost <= 1e-12 * cost.abs().max(f64::MIN_POSITIVE);
        m = next;
        cost = next_cost;
        if small_step || small_gain {
            let (normal, _) = problem.linearise(&m);
            return Solved {
                model: m,
                iterations: it,
                normal,
                converged: true,
            };
        }
    }
    let (normal, _) = problem.linearise(&m);
    Solved {
        model: m,
        iterations: max_iterations,
        normal,
        converged: false,
    }
}

/// A damped step that lowers the cost, raising the damping until one does; `None` when none
/// does before the damping makes the step vanish.
fn descend(
    problem: &Problem,
    m: &Model,
    cost: f64,
    a: &DMatrix<f64>,
    g: &DVector<f64>,
    lambda: &mut f64,
) -> Option<(Model, f64, DVector<f64>)> {
    let k = a.nrows();
    let floor = 1e-12 * (0..k).map(|j| a[(j, j)]).fold(0.0, f64::max);
    while *lambda < 1e12 {
        let mut damped = a.clone();
        for j in 0..k {
            damped[(j, j)] += *lambda * a[(j, j)].max(floor) + f64::MIN_POSITIVE;
        }
        if let Some(chol) = damped.cholesky() {
            let delta = -chol.solve(g);
            let next = problem.layout.step(m, delta.as_slice());
            let c = problem.cost(&next);
            if c.is_finite() && c <= cost {
                *lambda = (*lambda / 3.0).max(1e-12);
                return Some((next, c, delta));
            }
        }
        *lambda *= 4.0;
    }
    None
}
