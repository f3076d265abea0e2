//! Attention-LSTM cluster classifier: is this cluster, followed through a window of frames, a
//! UAV?
//!
//! Input is a cluster's per-frame feature sequence ([`ClusterSeq::features`]): every column of
//! [`Feature::ALL`] or only the original code's nine (mean, std and extent; [`FeatureSet`]),
//! looked up by name; the model file records them ([`FeatureSchema`]). Each column is standardised with the
//! mean/std of the training set's non-empty frames; empty frames become all zeros, and a 16th
//! (or 10th) input flag marks whether the frame had points. An LSTM
//! ([`crate::nn::lstm_sequence`]) runs over the frames, attention pooling
//! ([`crate::nn::attention_pool`]) combines all hidden states (padded steps masked out), and an
//! MLP head gives one logit. Training uses AdamW on class-weighted binary cross-entropy with
//! time reversal, frame dropout and rotation about z as augmentations, a stratified validation
//! split and early stopping on the validation loss (the best epoch's weights are kept).
//!
//! Everything random (initial weights, split, shuffling, augmentations) comes from one
//! `ChaCha8Rng` seeded from [`Schedule::seed`]: the same data and seed give the same weights.
//! The loop itself is the shared one of [`crate::train`].

use candle_core::{Device, Tensor};
use mmuav_core::features::{ClusterSeq, Feature, FeatureSchema};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::model::{positive_sizes, Network, Trained};
use crate::nn::loss::{bce, sigmoid_f32, weighted_bce_with_logits};
use crate::nn::{squeeze_last, to_vec_flat, Attention, Lstm, Mlp, MASKED};
use crate::params::Params;
use crate::train::{fit, split, ClassMetrics, Objective, Schedule, TrainEvent, Validation};

/// File name of the classifier's weights in a models directory.
pub const CLASSIFIER_WEIGHTS: &str = "classifier.safetensors";
/// File name of the classifier's config in a models directory.
pub const CLASSIFIER_CONFIG: &str = "classifier.json";
/// Sequences per inference batch.
const PREDICT_CHUNK: usize = 512;
/// The original code's feature columns.
const ORIGINAL_COLUMNS: [Feature; 9] = [
    Feature::MeanX,
    Feature::MeanY,
    Feature::MeanZ,
    Feature::StdX,
    Feature::StdY,
    Feature::StdZ,
    Feature::ExtentX,
    Feature::ExtentY,
    Feature::ExtentZ,
];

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
    /// The feature columns used, in the network's input order (the empty-frame flag follows).
    pub fn columns(self) -> &'static [Feature] {
        match self {
            FeatureSet::Original => &ORIGINAL_COLUMNS,
            FeatureSet::Full => &Feature::ALL,
        }
    }

    /// Number of feature columns used (without the empty-frame flag).
    pub fn n_features(self) -> usize {
        self.columns().len()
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
        let sizes = [self.hidden, self.attention, self.head_hidden];
        positive_sizes("classifier layer sizes", &sizes)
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
    /// Mean and std of the feature `columns` over the non-empty frames of `seqs` (std floored;
    /// a constant column gets std 1).
    pub fn from_sequences<'a>(
        seqs: impl Iterator<Item = &'a ClusterSeq>,
        columns: &[Feature],
    ) -> Self {
        let n = columns.len();
        let mut sum = vec![0f64; n];
        let mut sum2 = vec![0f64; n];
        let mut count = 0usize;
        for s in seqs {
            for row in s.features() {
                if row.is_empty_frame() {
                    continue;
                }
                count += 1;
                for (j, &c) in columns.iter().enumerate() {
                    let v = f64::from(row[c]);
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
    /// Epochs, batch size, optimiser, validation fraction (held out per class), patience, seed.
    #[serde(flatten)]
    pub schedule: Schedule,
    /// Loss weight of UAV samples relative to clutter; `None`: #clutter / #UAV.
    pub pos_weight: Option<f32>,
    /// Decision threshold for the reported metrics.
    pub threshold: f32,
    pub augment: Augment,
}

impl Default for ClassifierTrainConfig {
    fn default() -> Self {
        Self {
            schedule: Schedule::default(),
            pos_weight: None,
            threshold: 0.5,
            augment: Augment::default(),
        }
    }
}

impl ClassifierTrainConfig {
    fn validate(&self) -> Result<()> {
        self.schedule.validate()?;
        if let Some(w) = self.pos_weight {
            if !(w > 0.0 && w.is_finite()) {
                return Err(LearnError::Config("pos_weight must be > 0".into()));
            }
        }
        self.augment.validate()
    }
}

/// The classifier's layers: LSTM, attention pooling, MLP head (weights stored as `[in, out]`).
#[derive(Debug, Clone)]
pub struct ClassifierNet {
    lstm: Lstm,
    attention: Attention,
    head: Mlp,
}

impl ClassifierNet {
    /// Logits `[B]` and attention weights `[T, B, 1]`.
    fn forward(&self, x: &Tensor, mask: &Tensor) -> Result<(Tensor, Tensor)> {
        let hs = self.lstm.forward(x)?;
        let (pooled, att) = self.attention.forward(&hs, mask)?;
        let z = self.head.forward(&pooled)?;
        Ok((squeeze_last(&z)?, att))
    }
}

impl Network for ClassifierNet {
    type Config = ClassifierConfig;
    type Norm = FeatureNorm;
    const WEIGHTS: &'static str = CLASSIFIER_WEIGHTS;
    const CONFIG: &'static str = CLASSIFIER_CONFIG;

    fn schema(config: &ClassifierConfig) -> FeatureSchema {
        FeatureSchema::of(config.features.columns())
    }

    fn check(config: &ClassifierConfig, norm: &FeatureNorm) -> std::result::Result<(), String> {
        config.validate().map_err(|e| e.to_string())?;
        let n = config.features.n_features();
        if norm.mean.len() != n || norm.std.len() != n {
            return Err(format!("feature norm must have {n} columns"));
        }
        if norm.std.iter().any(|s| !(s.is_finite() && *s > 0.0))
            || norm.mean.iter().any(|m| !m.is_finite())
        {
            return Err("feature norm has non-finite or non-positive values".into());
        }
        Ok(())
    }

    fn build(config: &ClassifierConfig, p: &mut Params) -> Result<Self> {
        let (f, h) = (config.input_dim(), config.hidden);
        Ok(Self {
            lstm: Lstm::new(p, "lstm", f, h)?,
            attention: Attention::new(p, "attention", h, config.attention)?,
            head: Mlp::new(p, "head", h, config.head_hidden, 1)?,
        })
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
    let feats: Vec<_> = seqs.iter().map(|s| s.features()).collect();
    let t_max = feats.iter().map(Vec::len).max().unwrap_or(0);
    let b = seqs.len();
    if t_max == 0 || b == 0 {
        return Ok(None);
    }
    let columns = cfg.features.columns();
    let nf = columns.len();
    let fdim = nf + 1;
    let mut x = vec![0f32; t_max * b * fdim];
    let mut mask = vec![MASKED; t_max * b];
    for (bi, rows) in feats.iter().enumerate() {
        for (t, row) in rows.iter().enumerate() {
            mask[t * b + bi] = 0.0;
            if row.is_empty_frame() {
                continue;
            }
            let base = (t * b + bi) * fdim;
            for (j, &c) in columns.iter().enumerate() {
                let v = (row[c] - norm.mean[j]) / norm.std[j];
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
    net: &ClassifierNet,
    seqs: &[&ClusterSeq],
) -> Result<Vec<f32>> {
    let mut out = Vec::with_capacity(seqs.len());
    for chunk in seqs.chunks(PREDICT_CHUNK) {
        match encode(cfg, norm, chunk)? {
            None => out.extend(std::iter::repeat_n(f32::NEG_INFINITY, chunk.len())),
            Some(batch) => {
                let (z, _) = net.forward(&batch.x, &batch.mask)?;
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

/// Training on labelled sequences: augmented copies, class-weighted BCE.
struct ClassifierObjective<'a> {
    samples: &'a [(ClusterSeq, bool)],
    config: &'a ClassifierConfig,
    norm: &'a FeatureNorm,
    train: &'a ClassifierTrainConfig,
    pos_weight: f32,
    val: Vec<&'a ClusterSeq>,
    val_labels: Vec<bool>,
}

impl Objective<ClassifierNet> for ClassifierObjective<'_> {
    fn loss(
        &mut self,
        net: &ClassifierNet,
        ids: &[usize],
        rng: &mut ChaCha8Rng,
    ) -> Result<Option<Tensor>> {
        let seqs: Vec<ClusterSeq> = ids
            .iter()
            .map(|&i| self.train.augment.apply(&self.samples[i].0, rng))
            .collect();
        let refs: Vec<&ClusterSeq> = seqs.iter().collect();
        let Some(batch) = encode(self.config, self.norm, &refs)? else {
            return Ok(None);
        };
        let label = |i: usize| self.samples[i].1;
        let y: Vec<f32> = ids
            .iter()
            .map(|&i| if label(i) { 1.0 } else { 0.0 })
            .collect();
        let wts: Vec<f32> = ids
            .iter()
            .map(|&i| if label(i) { self.pos_weight } else { 1.0 })
            .collect();
        let y = Tensor::from_vec(y, ids.len(), &Device::Cpu)?;
        let wts = Tensor::from_vec(wts, ids.len(), &Device::Cpu)?;
        let (z, _) = net.forward(&batch.x, &batch.mask)?;
        weighted_bce_with_logits(&z, &y, &wts).map(Some)
    }

    fn validate(&mut self, net: &ClassifierNet) -> Result<Validation> {
        let z = logits_of(self.config, self.norm, net, &self.val)?;
        let probs: Vec<f32> = z.iter().map(|&z| sigmoid_f32(z)).collect();
        Ok(Validation {
            loss: bce(&z, &self.val_labels, self.pos_weight),
            metrics: Some(ClassMetrics::compute(
                &probs,
                &self.val_labels,
                self.train.threshold,
            )),
            rmse: None,
            accuracy: None,
        })
    }
}

/// A trained cluster classifier.
pub type Classifier = Trained<ClassifierNet>;

impl Trained<ClassifierNet> {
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
        let mut rng = ChaCha8Rng::seed_from_u64(train.schedule.seed);
        let parts = split::stratified(&labels, usable, train.schedule.val_fraction, &mut rng);
        let n_pos = parts.train.iter().filter(|&&i| labels[i]).count();
        let n_neg = parts.train.len() - n_pos;
        if n_pos == 0 || n_neg == 0 {
            return Err(LearnError::Data(format!(
                "the classifier needs both classes in its training split ({n_pos} UAV, {n_neg} clutter)"
            )));
        }
        let norm = FeatureNorm::from_sequences(
            parts.train.iter().map(|&i| &samples[i].0),
            config.features.columns(),
        );
        let mut objective = ClassifierObjective {
            samples,
            config,
            norm: &norm,
            train,
            pos_weight: train.pos_weight.unwrap_or(n_neg as f32 / n_pos as f32),
            val: parts.val.iter().map(|&i| &samples[i].0).collect(),
            val_labels: parts.val.iter().map(|&i| labels[i]).collect(),
        };
        let n_val = parts.val.len();
        let net = fit(
            config,
            &train.schedule,
            parts.train,
            n_val,
            &mut rng,
            &mut objective,
            progress,
        )?;
        Ok(Trained::new(config.clone(), norm, net))
    }

    /// UAV probability of each sequence (0 for sequences without frames).
    pub fn predict(&self, seqs: &[ClusterSeq]) -> Result<Vec<f32>> {
        let refs: Vec<&ClusterSeq> = seqs.iter().collect();
        self.predict_refs(&refs)
    }

    /// [`Classifier::predict`] on borrowed sequences.
    pub fn predict_refs(&self, seqs: &[&ClusterSeq]) -> Result<Vec<f32>> {
        let z = logits_of(&self.config, &self.norm, &self.net, seqs)?;
        Ok(z.into_iter().map(sigmoid_f32).collect())
    }

    /// The attention weights of each sequence when all of `seqs` form one padded batch: one
    /// weight per step of the batch (the longest sequence's length), 0 on padding.
    pub fn attention_weights(&self, seqs: &[ClusterSeq]) -> Result<Vec<Vec<f32>>> {
        let refs: Vec<&ClusterSeq> = seqs.iter().collect();
        let Some(batch) = encode(&self.config, &self.norm, &refs)? else {
            return Ok(vec![Vec::new(); seqs.len()]);
        };
        let (_, att) = self.net.forward(&batch.x, &batch.mask)?;
        // [T, B, 1] -> [B, T]
        let att = att.squeeze(2)?.t()?.contiguous()?;
        Ok(att.to_vec2::<f32>()?)
    }
}
