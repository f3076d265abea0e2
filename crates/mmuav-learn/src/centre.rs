//! PointNet-style centre regressor: from a cluster's points, the offset from their geometric
//! mean to the object's true centre.
//!
//! A lidar sees only the sensor-facing side of a drone, so the mean of its points lies short of
//! the centre (by about half the radius, for a sphere). The network sees the points relative to
//! their mean, rotated about z so that the x axis points along the mean's azimuth
//! ([`CentreConfig::azimuth_align`]: the problem becomes the same at every azimuth, z stays up),
//! scaled by one training-set constant and resampled to a fixed count (evenly spaced subsample,
//! or cyclic repetition; deterministic). A shared MLP (`3 -> mlp1 -> mlp2`, ReLU) runs on each
//! point, a max-pool over points gives a global descriptor, which (optionally with the mean's
//! standardised range and elevation) goes through an MLP head to the 3-D offset. The loss is
//! the MSE of the per-axis scaled offset. The range and elevation are the feature columns
//! [`Feature::Range`] and [`Feature::Elevation`] of the cluster's points, recorded in the model
//! file's schema; training runs in the shared loop of [`crate::train`].

use candle_core::{Device, Tensor};
use mmuav_core::features::{mean, Feature, FeatureRow, FeatureSchema};
use mmuav_core::{Point, Vec3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::model::{positive_sizes, Network, Trained};
use crate::nn::loss::mse;
use crate::nn::Mlp;
use crate::params::{Init, Params};
use crate::train::{fit, split, Objective, Schedule, TrainEvent, Validation};

/// File name of the centre regressor's weights in a models directory.
pub const CENTRE_WEIGHTS: &str = "centre.safetensors";
/// File name of the centre regressor's config in a models directory.
pub const CENTRE_CONFIG: &str = "centre.json";
const PREDICT_CHUNK: usize = 512;
/// The feature columns of the cluster mean that the head sees (with `use_global`).
const GLOBALS: [Feature; 2] = [Feature::Range, Feature::Elevation];
const N_GLOBAL: usize = GLOBALS.len();

/// Architecture of the centre regressor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CentreConfig {
    /// Points per cluster after resampling.
    pub n_points: usize,
    /// Widths of the shared per-point MLP.
    pub mlp1: usize,
    pub mlp2: usize,
    /// Hidden width of the head.
    pub head_hidden: usize,
    /// Feed the mean's range and elevation to the head.
    pub use_global: bool,
    /// Work in the frame rotated about z to the mean's azimuth.
    pub azimuth_align: bool,
}

impl Default for CentreConfig {
    fn default() -> Self {
        Self {
            n_points: 32,
            mlp1: 32,
            mlp2: 64,
            head_hidden: 64,
            use_global: true,
            azimuth_align: true,
        }
    }
}

impl CentreConfig {
    fn validate(&self) -> Result<()> {
        let sizes = [self.n_points, self.mlp1, self.mlp2, self.head_hidden];
        positive_sizes("centre regressor sizes", &sizes)
    }

    fn head_in(&self) -> usize {
        self.mlp2 + if self.use_global { N_GLOBAL } else { 0 }
    }
}

/// How to train the centre regressor: the shared [`Schedule`].
pub type CentreTrainConfig = Schedule;

/// Input and output scaling learnt from the training set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CentreNorm {
    /// Relative point coordinates are divided by this (their RMS), metres.
    pub point_scale: f32,
    /// Mean and std of `[range, elevation]` of the cluster means.
    pub global_mean: [f32; 2],
    pub global_std: [f32; 2],
    /// The network predicts offset / target_scale (per axis, in the aligned frame).
    pub target_scale: [f32; 3],
}

/// A cluster prepared for the network.
struct Prepared {
    /// `n_points × 4`: scaled x, y, z and a constant 1 (the first layer's bias input).
    points: Vec<f32>,
    /// The [`GLOBALS`] columns, raw.
    global: [f32; N_GLOBAL],
    /// Azimuth of the mean (0 without alignment).
    azimuth: f64,
}

/// Rotation about z by `-azimuth` (into the aligned frame).
fn to_aligned(v: Vec3, azimuth: f64) -> Vec3 {
    let (s, c) = azimuth.sin_cos();
    Vec3::new(c * v.x + s * v.y, -s * v.x + c * v.y, v.z)
}

/// Rotation about z by `+azimuth` (back to the rig frame).
fn from_aligned(v: Vec3, azimuth: f64) -> Vec3 {
    let (s, c) = azimuth.sin_cos();
    Vec3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
}

/// Relative, aligned (unscaled) points resampled to `n`, plus the global inputs and azimuth.
fn prepare(cfg: &CentreConfig, points: &[Point], point_scale: f32) -> Option<Prepared> {
    let (row, m) = FeatureRow::of_points(points)?;
    let azimuth = if cfg.azimuth_align {
        m.y.atan2(m.x)
    } else {
        0.0
    };
    let k = points.len();
    let n = cfg.n_points;
    let mut out = Vec::with_capacity(n * 4);
    for i in 0..n {
        let j = if k >= n { i * k / n } else { i % k };
        let d = to_aligned(points[j] - m, azimuth);
        for v in [d.x, d.y, d.z] {
            out.push((v / f64::from(point_scale)) as f32);
        }
        out.push(1.0);
    }
    Some(Prepared {
        points: out,
        global: GLOBALS.map(|f| row[f]),
        azimuth,
    })
}

/// The shared per-point MLP `4 -> mlp1 -> mlp2` (the first layer's bias is the last row of
/// `point.w1`: the points carry a constant 1).
#[derive(Debug, Clone)]
struct PointMlp {
    w1: Tensor,
    w2: Tensor,
    b2: Tensor,
}

impl PointMlp {
    fn new(p: &mut Params, prefix: &str, mlp1: usize, mlp2: usize) -> Result<Self> {
        p.scoped(prefix, |p| {
            Ok(Self {
                w1: p.get("w1", &[4, mlp1], Init::FanIn(3))?,
                w2: p.get("w2", &[mlp1, mlp2], Init::FanIn(mlp1))?,
                b2: p.get("b2", &[mlp2], Init::Zeros)?,
            })
        })
    }

    /// `points: [B, N, 4]` -> the max-pooled descriptor `[B, mlp2]`. The second layer's bias
    /// and ReLU are applied after the max-pool, which gives the same result
    /// (`max_n relu(z_n + b) = relu(max_n z_n + b)`) at a fraction of the cost.
    fn forward(&self, points: &Tensor) -> Result<Tensor> {
        let (b, n, _) = points.dims3()?;
        let x = points.reshape((b * n, 4))?;
        let x = x.matmul(&self.w1)?.relu()?.matmul(&self.w2)?;
        let width = x.dim(1)?;
        Ok(x.reshape((b, n, width))?
            .max(1)?
            .broadcast_add(&self.b2)?
            .relu()?)
    }
}

/// The centre regressor's layers.
#[derive(Debug, Clone)]
pub struct CentreNet {
    point: PointMlp,
    head: Mlp,
}

impl CentreNet {
    /// `points: [B, N, 4]`, `global: Option<[B, 2]>` -> scaled offsets `[B, 3]`.
    fn forward(&self, points: &Tensor, global: Option<&Tensor>) -> Result<Tensor> {
        let pooled = self.point.forward(points)?;
        let head_in = match global {
            Some(g) => Tensor::cat(&[&pooled, g], 1)?,
            None => pooled,
        };
        self.head.forward(&head_in)
    }
}

impl Network for CentreNet {
    type Config = CentreConfig;
    type Norm = CentreNorm;
    const WEIGHTS: &'static str = CENTRE_WEIGHTS;
    const CONFIG: &'static str = CENTRE_CONFIG;

    fn schema(_config: &CentreConfig) -> FeatureSchema {
        FeatureSchema::of(&GLOBALS)
    }

    fn check(config: &CentreConfig, n: &CentreNorm) -> std::result::Result<(), String> {
        config.validate().map_err(|e| e.to_string())?;
        let positive = |v: f32| v.is_finite() && v > 0.0;
        if !(positive(n.point_scale)
            && n.global_std.iter().all(|v| positive(*v))
            && n.target_scale.iter().all(|v| positive(*v))
            && n.global_mean.iter().all(|v| v.is_finite()))
        {
            return Err("norm has non-finite or non-positive values".into());
        }
        Ok(())
    }

    fn build(config: &CentreConfig, p: &mut Params) -> Result<Self> {
        Ok(Self {
            point: PointMlp::new(p, "point", config.mlp1, config.mlp2)?,
            head: Mlp::new(p, "head", config.head_in(), config.head_hidden, 3)?,
        })
    }
}

/// Stacks prepared clusters into network inputs.
fn batch_tensors(
    cfg: &CentreConfig,
    norm: &CentreNorm,
    items: &[&Prepared],
) -> Result<(Tensor, Option<Tensor>)> {
    let b = items.len();
    let mut pts = Vec::with_capacity(b * cfg.n_points * 4);
    let mut glob = Vec::with_capacity(b * N_GLOBAL);
    for p in items {
        pts.extend_from_slice(&p.points);
        for j in 0..N_GLOBAL {
            glob.push((p.global[j] - norm.global_mean[j]) / norm.global_std[j]);
        }
    }
    let pts = Tensor::from_vec(pts, (b, cfg.n_points, 4), &Device::Cpu)?;
    let glob = if cfg.use_global {
        Some(Tensor::from_vec(glob, (b, N_GLOBAL), &Device::Cpu)?)
    } else {
        None
    };
    Ok((pts, glob))
}

/// RMS of values, or 1 when (nearly) zero.
fn rms_or_one(sum2: f64, n: usize) -> f32 {
    let r = (sum2 / n.max(1) as f64).sqrt();
    if r > 1e-9 && r.is_finite() {
        r as f32
    } else {
        1.0
    }
}

/// Mean and std (floored to 1 when degenerate) of a column.
fn mean_std(values: &[f32]) -> (f32, f32) {
    let n = values.len().max(1) as f64;
    let m = values.iter().map(|x| f64::from(*x)).sum::<f64>() / n;
    let v = values
        .iter()
        .map(|x| (f64::from(*x) - m).powi(2))
        .sum::<f64>()
        / n;
    let sd = v.sqrt();
    (m as f32, if sd > 1e-9 { sd as f32 } else { 1.0 })
}

impl CentreNorm {
    /// The scaling of the training samples `train`: RMS of the relative point coordinates,
    /// mean/std of the global inputs, per-axis RMS of the aligned targets.
    fn from_training(train: &[usize], prepared: &[Option<Prepared>], targets: &[Vec3]) -> Self {
        let mut sum2 = 0f64;
        let mut cnt = 0usize;
        let mut tsum2 = [0f64; 3];
        for &i in train {
            if let Some(p) = &prepared[i] {
                for q in p.points.chunks_exact(4) {
                    sum2 += q[..3].iter().map(|v| f64::from(*v).powi(2)).sum::<f64>();
                    cnt += 3;
                }
            }
            for (a, s) in tsum2.iter_mut().enumerate() {
                *s += targets[i][a].powi(2);
            }
        }
        let globals = |j: usize| -> Vec<f32> {
            train
                .iter()
                .filter_map(|&i| prepared[i].as_ref().map(|p| p.global[j]))
                .collect()
        };
        let (gm0, gs0) = mean_std(&globals(0));
        let (gm1, gs1) = mean_std(&globals(1));
        Self {
            point_scale: rms_or_one(sum2, cnt),
            global_mean: [gm0, gm1],
            global_std: [gs0, gs1],
            target_scale: tsum2.map(|s| rms_or_one(s, train.len())),
        }
    }
}

/// Network inputs and scaled targets of some samples.
type Inputs = (Tensor, Option<Tensor>, Tensor);

/// Training on prepared clusters: MSE of the scaled offsets.
struct CentreObjective<'a> {
    config: &'a CentreConfig,
    norm: &'a CentreNorm,
    /// Scaled, aligned clusters (`None` without points).
    prepared: Vec<Option<Prepared>>,
    /// Aligned targets over `norm.target_scale`.
    targets: Vec<[f32; 3]>,
    val: Option<Inputs>,
    /// `norm.target_scale` as a tensor.
    scale: Tensor,
}

impl CentreObjective<'_> {
    fn gather(&self, ids: &[usize]) -> Result<Inputs> {
        let items: Vec<&Prepared> = ids
            .iter()
            .filter_map(|&i| self.prepared[i].as_ref())
            .collect();
        let (p, g) = batch_tensors(self.config, self.norm, &items)?;
        let t: Vec<f32> = ids.iter().flat_map(|&i| self.targets[i]).collect();
        let t = Tensor::from_vec(t, (ids.len(), 3), &Device::Cpu)?;
        Ok((p, g, t))
    }
}

impl Objective<CentreNet> for CentreObjective<'_> {
    fn loss(
        &mut self,
        net: &CentreNet,
        ids: &[usize],
        _: &mut ChaCha8Rng,
    ) -> Result<Option<Tensor>> {
        let (p, g, t) = self.gather(ids)?;
        let pred = net.forward(&p, g.as_ref())?;
        mse(&pred, &t).map(Some)
    }

    fn validate(&mut self, net: &CentreNet) -> Result<Validation> {
        let Some((p, g, t)) = &self.val else {
            return Err(LearnError::Data("no validation samples".into()));
        };
        let pred = net.forward(p, g.as_ref())?;
        let loss = mse(&pred, t)?.to_scalar::<f32>()?;
        let err = (pred - t)?.broadcast_mul(&self.scale)?;
        let rmse = (err.sqr()?.sum(1)?.mean_all()?.to_scalar::<f32>()?).sqrt();
        Ok(Validation {
            loss,
            metrics: None,
            rmse: Some(rmse),
            accuracy: None,
        })
    }
}

/// A trained centre regressor.
pub type CentreRegressor = Trained<CentreNet>;

impl Trained<CentreNet> {
    /// Trains on `(cluster points, true centre − geometric mean of the points)` samples.
    /// Samples without points are skipped.
    pub fn fit(
        samples: &[(Vec<Point>, Vec3)],
        config: &CentreConfig,
        train: &CentreTrainConfig,
        progress: &mut dyn FnMut(TrainEvent),
    ) -> Result<Self> {
        config.validate()?;
        train.validate()?;
        let finite = |(pts, t): &(Vec<Point>, Vec3)| {
            !pts.is_empty()
                && t.iter().all(|v| v.is_finite())
                && pts.iter().all(|p| p.coords.iter().all(|v| v.is_finite()))
        };
        let usable: Vec<usize> = (0..samples.len())
            .filter(|&i| finite(&samples[i]))
            .collect();
        if usable.len() < 2 {
            return Err(LearnError::Data(format!(
                "the centre regressor needs at least 2 samples with points, got {}",
                usable.len()
            )));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(train.seed);
        let parts = split::shuffled(usable, train.val_fraction, &mut rng);

        // Unscaled preparation, then the norm from the training part.
        let mut prepared: Vec<Option<Prepared>> = samples
            .iter()
            .map(|(pts, _)| prepare(config, pts, 1.0))
            .collect();
        let aligned: Vec<Vec3> = samples
            .iter()
            .zip(&prepared)
            .map(|((_, t), p)| p.as_ref().map_or(*t, |p| to_aligned(*t, p.azimuth)))
            .collect();
        let norm = CentreNorm::from_training(&parts.train, &prepared, &aligned);
        for p in prepared.iter_mut().flatten() {
            for q in p.points.chunks_exact_mut(4) {
                for v in &mut q[..3] {
                    *v /= norm.point_scale;
                }
            }
        }
        let s = norm.target_scale;
        let targets = aligned
            .iter()
            .map(|t| [0, 1, 2].map(|a| (t[a] / f64::from(s[a])) as f32))
            .collect();
        let mut objective = CentreObjective {
            config,
            norm: &norm,
            prepared,
            targets,
            val: None,
            scale: Tensor::from_vec(s.to_vec(), 3, &Device::Cpu)?,
        };
        if !parts.val.is_empty() {
            objective.val = Some(objective.gather(&parts.val)?);
        }
        let n_val = parts.val.len();
        let net = fit(
            config,
            train,
            parts.train,
            n_val,
            &mut rng,
            &mut objective,
            progress,
        )?;
        Ok(Trained::new(config.clone(), norm, net))
    }

    /// Offset from each cluster's geometric mean to its estimated true centre (zero for an
    /// empty cluster).
    pub fn predict(&self, clusters: &[&[Point]]) -> Result<Vec<Vec3>> {
        let mut out = Vec::with_capacity(clusters.len());
        for chunk in clusters.chunks(PREDICT_CHUNK) {
            let prepared: Vec<Option<Prepared>> = chunk
                .iter()
                .map(|pts| prepare(&self.config, pts, self.norm.point_scale))
                .collect();
            let items: Vec<&Prepared> = prepared.iter().flatten().collect();
            let mut pred = Vec::new().into_iter();
            if !items.is_empty() {
                let (p, g) = batch_tensors(&self.config, &self.norm, &items)?;
                let y = self.net.forward(&p, g.as_ref())?;
                pred = y.to_vec2::<f32>()?.into_iter();
            }
            for p in &prepared {
                match p {
                    None => out.push(Vec3::zeros()),
                    Some(p) => {
                        let y = pred.next().unwrap_or_default();
                        let s = self.norm.target_scale;
                        let v = Vec3::new(
                            f64::from(y.first().copied().unwrap_or(0.0) * s[0]),
                            f64::from(y.get(1).copied().unwrap_or(0.0) * s[1]),
                            f64::from(y.get(2).copied().unwrap_or(0.0) * s[2]),
                        );
                        out.push(from_aligned(v, p.azimuth));
                    }
                }
            }
        }
        Ok(out)
    }

    /// Estimated true centres: geometric mean plus predicted offset (`None` for an empty
    /// cluster).
    pub fn predict_centres(&self, clusters: &[&[Point]]) -> Result<Vec<Option<Point>>> {
        let offsets = self.predict(clusters)?;
        Ok(clusters
            .iter()
            .zip(offsets)
            .map(|(pts, d)| mean(pts.iter()).map(|m| m + d))
            .collect())
    }
}
