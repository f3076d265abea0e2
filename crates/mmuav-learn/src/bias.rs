//! Polynomial bias model: the centre estimate's remaining bias as a function of position.
//!
//! The report observes that the regression error correlates with the cluster centre and fits a
//! third-order polynomial of the coordinates by linear regression. Here the position is first
//! standardised per axis (mean/std of the training positions), then expanded into all monomials
//! of total degree ≤ 3 in three variables: 1 constant + 3 linear + 6 quadratic + 10 cubic =
//! **20** features. (The report says "24-dimensional"; three variables admit only 20 distinct
//! monomials of degree ≤ 3, so 24 would have to count duplicates or extra terms — we use the
//! 20.) Each output axis is an independent ridge least-squares fit (`λ` small; the constant is
//! not penalised), solved through the normal equations with a Cholesky factorisation, falling
//! back to an SVD where that fails. The corrected centre is `estimate + predict(estimate)`.

use std::path::Path;

use mmuav_core::{Point, Vec3};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::store::{parse_json, save_json, Blob, ModelSource};

/// File name of the bias model in a models directory.
pub const BIAS_CONFIG: &str = "bias.json";
/// Number of monomials of degree ≤ 3 in x, y, z (including the constant).
pub const N_MONOMIALS: usize = 20;
/// Default ridge strength, relative to the number of samples.
pub const DEFAULT_LAMBDA: f64 = 1e-9;

/// Predictions are capped to this multiple of the largest training bias.
pub const NORM_CAP: f64 = 1.5;
const FORMAT: u32 = 1;

/// All monomials of total degree ≤ 3 of `u`, in the order
/// `1, x, y, z, x², xy, xz, y², yz, z², x³, x²y, x²z, xy², xyz, xz², y³, y²z, yz², z³`.
pub fn monomials(u: [f64; 3]) -> [f64; N_MONOMIALS] {
    let [x, y, z] = u;
    [
        1.0,
        x,
        y,
        z,
        x * x,
        x * y,
        x * z,
        y * y,
        y * z,
        z * z,
        x * x * x,
        x * x * y,
        x * x * z,
        x * y * y,
        x * y * z,
        x * z * z,
        y * y * y,
        y * y * z,
        y * z * z,
        z * z * z,
    ]
}

/// A fitted bias model: `bias(p) = Σ_k coef[k] · monomial_k((p − mean) / std)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BiasModel {
    format: u64,
    /// Input standardisation.
    pub mean: [f64; 3],
    pub std: [f64; 3],
    /// One `[x, y, z]` output coefficient triple per monomial (see [`monomials`]).
    pub coef: Vec<[f64; 3]>,
    /// Ridge strength used (relative to the sample count).
    pub lambda: f64,
    /// The training inputs' bounding box: a cubic grows without bound outside the data, so
    /// inputs are clamped into this box before evaluation.
    #[serde(default = "neg_inf3")]
    pub lo: [f64; 3],
    #[serde(default = "pos_inf3")]
    pub hi: [f64; 3],
    /// The largest bias seen in training; predictions are capped to [`NORM_CAP`] times it.
    #[serde(default = "pos_inf")]
    pub max_norm: f64,
}

fn neg_inf3() -> [f64; 3] {
    [f64::NEG_INFINITY; 3]
}
fn pos_inf3() -> [f64; 3] {
    [f64::INFINITY; 3]
}
fn pos_inf() -> f64 {
    f64::INFINITY
}

impl Default for BiasModel {
    fn default() -> Self {
        Self::zero()
    }
}

impl BiasModel {
    /// The model that predicts no bias anywhere.
    pub fn zero() -> Self {
        Self {
            format: FORMAT.into(),
            mean: [0.0; 3],
            std: [1.0; 3],
            coef: vec![[0.0; 3]; N_MONOMIALS],
            lambda: 0.0,
            lo: neg_inf3(),
            hi: pos_inf3(),
            max_norm: pos_inf(),
        }
    }

    /// Fits `(position, bias)` samples with the default ridge strength.
    pub fn fit(samples: &[(Point, Vec3)]) -> Result<Self> {
        Self::fit_with(samples, DEFAULT_LAMBDA)
    }

    /// Fits with ridge strength `lambda` (≥ 0; the penalty is `lambda · n · ‖β‖²` over the
    /// non-constant coefficients).
    pub fn fit_with(samples: &[(Point, Vec3)], lambda: f64) -> Result<Self> {
        if !(lambda >= 0.0 && lambda.is_finite()) {
            return Err(LearnError::Config("ridge lambda must be >= 0".into()));
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let samples: Vec<&(Point, Vec3)> = samples
            .iter()
            .filter(|(p, b)| finite(p.coords.as_slice()) && finite(b.as_slice()))
            .collect();
        let n = samples.len();
        if n == 0 {
            return Err(LearnError::Data("the bias model needs samples".into()));
        }
        let mut mean = [0f64; 3];
        let mut std = [0f64; 3];
        for a in 0..3 {
            let m = samples.iter().map(|(p, _)| p[a]).sum::<f64>() / n as f64;
            let v = samples.iter().map(|(p, _)| (p[a] - m).powi(2)).sum::<f64>() / n as f64;
            mean[a] = m;
            std[a] = if v.sqrt() > 1e-12 { v.sqrt() } else { 1.0 };
        }
        let rows: Vec<[f64; N_MONOMIALS]> = samples
            .iter()
            .map(|(p, _)| monomials(standardise(p, &mean, &std)))
            .collect();
        let a = DMatrix::from_fn(n, N_MONOMIALS, |i, j| rows[i][j]);
        let y = DMatrix::from_fn(n, 3, |i, j| samples[i].1[j]);
        let mut ata = a.transpose() * &a;
        let aty = a.transpose() * &y;
        let penalty = lambda * n as f64;
        for k in 1..N_MONOMIALS {
            ata[(k, k)] += penalty;
        }
        let beta = match ata.clone().cholesky() {
            Some(ch) => ch.solve(&aty),
            None => ata
                .svd(true, true)
                .solve(&aty, 1e-12)
                .map_err(|e| LearnError::Solve(e.to_string()))?,
        };
        if beta.iter().any(|v| !v.is_finite()) {
            return Err(LearnError::Solve("non-finite coefficients".into()));
        }
        let coef = (0..N_MONOMIALS)
            .map(|k| [beta[(k, 0)], beta[(k, 1)], beta[(k, 2)]])
            .collect();
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        let mut max_norm = 0f64;
        for (p, b) in &samples {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
            max_norm = max_norm.max(b.norm());
        }
        Ok(Self {
            format: FORMAT.into(),
            mean,
            std,
            coef,
            lambda,
            lo,
            hi,
            max_norm,
        })
    }

    /// Predicted bias at `p` (add it to the estimate to correct it).
    pub fn predict(&self, p: Point) -> Vec3 {
        let mut q = p;
        for a in 0..3 {
            if self.lo[a] <= self.hi[a] {
                q[a] = q[a].clamp(self.lo[a], self.hi[a]);
            }
        }
        let m = monomials(standardise(&q, &self.mean, &self.std));
        let mut out = Vec3::zeros();
        for (c, v) in self.coef.iter().zip(m) {
            out += Vec3::new(c[0], c[1], c[2]) * v;
        }
        let cap = NORM_CAP * self.max_norm;
        let n = out.norm();
        if n > cap && n > 0.0 {
            out *= cap / n;
        }
        out
    }

    /// `p` corrected by its predicted bias.
    pub fn correct(&self, p: Point) -> Point {
        p + self.predict(p)
    }

    /// Root-mean-square residual of the model on `samples`, metres.
    pub fn rms_residual(&self, samples: &[(Point, Vec3)]) -> f64 {
        if samples.is_empty() {
            return 0.0;
        }
        let s: f64 = samples
            .iter()
            .map(|(p, b)| (self.predict(*p) - b).norm_squared())
            .sum();
        (s / samples.len() as f64).sqrt()
    }

    /// Writes `bias.json` into `dir` (atomically).
    pub fn save(&self, dir: &Path) -> Result<()> {
        self.save_file(&dir.join(BIAS_CONFIG))
    }

    pub fn save_file(&self, path: &Path) -> Result<()> {
        save_json(path, self)
    }

    /// Loads `bias.json` from `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        Self::load_file(&dir.join(BIAS_CONFIG))
    }

    /// Loads a bias model; errors name the file.
    pub fn load_file(path: &Path) -> Result<Self> {
        Self::from_blob(&Blob::read(path)?)
    }

    /// The bias model of a [`ModelSource`], `None` where it has no [`BIAS_CONFIG`].
    pub fn read_from(source: &dyn ModelSource) -> Result<Option<Self>> {
        source
            .read(BIAS_CONFIG)?
            .map(|b| Self::from_blob(&b))
            .transpose()
    }

    /// A bias model from the bytes of its file (the one loading path underneath the others).
    pub fn from_blob(blob: &Blob) -> Result<Self> {
        let m: Self = parse_json(blob)?;
        let bad = |msg: &str| LearnError::Config(format!("{}: {msg}", blob.path.display()));
        mmuav_core::version::check("bias model", m.format, FORMAT.into()).map_err(|mismatch| {
            LearnError::Format {
                path: blob.path.clone(),
                mismatch,
            }
        })?;
        if m.coef.len() != N_MONOMIALS {
            return Err(bad("expected 20 coefficient triples"));
        }
        let ok = m.mean.iter().all(|v| v.is_finite())
            && m.std.iter().all(|v| v.is_finite() && *v > 0.0)
            && m.coef.iter().flatten().all(|v| v.is_finite());
        if !ok {
            return Err(bad("non-finite or non-positive values"));
        }
        Ok(m)
    }
}

fn standardise(p: &Point, mean: &[f64; 3], std: &[f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|a| (p[a] - mean[a]) / std[a])
}
