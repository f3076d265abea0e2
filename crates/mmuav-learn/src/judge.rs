//! The track judge: the probability that a whole track is the UAV, from its evidence row
//! (`mmuav_track::evidence`), by logistic regression.
//!
//! The columns are standardised by their training mean and spread; the weights minimise the
//! class-balanced logistic loss plus a ridge penalty (the intercept is not penalised), by
//! Newton's method (iteratively reweighted least squares) on the normal equations through a
//! Cholesky factorisation. It is written here because it is twenty lines of nalgebra: the
//! crates that offer it (linfa) would bring a framework for one solve. The fit is
//! deterministic: no random draw.
//!
//! The file (`judge.json`) records the column names; loading refuses a file whose names differ
//! from the build's, naming the first difference.

use std::path::Path;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::store::{parse_json, save_json, Blob, ModelSource};

/// File name of the track judge in a models directory.
pub const JUDGE_CONFIG: &str = "judge.json";
const FORMAT: u64 = 1;
/// Newton steps at most.
const MAX_STEPS: usize = 50;

/// A fitted track judge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackJudge {
    pub format: u64,
    /// The evidence columns, by name, in order.
    pub features: Vec<String>,
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
    /// One weight per column (on the standardised values), then the intercept.
    pub weights: Vec<f64>,
    /// Training figures: samples, of which UAV tracks, and the share the judge put on the
    /// right side of one half.
    pub samples: usize,
    pub positives: usize,
    pub train_accuracy: f64,
}

impl TrackJudge {
    /// Fits the judge to rows `x` (each of `names.len()` values) and labels `y` (UAV or not)
    /// with ridge strength `lambda` (on the standardised columns, per sample). Each class
    /// weighs as much as the other in the loss. Needs both classes.
    pub fn fit(names: &[&str], x: &[Vec<f64>], y: &[bool], lambda: f64) -> Result<Self> {
        let d = names.len();
        let n = x.len();
        let positives = y.iter().filter(|v| **v).count();
        if n != y.len() || x.iter().any(|r| r.len() != d) {
            return Err(LearnError::Config(
                "track judge: rows and labels do not match the columns".into(),
            ));
        }
        if positives == 0 || positives == n {
            return Err(LearnError::Data(format!(
                "track judge: {n} tracks, {positives} of them the UAV: both classes are needed"
            )));
        }
        if x.iter().flatten().any(|v| !v.is_finite()) || !lambda.is_finite() || lambda < 0.0 {
            return Err(LearnError::Config(
                "track judge: non-finite values or ridge strength".into(),
            ));
        }
        let nf = n as f64;
        let mean: Vec<f64> = (0..d)
            .map(|j| x.iter().map(|r| r[j]).sum::<f64>() / nf)
            .collect();
        let std: Vec<f64> = (0..d)
            .map(|j| {
                let v = x.iter().map(|r| (r[j] - mean[j]).powi(2)).sum::<f64>() / nf;
                if v > 1e-12 {
                    v.sqrt()
                } else {
                    1.0
                }
            })
            .collect();
        let design = DMatrix::from_fn(n, d + 1, |i, j| {
            if j == d {
                1.0
            } else {
                (x[i][j] - mean[j]) / std[j]
            }
        });
        // Class weights: each class sums to n / 2.
        let wp = nf / (2.0 * positives as f64);
        let wn = nf / (2.0 * (n - positives) as f64);
        let cw: Vec<f64> = y.iter().map(|&p| if p { wp } else { wn }).collect();
        let mut beta = DVector::<f64>::zeros(d + 1);
        for _ in 0..MAX_STEPS {
            let eta = &design * &beta;
            let mut grad = DVector::<f64>::zeros(d + 1);
            let mut hess = DMatrix::<f64>::zeros(d + 1, d + 1);
            for i in 0..n {
                let p = sigmoid(eta[i]);
                let r = cw[i] * (p - f64::from(u8::from(y[i])));
                let w = cw[i] * (p * (1.0 - p)).max(1e-9);
                let row = design.row(i);
                grad += row.transpose() * r;
                hess += row.transpose() * row * w;
            }
            for j in 0..d {
                grad[j] += lambda * nf * beta[j];
                hess[(j, j)] += lambda * nf;
            }
            hess[(d, d)] += 1e-9 * nf;
            let Some(chol) = hess.cholesky() else {
                return Err(LearnError::Data(
                    "track judge: the Newton system is singular".into(),
                ));
            };
            let step = chol.solve(&grad);
            beta -= &step;
            if step.amax() < 1e-10 {
                break;
            }
        }
        let weights: Vec<f64> = beta.iter().copied().collect();
        if weights.iter().any(|w| !w.is_finite()) {
            return Err(LearnError::Data("track judge: the fit diverged".into()));
        }
        let mut judge = Self {
            format: FORMAT,
            features: names.iter().map(|s| (*s).to_string()).collect(),
            mean,
            std,
            weights,
            samples: n,
            positives,
            train_accuracy: 0.0,
        };
        let right = x
            .iter()
            .zip(y)
            .filter(|(r, &l)| (judge.probability(r) >= 0.5) == l)
            .count();
        judge.train_accuracy = right as f64 / nf;
        Ok(judge)
    }

    /// The probability that the track of evidence row `row` is the UAV (0.5 for a row of the
    /// wrong length).
    pub fn probability(&self, row: &[f64]) -> f64 {
        let d = self.features.len();
        if row.len() != d {
            return 0.5;
        }
        let eta = (0..d)
            .map(|j| self.weights[j] * (row[j] - self.mean[j]) / self.std[j])
            .sum::<f64>()
            + self.weights[d];
        sigmoid(eta)
    }

    /// Refuses a judge whose columns are not `names`, naming the first difference.
    pub fn check_features(&self, names: &[&str]) -> Result<()> {
        for k in 0..self.features.len().max(names.len()) {
            let (a, b) = (self.features.get(k), names.get(k));
            if a.map(String::as_str) != b.copied() {
                return Err(LearnError::Config(format!(
                    "track judge column {k} is {:?} in the file but {:?} in this build: retrain it",
                    a, b
                )));
            }
        }
        Ok(())
    }

    /// Writes `judge.json` into `dir` (atomically).
    pub fn save(&self, dir: &Path) -> Result<()> {
        save_json(&dir.join(JUDGE_CONFIG), self)
    }

    /// The judge of a [`ModelSource`], `None` where it has no [`JUDGE_CONFIG`].
    pub fn read_from(source: &dyn ModelSource) -> Result<Option<Self>> {
        source
            .read(JUDGE_CONFIG)?
            .map(|b| Self::from_blob(&b))
            .transpose()
    }

    /// A judge from the bytes of its file; errors name the file.
    pub fn from_blob(blob: &Blob) -> Result<Self> {
        let m: Self = parse_json(blob)?;
        mmuav_core::version::check("track judge", m.format, FORMAT).map_err(|mismatch| {
            LearnError::Format {
                path: blob.path.clone(),
                mismatch,
            }
        })?;
        let d = m.features.len();
        let ok = m.mean.len() == d
            && m.std.len() == d
            && m.weights.len() == d + 1
            && m.mean.iter().chain(&m.weights).all(|v| v.is_finite())
            && m.std.iter().all(|v| v.is_finite() && *v > 0.0);
        if !ok {
            return Err(LearnError::Config(format!(
                "{}: a track judge needs one finite mean, positive spread and weight per column, and an intercept",
                blob.path.display()
            )));
        }
        Ok(m)
    }
}

fn sigmoid(v: f64) -> f64 {
    1.0 / (1.0 + (-v).exp())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn it_separates_two_classes_and_round_trips() {
        // Class by the first column (noisy), the second is noise.
        let mut x = Vec::new();
        let mut y = Vec::new();
        for k in 0..200 {
            let kf = f64::from(k);
            let pos = k % 4 == 0;
            let a = if pos { 2.0 } else { -1.0 } + (kf * 1.37).sin();
            x.push(vec![a, (kf * 0.71).cos() * 3.0]);
            y.push(pos);
        }
        let j = TrackJudge::fit(&["a", "b"], &x, &y, 1e-3).unwrap();
        assert!(j.train_accuracy > 0.9, "{j:?}");
        assert!(
            j.weights[0] > 1.0 && j.weights[1].abs() < j.weights[0] / 4.0,
            "{j:?}"
        );
        assert!(j.probability(&[3.0, 0.0]) > 0.9 && j.probability(&[-2.0, 0.0]) < 0.1);
        let dir = tempfile::tempdir().unwrap();
        j.save(dir.path()).unwrap();
        let back = TrackJudge::read_from(&crate::DirSource(dir.path()))
            .unwrap()
            .unwrap();
        assert_eq!(back, j);
        assert!(back.check_features(&["a", "b"]).is_ok());
        let e = back.check_features(&["a", "c"]).unwrap_err().to_string();
        assert!(e.contains("column 1") && e.contains("\"b\""), "{e}");
        // One class only, or rows of the wrong width, are errors.
        assert!(TrackJudge::fit(&["a", "b"], &x, &[false; 200], 1e-3).is_err());
        assert!(TrackJudge::fit(&["a"], &x, &y, 1e-3).is_err());
    }

    #[test]
    fn a_damaged_file_is_refused_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join(JUDGE_CONFIG),
            br#"{"format":1,"features":["a"],"mean":[0.0],"std":[0.0],"weights":[1.0,0.0],"samples":1,"positives":1,"train_accuracy":1.0}"#,
        )
        .unwrap();
        let e = TrackJudge::read_from(&crate::DirSource(dir.path()))
            .unwrap_err()
            .to_string();
        assert!(e.contains("judge.json"), "{e}");
    }
}
