//! Attention-LSTM cluster classifier: is this cluster, followed through a window of frames, a
//! UAV?
//!
//! Input is a cluster's per-frame feature sequence ([`ClusterSeq::features`]): all 15 columns
//! or only the original code's first nine ([`FeatureSet`]). Each column is standardised with the
//! mean/std of the training set's non-empty frames; empty frames become all zeros, and a 16th
//! (or 10th) input flag marks whether the frame had points. An LSTM
//! ([`crate::nn::lstm_sequence`]) runs over the frames, attention pooling
//! ([`crate::nn::attention_pool`]) combines all hidden states (padded steps masked out), and an
//! MLP head gives one logit. Training uses AdamW on class-weighted binary cross-entropy with
//! time reversal, frame dropout and rotation about z as augmentations, a stratified validation
//! split and early stopping on the validation loss (the best epoch's weights are kept).
//!
//! Everything random (initial weights, split, shuffling, augmentations) comes from one
//! `ChaCha8Rng` seeded from [`ClassifierTrainConfig::seed`]: the same data and seed give the
//! same weights.

use std::path::Path;

use candle_core::{Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use mmuav_detect::{ClusterSeq, FrameFeatures, N_FEATURES, N_ORIGINAL_FEATURES};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::nn::{
    attention_pool, linear, lstm_sequence, restore, sigmoid_f32, snapshot, squeeze_last,
    to_vec_flat, weighted_bce_with_logits, ClassMetrics, EpochReport, TrainEvent, MASKED,
};
use crate::store::{
    load_json, save_json, save_tensors, FileSource, Init, ParamSource, RandomSource,
};

/// File name of the classifier's weights in a models directory.
pub const CLASSIFIER_WEIGHTS: &str = "classifier.safetensors";
/// File name of the classifier's config in a models directory.
pub const CLASSIFIER_CONFIG: &str = "classifier.json";
const FORMAT: u32 = 1;
/// Sequences per inference batch.
const PREDICT_CHUNK: usize = 512;
/// Column of `ln(1 + count)` in a feature row: 0 marks an empty frame.
const COUNT_COLUMN: usize = 9;

/// Which feature columns the classifier sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureSet {
    /// The original code's nine: mean, std and extent of x, y, z.
    Original,
    /// All fifteen (adds count, range, elevation, velocity).
    #[default]
    Full,
}

impl FeatureSet {
    /// Number of feature columns used (without the empty-frame flag).
    pub fn n_features(self) -> usize {
        match self {
            FeatureSet::Original => N_ORIGINAL_FEATURES,
            FeatureSet::Full => N_FEATURES,
        }
    }
}

/// Architecture of the classifier.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ClassifierConfig {
    pub features: FeatureSet,
    /// LSTM hidden size (the original uses 64; 32 is the default here for speed).
    pub hidden: usize,
    /// Attention projection size `A` in `vᵀ tanh(W h + b)`.
    pub attention: usize,
    /// Hidden width of the MLP head.
    pub head_hidden: usize,
}

impl Default for ClassifierConfig {
    fn default() -> Self {
        Self {
            features: FeatureSet::Full,
            hidden: 32,
            attention: 32,
            head_hidden: 32,
        }
    }
}

impl ClassifierConfig {
    /// The original code's network: nine features, hidden size 64.
    pub fn original() -> Self {
        Self {
            features: FeatureSet::Original,
            hidden: 64,
            attention: 64,
            head_hidden: 64,
        }
    }

    fn validate(&self) -> Result<()> {
        if self.hidden == 0 || self.attention == 0 || self.head_hidden == 0 {
            return Err(LearnError::Config(
                "classifier layer sizes must be positive".into(),
            ));
        }
        Ok(())
    }

    /// Network input width: the features plus the empty-frame flag.
    fn input_dim(&self) -> usize {
        self.features.n_features() + 1
    }
}

/// Per-column standardisation computed on the training set's non-empty frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeatureNorm {
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
}

impl FeatureNorm {
    /// Mean and std of the first `n` columns over the non-empty frames of `seqs` (std floored;
    /// a constant column gets std 1).
    pub fn from_sequences<'a>(seqs: impl Iterator<Item = &'a ClusterSeq>, n: usize) -> Self {
        let mut sum = vec![0f64; n];
        let mut sum2 = vec![0f64; n];
        let mut count = 0usize;
        for s in seqs {
            for row in s.features() {
                if row[COUNT_COLUMN] <= 0.0 {
                    continue;
                }
                count += 1;
                for j in 0..n {
                    let v = f64::from(row[j]);
                    sum[j] += v;
                    sum2[j] += v * v;
                }
            }
        }
        let c = count.max(1) as f64;
        let mean: Vec<f64> = sum.iter().map(|s| s / c).collect();
        let std = sum2
            .iter()
            .zip(&mean)
            .map(|(s2, m)| {
                let sd = (s2 / c - m * m).max(0.0).sqrt();
                if sd > 1e-6 {
                    sd as f32
                } else {
                    1.0
                }
            })
            .collect();
        Self {
            mean: mean.iter().map(|m| *m as f32).collect(),
            std,
        }
    }
}

/// Augmentations applied to each training sequence, freshly drawn every epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Augment {
    /// Probability of time reversal ([`ClusterSeq::reversed`]).
    pub reverse_prob: f64,
    /// Probability that frame dropout is applied to a sequence.
    pub dropout_prob: f64,
    /// When applied, each frame is dropped with this probability (at least one non-empty frame
    /// is kept).
    pub frame_drop: f64,
    /// Rotation about z uniform in ±this, radians (0 = off).
    pub max_rotation: f64,
}

impl Default for Augment {
    fn default() -> Self {
        Self {
            reverse_prob: 0.5,
            dropout_prob: 0.5,
            frame_drop: 0.15,
            max_rotation: std::f64::consts::PI,
        }
    }
}

impl Augment {
    /// No augmentation at all.
    pub fn none() -> Self {
        Self {
            reverse_prob: 0.0,
            dropout_prob: 0.0,
            frame_drop: 0.0,
            max_rotation: 0.0,
        }
    }

    fn validate(&self) -> Result<()> {
        let p = |v: f64| (0.0..=1.0).contains(&v);
        if !(p(self.reverse_prob) && p(self.dropout_prob) && p(self.frame_drop)) {
            return Err(LearnError::Config(
                "augmentation probabilities must lie in [0, 1]".into(),
            ));
        }
        if !(self.max_rotation.is_finite() && self.max_rotation >= 0.0) {
            return Err(LearnError::Config(
                "max_rotation must be finite and >= 0".into(),
            ));
        }
        Ok(())
    }

    /// One augmented copy of `seq`.
    pub fn apply(&self, seq: &ClusterSeq, rng: &mut ChaCha8Rng) -> ClusterSeq {
        let mut s = if self.max_rotation > 0.0 {
            seq.rotated_z(rng.random_range(-self.max_rotation..=self.max_rotation))
        } else {
            seq.clone()
        };
        if self.reverse_prob > 0.0 && rng.random_bool(self.reverse_prob) {
            s = s.reversed();
        }
        if self.frame_drop > 0.0 && self.dropout_prob > 0.0 && rng.random_bool(self.dropout_prob) {
            let keep: Vec<bool> = (0..s.frames.len())
                .map(|_| !rng.random_bool(self.frame_drop))
                .collect();
            let any_left = s.frames.iter().zip(&keep).any(|(f, k)| *k && !f.is_empty());
            if any_left {
                s = s.with_dropped(&keep);
            }
        }
        s
    }
}

/// How to train the classifier.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ClassifierTrainConfig {
    /// Maximum number of epochs.
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    pub weight_decay: f64,
    /// Fraction of each class held out for validation (0 = none: fixed epochs).
    pub val_fraction: f64,
    /// Stop after this many epochs without a better validation loss (`None`: never).
    pub patience: Option<usize>,
    /// Loss weight of UAV samples relative to clutter; `None`: #clutter / #UAV.
    pub pos_weight: Option<f32>,
    /// Decision threshold for the reported metrics.
    pub threshold: f32,
    pub seed: u64,
    pub augment: Augment,
}

impl Default for ClassifierTrainConfig {
    fn default() -> Self {
        Self {
            epochs: 30,
            batch_size: 64,
            learning_rate: 3e-3,
            weight_decay: 1e-4,
            val_fraction: 0.2,
            patience: Some(6),
            pos_weight: None,
            threshold: 0.5,
            seed: 0,
            augment: Augment::default(),
        }
    }
}

impl ClassifierTrainConfig {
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
        if let Some(w) = self.pos_weight {
            if !(w > 0.0 && w.is_finite()) {
                return Err(LearnError::Config("pos_weight must be > 0".into()));
            }
        }
        self.augment.validate()
    }
}

/// The classifier's parameters (weights stored as `[in, out]`).
#[derive(Debug, Clone)]
struct Weights {
    w_ih: Tensor,
    w_hh: Tensor,
    b: Tensor,
    att_w: Tensor,
    att_b: Tensor,
    att_v: Tensor,
    w1: Tensor,
    b1: Tensor,
    w2: Tensor,
    b2: Tensor,
}

impl Weights {
    fn build(cfg: &ClassifierConfig, src: &mut dyn ParamSource) -> Result<Self> {
        let (f, h, a, m) = (cfg.input_dim(), cfg.hidden, cfg.attention, cfg.head_hidden);
        Ok(Self {
            w_ih: src.param("lstm.w_ih", &[f, 4 * h], Init::FanIn(h))?,
            w_hh: src.param("lstm.w_hh", &[h, 4 * h], Init::FanIn(h))?,
            b: src.param("lstm.b", &[4 * h], Init::LstmBias(h))?,
            att_w: src.param("attention.w", &[h, a], Init::FanIn(h))?,
            att_b: src.param("attention.b", &[a], Init::Zeros)?,
            att_v: src.param("attention.v", &[a, 1], Init::FanIn(a))?,
            w1: src.param("head.w1", &[h, m], Init::FanIn(h))?,
            b1: src.param("head.b1", &[m], Init::Zeros)?,
            w2: src.param("head.w2", &[m, 1], Init::FanIn(m))?,
            b2: src.param("head.b2", &[1], Init::Zeros)?,
        })
    }

    fn named(&self) -> [(&'static str, &Tensor); 10] {
        [
            ("lstm.w_ih", &self.w_ih),
            ("lstm.w_hh", &self.w_hh),
            ("lstm.b", &self.b),
            ("attention.w", &self.att_w),
            ("attention.b", &self.att_b),
            ("attention.v", &self.att_v),
            ("head.w1", &self.w1),
            ("head.b1", &self.b1),
            ("head.w2", &self.w2),
            ("head.b2", &self.b2),
        ]
    }

    fn detached(&self) -> Self {
        let d = |t: &Tensor| t.detach();
        Self {
            w_ih: d(&self.w_ih),
            w_hh: d(&self.w_hh),
            b: d(&self.b),
            att_w: d(&self.att_w),
            att_b: d(&self.att_b),
            att_v: d(&self.att_v),
            w1: d(&self.w1),
            b1: d(&self.b1),
            w2: d(&self.w2),
            b2: d(&self.b2),
        }
    }

    /// Logits `[B]` and attention weights `[T, B, 1]`.
    fn forward(&self, x: &Tensor, mask: &Tensor) -> Result<(Tensor, Tensor)> {
        let hs = lstm_sequence(x, &self.w_ih, &self.w_hh, &self.b)?;
        let (pooled, att) = attention_pool(&hs, mask, &self.att_w, &self.att_b, &self.att_v)?;
        let hidden = linear(&pooled, &self.w1, &self.b1)?.relu()?;
        let z = linear(&hidden, &self.w2, &self.b2)?;
        Ok((squeeze_last(&z)?, att))
    }
}

/// A padded, time-major batch ready for the network.
struct Batch {
    /// `[T, B, F]`.
    x: Tensor,
    /// `[T, B, 1]` additive mask.
    mask: Tensor,
    /// Number of real steps of each sequence.
    lens: Vec<usize>,
}

/// Turns sequences into a padded batch (padding at the end of each sequence).
fn encode(
    cfg: &ClassifierConfig,
    norm: &FeatureNorm,
    seqs: &[&ClusterSeq],
) -> Result<Option<Batch>> {
    let feats: Vec<Vec<FrameFeatures>> = seqs.iter().map(|s| s.features()).collect();
    let t_max = feats.iter().map(Vec::len).max().unwrap_or(0);
    let b = seqs.len();
    if t_max == 0 || b == 0 {
        return Ok(None);
    }
    let nf = cfg.features.n_features();
    let fdim = nf + 1;
    let mut x = vec![0f32; t_max * b * fdim];
    let mut mask = vec![MASKED; t_max * b];
    for (bi, rows) in feats.iter().enumerate() {
        for (t, row) in rows.iter().enumerate() {
            mask[t * b + bi] = 0.0;
            if row[COUNT_COLUMN] <= 0.0 {
                continue;
            }
            let base = (t * b + bi) * fdim;
            for j in 0..nf {
                let v = (row[j] - norm.mean[j]) / norm.std[j];
                x[base + j] = if v.is_finite() { v } else { 0.0 };
            }
            x[base + nf] = 1.0;
        }
    }
    Ok(Some(Batch {
        x: Tensor::from_vec(x, (t_max, b, fdim), &Device::Cpu)?,
        mask: Tensor::from_vec(mask, (t_max, b, 1), &Device::Cpu)?,
        lens: feats.iter().map(Vec::len).collect(),
    }))
}

/// Logits of `seqs` (−∞ for sequences without frames), in batches.
fn logits_of(
    cfg: &ClassifierConfig,
    norm: &FeatureNorm,
    w: &Weights,
    seqs: &[&ClusterSeq],
) -> Result<Vec<f32>> {
    let mut out = Vec::with_capacity(seqs.len());
    for chunk in seqs.chunks(PREDICT_CHUNK) {
        match encode(cfg, norm, chunk)? {
            None => out.extend(std::iter::repeat_n(f32::NEG_INFINITY, chunk.len())),
            Some(batch) => {
                let (z, _) = w.forward(&batch.x, &batch.mask)?;
                let z = to_vec_flat(&z)?;
                out.extend(z.iter().zip(&batch.lens).map(|(z, &l)| {
                    if l == 0 {
                        f32::NEG_INFINITY
                    } else {
                        *z
                    }
                }));
            }
        }
    }
    Ok(out)
}

/// Weighted BCE of logits against labels, in plain numbers.
fn bce(logits: &[f32], labels: &[bool], pos_weight: f32) -> f32 {
    let mut num = 0f64;
    let mut den = 0f64;
    for (&z, &y) in logits.iter().zip(labels) {
        let w = if y { f64::from(pos_weight) } else { 1.0 };
        let z = f64::from(z);
        let y = if y { 1.0 } else { 0.0 };
        let l = z.max(0.0) - y * z + (-z.abs()).exp().ln_1p();
        num += w * l;
        den += w;
    }
    if den > 0.0 {
        (num / den) as f32
    } else {
        0.0
    }
}

/// Stratified split of sample indices into (train, validation).
fn split(
    labels: &[bool],
    idx: Vec<usize>,
    val_fraction: f64,
    rng: &mut ChaCha8Rng,
) -> (Vec<usize>, Vec<usize>) {
    let (mut pos, mut neg): (Vec<usize>, Vec<usize>) = idx.into_iter().partition(|&i| labels[i]);
    pos.shuffle(rng);
    neg.shuffle(rng);
    let mut train = Vec::new();
    let mut val = Vec::new();
    for class in [pos, neg] {
        let mut n_val = (class.len() as f64 * val_fraction).round() as usize;
        if n_val >= class.len() {
            n_val = class.len().saturating_sub(1);
        }
        val.extend_from_slice(&class[..n_val]);
        train.extend_from_slice(&class[n_val..]);
    }
    train.sort_unstable();
    val.sort_unstable();
    (train, val)
}

#[derive(Serialize, Deserialize)]
struct ClassifierFile {
    format: u32,
    config: ClassifierConfig,
    norm: FeatureNorm,
}

/// A trained cluster classifier.
#[derive(Debug, Clone)]
pub struct Classifier {
    config: ClassifierConfig,
    norm: FeatureNorm,
    weights: Weights,
}

impl Classifier {
    /// Trains a classifier on `(sequence, is_uav)` samples. Sequences without frames are
    /// skipped; both classes must be present.
    pub fn fit(
        samples: &[(ClusterSeq, bool)],
        config: &ClassifierConfig,
        train: &ClassifierTrainConfig,
        progress: &mut dyn FnMut(TrainEvent),
    ) -> Result<Self> {
        config.validate()?;
        train.validate()?;
        let labels: Vec<bool> = samples.iter().map(|s| s.1).collect();
        let usable: Vec<usize> = (0..samples.len())
            .filter(|&i| samples[i].0.all_points().next().is_some())
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(train.seed);
        let (train_idx, val_idx) = split(&labels, usable, train.val_fraction, &mut rng);
        let n_pos = train_idx.iter().filter(|&&i| labels[i]).count();
        let n_neg = train_idx.len() - n_pos;
        if n_pos == 0 || n_neg == 0 {
            return Err(LearnError::Data(format!(
                "the classifier needs both classes in its training split ({n_pos} UAV, {n_neg} clutter)"
            )));
        }
        let pos_weight = train.pos_weight.unwrap_or(n_neg as f32 / n_pos as f32);
        let norm = FeatureNorm::from_sequences(
            train_idx.iter().map(|&i| &samples[i].0),
            config.features.n_features(),
        );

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

        let val_seqs: Vec<&ClusterSeq> = val_idx.iter().map(|&i| &samples[i].0).collect();
        let val_labels: Vec<bool> = val_idx.iter().map(|&i| labels[i]).collect();
        let batches = train_idx.len().div_ceil(train.batch_size);
        progress(TrainEvent::Start {
            n_train: train_idx.len(),
            n_val: val_idx.len(),
            batches_per_epoch: batches,
            epochs: train.epochs,
        });

        let mut order = train_idx;
        let mut best: Option<(f32, usize, Vec<Tensor>)> = None;
        let mut since_best = 0usize;
        for epoch in 1..=train.epochs {
            order.shuffle(&mut rng);
            let mut loss_sum = 0f64;
            for (bi, chunk) in order.chunks(train.batch_size).enumerate() {
                let seqs: Vec<ClusterSeq> = chunk
                    .iter()
                    .map(|&i| train.augment.apply(&samples[i].0, &mut rng))
                    .collect();
                let refs: Vec<&ClusterSeq> = seqs.iter().collect();
                let Some(batch) = encode(config, &norm, &refs)? else {
                    continue;
                };
                let y: Vec<f32> = chunk
                    .iter()
                    .map(|&i| if labels[i] { 1.0 } else { 0.0 })
                    .collect();
                let wts: Vec<f32> = chunk
                    .iter()
                    .map(|&i| if labels[i] { pos_weight } else { 1.0 })
                    .collect();
                let y = Tensor::from_vec(y, chunk.len(), &Device::Cpu)?;
                let wts = Tensor::from_vec(wts, chunk.len(), &Device::Cpu)?;
                let (z, _) = weights.forward(&batch.x, &batch.mask)?;
                let loss = weighted_bce_with_logits(&z, &y, &wts)?;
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

            let (val_loss, val_metrics) = if val_seqs.is_empty() {
                (None, None)
            } else {
                let z = logits_of(config, &norm, &weights.detached(), &val_seqs)?;
                let probs: Vec<f32> = z.iter().map(|&z| sigmoid_f32(z)).collect();
                (
                    Some(bce(&z, &val_labels, pos_weight)),
                    Some(ClassMetrics::compute(&probs, &val_labels, train.threshold)),
                )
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
                val_metrics,
                val_rmse: None,
                best: is_best,
            }));
            if let (Some(p), Some((_, best_epoch, _))) = (train.patience, &best) {
                if val_loss.is_some() && since_best >= p && epoch < train.epochs {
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

    /// UAV probability of each sequence (0 for sequences without frames).
    pub fn predict(&self, seqs: &[ClusterSeq]) -> Result<Vec<f32>> {
        let refs: Vec<&ClusterSeq> = seqs.iter().collect();
        self.predict_refs(&refs)
    }

    /// [`Classifier::predict`] on borrowed sequences.
    pub fn predict_refs(&self, seqs: &[&ClusterSeq]) -> Result<Vec<f32>> {
        let z = logits_of(&self.config, &self.norm, &self.weights, seqs)?;
        Ok(z.into_iter().map(sigmoid_f32).collect())
    }

    /// The attention weights of each sequence when all of `seqs` form one padded batch: one
    /// weight per step of the batch (the longest sequence's length), 0 on padding.
    pub fn attention_weights(&self, seqs: &[ClusterSeq]) -> Result<Vec<Vec<f32>>> {
        let refs: Vec<&ClusterSeq> = seqs.iter().collect();
        let Some(batch) = encode(&self.config, &self.norm, &refs)? else {
            return Ok(vec![Vec::new(); seqs.len()]);
        };
        let (_, att) = self.weights.forward(&batch.x, &batch.mask)?;
        // [T, B, 1] -> [B, T]
        let att = att.squeeze(2)?.t()?.contiguous()?;
        Ok(att.to_vec2::<f32>()?)
    }

    pub fn config(&self) -> &ClassifierConfig {
        &self.config
    }

    pub fn norm(&self) -> &FeatureNorm {
        &self.norm
    }

    /// Writes `classifier.safetensors` and `classifier.json` into `dir` (atomically each).
    pub fn save(&self, dir: &Path) -> Result<()> {
        self.save_files(&dir.join(CLASSIFIER_WEIGHTS), &dir.join(CLASSIFIER_CONFIG))
    }

    /// Writes the weights and the config to the given files.
    pub fn save_files(&self, weights: &Path, config: &Path) -> Result<()> {
        save_tensors(weights, &self.weights.named())?;
        save_json(
            config,
            &ClassifierFile {
                format: FORMAT,
                config: self.config.clone(),
                norm: self.norm.clone(),
            },
        )
    }

    /// Loads a classifier saved by [`Classifier::save`] from `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        Self::load_files(&dir.join(CLASSIFIER_WEIGHTS), &dir.join(CLASSIFIER_CONFIG))
    }

    /// Loads a classifier from its weights and config files; errors name the file at fault.
    pub fn load_files(weights: &Path, config: &Path) -> Result<Self> {
        let file: ClassifierFile = load_json(config)?;
        let bad = |msg: String| LearnError::Config(format!("{}: {msg}", config.display()));
        if file.format != FORMAT {
            return Err(bad(format!("unsupported format {}", file.format)));
        }
        file.config.validate().map_err(|e| bad(e.to_string()))?;
        let n = file.config.features.n_features();
        if file.norm.mean.len() != n || file.norm.std.len() != n {
            return Err(bad(format!("feature norm must have {n} columns")));
        }
        if file.norm.std.iter().any(|s| !(s.is_finite() && *s > 0.0))
            || file.norm.mean.iter().any(|m| !m.is_finite())
        {
            return Err(bad(
                "feature norm has non-finite or non-positive values".into()
            ));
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
