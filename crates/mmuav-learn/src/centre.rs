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
//! the MSE of the per-axis scaled offset.

use std::path::Path;

use candle_core::{Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use mmuav_core::{Point, Vec3};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::nn::{linear, mse, restore, snapshot, EpochReport, TrainEvent};
use crate::store::{
    load_json, save_json, save_tensors, FileSource, Init, ParamSource, RandomSource,
};

/// File name of the centre regressor's weights in a models directory.
pub const CENTRE_WEIGHTS: &str = "centre.safetensors";
/// File name of the centre regressor's config in a models directory.
pub const CENTRE_CONFIG: &str = "centre.json";
const FORMAT: u32 = 1;
const PREDICT_CHUNK: usize = 512;
const N_GLOBAL: usize = 2;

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
        if self.n_points == 0 || self.mlp1 == 0 || self.mlp2 == 0 || self.head_hidden == 0 {
            return Err(LearnError::Config(
                "centre regressor sizes must be positive".into(),
            ));
        }
        Ok(())
    }

    fn head_in(&self) -> usize {
        self.mlp2 + if self.use_global { N_GLOBAL } else { 0 }
    }
}

/// How to train the centre regressor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CentreTrainConfig {
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    pub weight_decay: f64,
    /// Fraction held out for validation (0 = none: fixed epochs).
    pub val_fraction: f64,
    /// Stop after this many epochs without a better validation loss.
    pub patience: Option<usize>,
    pub seed: u64,
}

impl Default for CentreTrainConfig {
    fn default() -> Self {
        Self {
            epochs: 30,
            batch_size: 64,
            learning_rate: 3e-3,
            weight_decay: 1e-4,
            val_fraction: 0.2,
            patience: Some(6),
            seed: 0,
        }
    }
}

impl CentreTrainConfig {
    fn validate(&self) -> Result<()> {
        if self.epochs == 0 || self.batch_size == 0 {
            return Err(LearnError::Config(
                "epochs and batch_size must be positive".into(),
            ));
        }
        if !(self.learning_rate > 0.0 && self.learning_rate.is_finite()) {
            return Err(LearnError::Config("learning_rate must be > 0".into()));
        }
        if !(0.0..1.0).contains(&self.val_fraction) {
            return Err(LearnError::Config("val_fraction must lie in [0, 1)".into()));
        }
        Ok(())
    }
}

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
    /// `[range, elevation]`, raw.
    global: [f32; 2],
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

/// Geometric mean of points, `None` when empty.
fn mean_of(points: &[Point]) -> Option<Point> {
    if points.is_empty() {
        return None;
    }
    let sum: Vec3 = points.iter().map(|p| p.coords).sum();
    Some(Point::from(sum / points.len() as f64))
}

/// Relative, aligned (unscaled) points resampled to `n`, plus the global inputs and azimuth.
fn prepare(cfg: &CentreConfig, points: &[Point], point_scale: f32) -> Option<Prepared> {
    let m = mean_of(points)?;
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
    let horiz = m.x.hypot(m.y);
    Some(Prepared {
        points: out,
        global: [m.coords.norm() as f32, m.z.atan2(horiz) as f32],
        azimuth,
    })
}

#[derive(Debug, Clone)]
struct Weights {
    pw1: Tensor,
    pw2: Tensor,
    pb2: Tensor,
    hw1: Tensor,
    hb1: Tensor,
    hw2: Tensor,
    hb2: Tensor,
}

impl Weights {
    fn build(cfg: &CentreConfig, src: &mut dyn ParamSource) -> Result<Self> {
        let (a, b, h, hin) = (cfg.mlp1, cfg.mlp2, cfg.head_hidden, cfg.head_in());
        Ok(Self {
            pw1: src.param("point.w1", &[4, a], Init::FanIn(3))?,
            pw2: src.param("point.w2", &[a, b], Init::FanIn(a))?,
            pb2: src.param("point.b2", &[b], Init::Zeros)?,
            hw1: src.param("head.w1", &[hin, h], Init::FanIn(hin))?,
            hb1: src.param("head.b1", &[h], Init::Zeros)?,
            hw2: src.param("head.w2", &[h, 3], Init::FanIn(h))?,
            hb2: src.param("head.b2", &[3], Init::Zeros)?,
        })
    }

    fn named(&self) -> [(&'static str, &Tensor); 7] {
        [
            ("point.w1", &self.pw1),
            ("point.w2", &self.pw2),
            ("point.b2", &self.pb2),
            ("head.w1", &self.hw1),
            ("head.b1", &self.hb1),
            ("head.w2", &self.hw2),
            ("head.b2", &self.hb2),
        ]
    }

    fn detached(&self) -> Self {
        let d = |t: &Tensor| t.detach();
        Self {
            pw1: d(&self.pw1),
            pw2: d(&self.pw2),
            pb2: d(&self.pb2),
            hw1: d(&self.hw1),
            hb1: d(&self.hb1),
            hw2: d(&self.hw2),
            hb2: d(&self.hb2),
        }
    }

    /// `points: [B, N, 4]`, `global: Option<[B, 2]>` -> scaled offsets `[B, 3]`.
    ///
    /// The first layer's bias is the last row of `point.w1` (the points carry a constant 1).
    /// The second layer's bias and ReLU are applied after the max-pool, which gives the same
    /// result (`max_n relu(z_n + b) = relu(max_n z_n + b)`) at a fraction of the cost.
    fn forward(&self, points: &Tensor, global: Option<&Tensor>) -> Result<Tensor> {
        let (b, n, _) = points.dims3()?;
        let x = points.reshape((b * n, 4))?;
        let x = x.matmul(&self.pw1)?.relu()?.matmul(&self.pw2)?;
        let width = x.dim(1)?;
        let pooled = x
            .reshape((b, n, width))?
            .max(1)?
            .broadcast_add(&self.pb2)?
            .relu()?;
        let head_in = match global {
            Some(g) => Tensor::cat(&[&pooled, g], 1)?,
            None => pooled,
        };
        let h = linear(&head_in, &self.hw1, &self.hb1)?.relu()?;
        linear(&h, &self.hw2, &self.hb2)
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

#[derive(Serialize, Deserialize)]
struct CentreFile {
    format: u32,
    config: CentreConfig,
    norm: CentreNorm,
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

/// A trained centre regressor.
#[derive(Debug, Clone)]
pub struct CentreRegressor {
    config: CentreConfig,
    norm: CentreNorm,
    weights: Weights,
}

impl CentreRegressor {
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
        let usable: Vec<usize> = (0..samples.len())
            .filter(|&i| {
                !samples[i].0.is_empty()
                    && samples[i].1.iter().all(|v| v.is_finite())
                    && samples[i]
                        .0
                        .iter()
                        .all(|p| p.coords.iter().all(|v| v.is_finite()))
            })
            .collect();
        if usable.len() < 2 {
            return Err(LearnError::Data(format!(
                "the centre regressor needs at least 2 samples with points, got {}",
                usable.len()
            )));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(train.seed);
        let mut idx = usable;
        idx.shuffle(&mut rng);
        let n_val = ((idx.len() as f64 * train.val_fraction).round() as usize).min(idx.len() - 1);
        let (val_idx, train_idx) = idx.split_at(n_val);

        // Unscaled preparation, then the norm from the training part.
        let prepared: Vec<Option<Prepared>> = samples
            .iter()
            .map(|(pts, _)| prepare(config, pts, 1.0))
            .collect();
        let targets_aligned: Vec<Vec3> = samples
            .iter()
            .zip(&prepared)
            .map(|((_, t), p)| p.as_ref().map_or(*t, |p| to_aligned(*t, p.azimuth)))
            .collect();
        let mut sum2 = 0f64;
        let mut cnt = 0usize;
        let mut tsum2 = [0f64; 3];
        for &i in train_idx {
            if let Some(p) = &prepared[i] {
                for q in p.points.chunks_exact(4) {
                    sum2 += q[..3].iter().map(|v| f64::from(*v).powi(2)).sum::<f64>();
                    cnt += 3;
                }
            }
            for (a, s) in tsum2.iter_mut().enumerate() {
                *s += targets_aligned[i][a].powi(2);
            }
        }
        let point_scale = rms_or_one(sum2, cnt);
        let globals = |j: usize| -> Vec<f32> {
            train_idx
                .iter()
                .filter_map(|&i| prepared[i].as_ref().map(|p| p.global[j]))
                .collect()
        };
        let (gm0, gs0) = mean_std(&globals(0));
        let (gm1, gs1) = mean_std(&globals(1));
        let norm = CentreNorm {
            point_scale,
            global_mean: [gm0, gm1],
            global_std: [gs0, gs1],
            target_scale: tsum2.map(|s| rms_or_one(s, train_idx.len())),
        };
        let mut prepared = prepared;
        for p in prepared.iter_mut().flatten() {
            for q in p.points.chunks_exact_mut(4) {
                for v in &mut q[..3] {
                    *v /= point_scale;
                }
            }
        }
        let target_scaled = |i: usize| -> [f32; 3] {
            let t = targets_aligned[i];
            [0, 1, 2].map(|a| (t[a] / f64::from(norm.target_scale[a])) as f32)
        };

        let mut src = RandomSource {
            rng: &mut rng,
            vars: Vec::new(),
        };
        let weights = Weights::build(config, &mut src)?;
        let vars = src.vars;
        let mut opt = AdamW::new(
            vars.clone(),
            ParamsAdamW {
                lr: train.learning_rate,
                weight_decay: train.weight_decay,
                ..ParamsAdamW::default()
            },
        )?;
        let batches = train_idx.len().div_ceil(train.batch_size);
        progress(TrainEvent::Start {
            n_train: train_idx.len(),
            n_val: val_idx.len(),
            batches_per_epoch: batches,
            epochs: train.epochs,
        });

        let gather = |ids: &[usize]| -> Result<(Tensor, Option<Tensor>, Tensor)> {
            let items: Vec<&Prepared> = ids.iter().filter_map(|&i| prepared[i].as_ref()).collect();
            let (p, g) = batch_tensors(config, &norm, &items)?;
            let t: Vec<f32> = ids.iter().flat_map(|&i| target_scaled(i)).collect();
            let t = Tensor::from_vec(t, (ids.len(), 3), &Device::Cpu)?;
            Ok((p, g, t))
        };
        let val_data = if val_idx.is_empty() {
            None
        } else {
            Some(gather(val_idx)?)
        };
        let scale = Tensor::from_vec(norm.target_scale.to_vec(), 3, &Device::Cpu)?;

        let mut order = train_idx.to_vec();
        let mut best: Option<(f32, usize, Vec<Tensor>)> = None;
        let mut since_best = 0usize;
        for epoch in 1..=train.epochs {
            order.shuffle(&mut rng);
            let mut loss_sum = 0f64;
            for (bi, chunk) in order.chunks(train.batch_size).enumerate() {
                let (p, g, t) = gather(chunk)?;
                let pred = weights.forward(&p, g.as_ref())?;
                let loss = mse(&pred, &t)?;
                opt.backward_step(&loss)?;
                let l = loss.to_scalar::<f32>()?;
                loss_sum += f64::from(l);
                progress(TrainEvent::Batch {
                    epoch,
                    batch: bi + 1,
                    batches,
                    loss: l,
                });
            }
            let train_loss = (loss_sum / batches.max(1) as f64) as f32;
            let (val_loss, val_rmse) = match &val_data {
                None => (None, None),
                Some((p, g, t)) => {
                    let pred = weights.detached().forward(p, g.as_ref())?;
                    let l = mse(&pred, t)?.to_scalar::<f32>()?;
                    let err = (pred - t)?.broadcast_mul(&scale)?;
                    let rmse = (err.sqr()?.sum(1)?.mean_all()?.to_scalar::<f32>()?).sqrt();
                    (Some(l), Some(rmse))
                }
            };
            let score = val_loss.unwrap_or(train_loss);
            let is_best = match &best {
                None => true,
                Some((b, _, _)) => val_loss.is_none() || score < *b,
            };
            if is_best {
                best = Some((score, epoch, snapshot(&vars)?));
                since_best = 0;
            } else {
                since_best += 1;
            }
            progress(TrainEvent::Epoch(EpochReport {
                epoch,
                epochs: train.epochs,
                train_loss,
                val_loss,
                val_metrics: None,
                val_rmse,
                best: is_best,
            }));
            if let (Some(pat), Some((_, best_epoch, _))) = (train.patience, &best) {
                if val_loss.is_some() && since_best >= pat && epoch < train.epochs {
                    progress(TrainEvent::EarlyStop {
                        epoch,
                        best_epoch: *best_epoch,
                    });
                    break;
                }
            }
        }
        if let Some((_, _, snap)) = &best {
            restore(&vars, snap)?;
        }
        Ok(Self {
            config: config.clone(),
            norm,
            weights: weights.detached(),
        })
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
                let y = self.weights.forward(&p, g.as_ref())?;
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
            .map(|(pts, d)| mean_of(pts).map(|m| m + d))
            .collect())
    }

    pub fn config(&self) -> &CentreConfig {
        &self.config
    }

    pub fn norm(&self) -> &CentreNorm {
        &self.norm
    }

    /// Writes `centre.safetensors` and `centre.json` into `dir` (atomically each).
    pub fn save(&self, dir: &Path) -> Result<()> {
        self.save_files(&dir.join(CENTRE_WEIGHTS), &dir.join(CENTRE_CONFIG))
    }

    pub fn save_files(&self, weights: &Path, config: &Path) -> Result<()> {
        save_tensors(weights, &self.weights.named())?;
        save_json(
            config,
            &CentreFile {
                format: FORMAT,
                config: self.config.clone(),
                norm: self.norm.clone(),
            },
        )
    }

    /// Loads a regressor saved by [`CentreRegressor::save`] from `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        Self::load_files(&dir.join(CENTRE_WEIGHTS), &dir.join(CENTRE_CONFIG))
    }

    /// Loads from the weights and config files; errors name the file at fault.
    pub fn load_files(weights: &Path, config: &Path) -> Result<Self> {
        let file: CentreFile = load_json(config)?;
        let bad = |msg: String| LearnError::Config(format!("{}: {msg}", config.display()));
        if file.format != FORMAT {
            return Err(bad(format!("unsupported format {}", file.format)));
        }
        file.config.validate().map_err(|e| bad(e.to_string()))?;
        let n = &file.norm;
        let positive = |v: f32| v.is_finite() && v > 0.0;
        if !(positive(n.point_scale)
            && n.global_std.iter().all(|v| positive(*v))
            && n.target_scale.iter().all(|v| positive(*v))
            && n.global_mean.iter().all(|v| v.is_finite()))
        {
            return Err(bad("norm has non-finite or non-positive values".into()));
        }
        let mut src = FileSource::open(weights)?;
        let w = Weights::build(&file.config, &mut src)?;
        Ok(Self {
            config: file.config,
            norm: file.norm,
            weights: w,
        })
    }
}
