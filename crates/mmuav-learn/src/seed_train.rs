//! Training the public code's cluster classifier ([`SeedLstm`]) with the public recipe
//! (`../shared/docs/seed-method.md`, § 6): a plain `LSTM(9 → 64)` and a `Linear(64 → 2)` on the
//! last step, cross-entropy, Adam (learning rate 1e-3, no weight decay), batches of 64, 20
//! epochs, the weights of the epoch with the best validation loss kept, no class weights.
//!
//! * **Initialisation** as PyTorch's: every LSTM and Linear weight and bias uniform in
//!   ±1/sqrt(64) (for the Linear, kaiming-uniform with a = √5 gives the same bound), both LSTM
//!   biases drawn and trained as separate parameters (their sum enters the gates, so each gets
//!   the same gradient, as in PyTorch). The draws fill PyTorch's tensors in their order and
//!   layout (`w_ih`, `w_hh`, `b_ih`, `b_hh`, `fc_w`, `fc_b`, row-major, gate blocks i, f, g, o)
//!   from one `ChaCha8Rng` seeded by [`SeedTrainConfig::seed`].
//! * **Augmentation** of one sample: unchanged with p 0.5, reversed in time with p 0.25, else
//!   (p 0.25) 1 to 3 distinct random time steps (at most T) set to zero. As in the public
//!   script, the training set is augmented once at the start and that copy is kept; every
//!   batch is then augmented again from it. The validation samples are never augmented.
//! * **Batches**: the samples have different lengths T (a window's present frames, ≤ 20) and
//!   the public code has no padding, so a batch holds samples of one length only: each epoch
//!   shuffles every same-length group, cuts it into batches of at most 64, and shuffles the
//!   order of all these batches (every draw from the run's RNG).
//! * **Validation** after every epoch runs [`SeedLstm::logits`], the exact f32 inference the
//!   method uses, on the current weights: mean cross-entropy (the loss the best epoch is chosen
//!   by; ties keep the earlier epoch) and accuracy. Without validation samples the last
//!   epoch's weights are kept.
//!
//! The training forward pass is [`crate::nn::lstm_sequence`] (gate order i, f, o, g, weights
//! `[in, 4H]`, fast `exp`/`tanh` to ~1e-7); the trained weights are converted to PyTorch's
//! layout ([`to_torch_gates`]): gate blocks reordered, matrices transposed, `b_ih` and `b_hh`
//! as trained. The same samples, config and seed give bit-identical weights.

use candle_core::{Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::nn::lstm_sequence;
use crate::seed::{SeedLstm, SEED_CLASSES, SEED_HIDDEN, SEED_INPUT};
use crate::train::{ClassMetrics, EpochReport, TrainEvent};

/// One training sample: a cluster's feature sequence (`[T][9]`) and whether it is the UAV.
pub type SeedSample = (Vec<[f32; SEED_INPUT]>, bool);

/// The recipe's numbers (defaults: the public script's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SeedTrainConfig {
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    /// Seed of the run's `ChaCha8Rng` (initial weights, augmentations, shuffles).
    pub seed: u64,
    /// Apply the augmentations (the recipe does; `false` trains on the samples as they are).
    pub augment: bool,
}

impl Default for SeedTrainConfig {
    fn default() -> Self {
        Self {
            epochs: 20,
            batch_size: 64,
            learning_rate: 1e-3,
            seed: 0,
            augment: true,
        }
    }
}

impl SeedTrainConfig {
    fn validate(&self) -> Result<()> {
        if self.epochs == 0 || self.batch_size == 0 {
            return Err(LearnError::Config(
                "seed LSTM: epochs and batch_size must be positive".into(),
            ));
        }
        if !(self.learning_rate > 0.0 && self.learning_rate.is_finite()) {
            return Err(LearnError::Config(
                "seed LSTM: learning_rate must be > 0".into(),
            ));
        }
        Ok(())
    }
}

/// What a training run did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedTrainReport {
    /// Samples trained and validated on (sequences without steps left out).
    pub n_train: usize,
    pub n_val: usize,
    /// UAV samples among them.
    pub train_positives: usize,
    pub val_positives: usize,
    /// The epoch whose weights were kept (1-based).
    pub best_epoch: usize,
    /// Mean training loss of the kept epoch.
    pub train_loss: f32,
    /// Validation loss and accuracy of the kept epoch (none without validation samples).
    pub val_loss: Option<f32>,
    pub val_accuracy: Option<f32>,
}

/// Trains a [`SeedLstm`] on `train`, choosing the epoch by the loss on `val` (may be empty).
/// Samples without steps are left out; the training samples must hold both classes, and every
/// feature must be finite.
pub fn fit_seed_lstm(
    train: &[SeedSample],
    val: &[SeedSample],
    config: &SeedTrainConfig,
    progress: &mut dyn FnMut(TrainEvent),
) -> Result<(SeedLstm, SeedTrainReport)> {
    config.validate()?;
    let train: Vec<&SeedSample> = usable(train, "training")?;
    let val: Vec<&SeedSample> = usable(val, "validation")?;
    let train_positives = train.iter().filter(|s| s.1).count();
    if train_positives == 0 || train_positives == train.len() {
        return Err(LearnError::Data(format!(
            "the seed LSTM needs both classes in its training samples ({train_positives} UAV, {} background)",
            train.len() - train_positives
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let net = TrainNet::fresh(&mut rng)?;
    let mut opt = AdamW::new(
        net.vars.to_vec(),
        ParamsAdamW {
            lr: config.learning_rate,
            weight_decay: 0.0,
            ..ParamsAdamW::default()
        },
    )?;
    // The public script augments its training set once and keeps the copy.
    let kept: Vec<SeedSample> = train
        .iter()
        .map(|s| {
            let f = if config.augment {
                augment(&s.0, &mut rng)
            } else {
                s.0.clone()
            };
            (f, s.1)
        })
        .collect();
    let groups = length_groups(&kept);
    let batches_per_epoch: usize = groups
        .iter()
        .map(|g| g.len().div_ceil(config.batch_size))
        .sum();
    progress(TrainEvent::Start {
        n_train: kept.len(),
        n_val: val.len(),
        batches_per_epoch,
        epochs: config.epochs,
    });
    let mut best: Option<(f32, SeedLstm, SeedTrainReport)> = None;
    for epoch in 1..=config.epochs {
        let mut batches: Vec<Vec<usize>> = Vec::with_capacity(batches_per_epoch);
        for g in &groups {
            let mut g = g.clone();
            g.shuffle(&mut rng);
            batches.extend(g.chunks(config.batch_size).map(<[usize]>::to_vec));
        }
        batches.shuffle(&mut rng);
        let mut loss_sum = 0f64;
        for (bi, ids) in batches.iter().enumerate() {
            let seqs: Vec<Vec<[f32; SEED_INPUT]>> = ids
                .iter()
                .map(|&i| {
                    if config.augment {
                        augment(&kept[i].0, &mut rng)
                    } else {
                        kept[i].0.clone()
                    }
                })
                .collect();
            let labels: Vec<bool> = ids.iter().map(|&i| kept[i].1).collect();
            let loss = net.loss(&seqs, &labels)?;
            opt.backward_step(&loss)?;
            let l = loss.to_scalar::<f32>()?;
            loss_sum += f64::from(l);
            progress(TrainEvent::Batch {
                epoch,
                batch: bi + 1,
                batches: batches.len(),
                loss: l,
            });
        }
        let train_loss = (loss_sum / batches.len().max(1) as f64) as f32;
        let model = net.to_seed()?;
        let v = (!val.is_empty()).then(|| evaluate(&model, &val));
        let is_best = match (&best, v) {
            (None, _) | (Some(_), None) => true,
            (Some((b, _, _)), Some(v)) => v.loss < *b,
        };
        progress(TrainEvent::Epoch(EpochReport {
            epoch,
            epochs: config.epochs,
            train_loss,
            val_loss: v.map(|v| v.loss),
            val_metrics: v.map(|v| v.metrics),
            val_rmse: None,
            val_accuracy: v.map(|v| v.metrics.accuracy),
            best: is_best,
        }));
        if is_best {
            let report = SeedTrainReport {
                n_train: kept.len(),
                n_val: val.len(),
                train_positives,
                val_positives: val.iter().filter(|s| s.1).count(),
                best_epoch: epoch,
                train_loss,
                val_loss: v.map(|v| v.loss),
                val_accuracy: v.map(|v| v.metrics.accuracy),
            };
            best = Some((v.map_or(train_loss, |v| v.loss), model, report));
        }
    }
    best.map(|(_, m, r)| (m, r))
        .ok_or_else(|| LearnError::Config("seed LSTM: no epoch ran".into()))
}

/// The samples with at least one step; an error names the first non-finite feature.
fn usable<'a>(samples: &'a [SeedSample], what: &str) -> Result<Vec<&'a SeedSample>> {
    for (i, s) in samples.iter().enumerate() {
        if s.0.iter().flatten().any(|v| !v.is_finite()) {
            return Err(LearnError::Data(format!(
                "seed LSTM: {what} sample {i} has a non-finite feature"
            )));
        }
    }
    Ok(samples.iter().filter(|s| !s.0.is_empty()).collect())
}

/// Indices of the samples by sequence length, ascending in length, each group ascending.
fn length_groups(samples: &[SeedSample]) -> Vec<Vec<usize>> {
    let mut by_len: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for (i, s) in samples.iter().enumerate() {
        by_len.entry(s.0.len()).or_default().push(i);
    }
    by_len.into_values().collect()
}

/// One augmented copy of a sequence: unchanged (p 0.5), reversed in time (p 0.25), or 1–3
/// distinct random steps (at most all of them) set to zero (p 0.25).
pub fn augment(seq: &[[f32; SEED_INPUT]], rng: &mut ChaCha8Rng) -> Vec<[f32; SEED_INPUT]> {
    let mut out = seq.to_vec();
    let u: f64 = rng.random();
    if u < 0.5 {
        // unchanged
    } else if u < 0.75 {
        out.reverse();
    } else if !out.is_empty() {
        let k = rng.random_range(1..=3usize).min(out.len());
        for t in rand::seq::index::sample(rng, out.len(), k) {
            out[t] = [0.0; SEED_INPUT];
        }
    }
    out
}

/// Validation numbers.
#[derive(Debug, Clone, Copy)]
struct Val {
    loss: f32,
    metrics: ClassMetrics,
}

/// Mean cross-entropy (f64 sums) and the argmax metrics of `model` on `samples` (non-empty).
fn evaluate(model: &SeedLstm, samples: &[&SeedSample]) -> Val {
    let (mut tp, mut fp, mut tn, mut fn_) = (0, 0, 0, 0);
    let mut sum = 0f64;
    // One call for all: the weights are transposed once, not once a sample.
    let seqs: Vec<&[[f32; SEED_INPUT]]> = samples.iter().map(|(seq, _)| &seq[..]).collect();
    let logits = model.logits_many(&seqs);
    for ((_, uav), [l0, l1]) in samples.iter().zip(logits) {
        let (a, b) = (f64::from(l0), f64::from(l1));
        let m = a.max(b);
        let lse = m + ((a - m).exp() + (b - m).exp()).ln();
        sum += lse - if *uav { b } else { a };
        match (l1 > l0, *uav) {
            (true, true) => tp += 1,
            (true, false) => fp += 1,
            (false, false) => tn += 1,
            (false, true) => fn_ += 1,
        }
    }
    Val {
        loss: (sum / samples.len().max(1) as f64) as f32,
        metrics: ClassMetrics::from_counts(tp, fp, tn, fn_),
    }
}

/// PyTorch's gate block `k` (i, f, g, o) is the candle layer's block `TORCH_TO_CANDLE[k]`
/// (i, f, o, g); the map is its own inverse.
const TORCH_TO_CANDLE: [usize; 4] = [0, 1, 3, 2];

/// A PyTorch LSTM matrix `[4H, cols]` (gate blocks i, f, g, o; a bias is `cols` = 1) in the
/// layout of [`crate::nn::lstm_sequence`]: `[cols, 4H]`, gate blocks i, f, o, g.
pub fn to_candle_gates(w: &[f32], cols: usize) -> Vec<f32> {
    let h = SEED_HIDDEN;
    let mut out = vec![0f32; w.len()];
    for k in 0..4 {
        for u in 0..h {
            for c in 0..cols {
                out[c * 4 * h + TORCH_TO_CANDLE[k] * h + u] = w[(k * h + u) * cols + c];
            }
        }
    }
    out
}

/// The inverse of [`to_candle_gates`]: `[cols, 4H]` (i, f, o, g) to PyTorch's `[4H, cols]`
/// (i, f, g, o).
pub fn to_torch_gates(w: &[f32], cols: usize) -> Vec<f32> {
    let h = SEED_HIDDEN;
    let mut out = vec![0f32; w.len()];
    for k in 0..4 {
        for u in 0..h {
            for c in 0..cols {
                out[(k * h + u) * cols + c] = w[c * 4 * h + TORCH_TO_CANDLE[k] * h + u];
            }
        }
    }
    out
}

/// `[rows, cols]` row-major to `[cols, rows]`.
fn transpose(w: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let mut out = vec![0f32; w.len()];
    for r in 0..rows {
        for c in 0..cols {
            out[c * rows + r] = w[r * cols + c];
        }
    }
    out
}

/// The trainable network in the candle layout: `w_ih` `[9, 4H]`, `w_hh` `[H, 4H]`, `b_ih`,
/// `b_hh` `[4H]` (gate blocks i, f, o, g), `fc_w` `[H, 2]`, `fc_b` `[2]`.
struct TrainNet {
    vars: [Var; 6],
}

impl TrainNet {
    /// PyTorch's initialisation, drawn in PyTorch's order and layout, then converted.
    fn fresh(rng: &mut ChaCha8Rng) -> Result<Self> {
        let a = 1.0 / (SEED_HIDDEN as f32).sqrt();
        let mut draw =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-a..=a)).collect() };
        let g = 4 * SEED_HIDDEN;
        let torch = SeedLstm {
            w_ih: draw(g * SEED_INPUT),
            w_hh: draw(g * SEED_HIDDEN),
            b_ih: draw(g),
            b_hh: draw(g),
            fc_w: draw(SEED_CLASSES * SEED_HIDDEN),
            fc_b: draw(SEED_CLASSES),
        };
        Self::from_seed(&torch)
    }

    /// The network holding `m`'s weights.
    fn from_seed(m: &SeedLstm) -> Result<Self> {
        let (g, h) = (4 * SEED_HIDDEN, SEED_HIDDEN);
        let var = |data: Vec<f32>, shape: &[usize]| -> Result<Var> {
            Ok(Var::from_tensor(&Tensor::from_vec(
                data,
                shape,
                &Device::Cpu,
            )?)?)
        };
        Ok(Self {
            vars: [
                var(to_candle_gates(&m.w_ih, SEED_INPUT), &[SEED_INPUT, g])?,
                var(to_candle_gates(&m.w_hh, h), &[h, g])?,
                var(to_candle_gates(&m.b_ih, 1), &[g])?,
                var(to_candle_gates(&m.b_hh, 1), &[g])?,
                var(transpose(&m.fc_w, SEED_CLASSES, h), &[h, SEED_CLASSES])?,
                var(m.fc_b.clone(), &[SEED_CLASSES])?,
            ],
        })
    }

    /// The current weights in PyTorch's layout.
    fn to_seed(&self) -> Result<SeedLstm> {
        let v = |i: usize| -> Result<Vec<f32>> {
            Ok(self.vars[i].as_tensor().flatten_all()?.to_vec1::<f32>()?)
        };
        Ok(SeedLstm {
            w_ih: to_torch_gates(&v(0)?, SEED_INPUT),
            w_hh: to_torch_gates(&v(1)?, SEED_HIDDEN),
            b_ih: to_torch_gates(&v(2)?, 1),
            b_hh: to_torch_gates(&v(3)?, 1),
            fc_w: transpose(&v(4)?, SEED_HIDDEN, SEED_CLASSES),
            fc_b: v(5)?,
        })
    }

    /// Logits `[B, 2]` of sequences of one length (T ≥ 1).
    fn logits(&self, seqs: &[Vec<[f32; SEED_INPUT]>]) -> Result<Tensor> {
        let b = seqs.len();
        let t_len = seqs.first().map_or(0, Vec::len);
        if b == 0 || t_len == 0 || seqs.iter().any(|s| s.len() != t_len) {
            return Err(LearnError::Input(
                "seed LSTM: a batch needs sequences of one length, at least one step".into(),
            ));
        }
        // Time-major [T, B, F].
        let mut x = vec![0f32; t_len * b * SEED_INPUT];
        for (bi, s) in seqs.iter().enumerate() {
            for (t, row) in s.iter().enumerate() {
                let base = (t * b + bi) * SEED_INPUT;
                x[base..base + SEED_INPUT].copy_from_slice(row);
            }
        }
        let x = Tensor::from_vec(x, (t_len, b, SEED_INPUT), &Device::Cpu)?;
        let [w_ih, w_hh, b_ih, b_hh, fc_w, fc_b] = &self.vars;
        let bias = (b_ih.as_tensor() + b_hh.as_tensor())?;
        let hs = lstm_sequence(&x, w_ih.as_tensor(), w_hh.as_tensor(), &bias)?;
        let last = hs.get(t_len - 1)?;
        Ok(last
            .matmul(fc_w.as_tensor())?
            .broadcast_add(fc_b.as_tensor())?)
    }

    /// Mean cross-entropy of a same-length batch.
    fn loss(&self, seqs: &[Vec<[f32; SEED_INPUT]>], labels: &[bool]) -> Result<Tensor> {
        let z = self.logits(seqs)?;
        let y: Vec<u32> = labels.iter().map(|&l| u32::from(l)).collect();
        let y = Tensor::from_vec(y, labels.len(), &Device::Cpu)?;
        Ok(candle_nn::loss::cross_entropy(&z, &y)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gate_layout_round_trips_and_reorders() {
        let h = SEED_HIDDEN;
        let w: Vec<f32> = (0..4 * h * 3).map(|i| i as f32).collect();
        let c = to_candle_gates(&w, 3);
        assert_eq!(to_torch_gates(&c, 3), w);
        // PyTorch's g block (2) is the candle layer's last block (3), o (3) its third (2).
        let torch_at = |k: usize, u: usize, col: usize| w[(k * h + u) * 3 + col];
        let candle_at = |k: usize, u: usize, col: usize| c[col * 4 * h + k * h + u];
        assert_eq!(candle_at(3, 5, 1), torch_at(2, 5, 1));
        assert_eq!(candle_at(2, 7, 2), torch_at(3, 7, 2));
        assert_eq!(candle_at(0, 1, 0), torch_at(0, 1, 0));
        assert_eq!(candle_at(1, 9, 2), torch_at(1, 9, 2));
    }

    #[test]
    fn the_training_forward_pass_matches_the_exact_inference() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let net = TrainNet::fresh(&mut rng).unwrap();
        let model = net.to_seed().unwrap();
        let seqs: Vec<Vec<[f32; SEED_INPUT]>> = (0..3)
            .map(|_| {
                (0..5)
                    .map(|_| std::array::from_fn(|_| rng.random_range(-2.0..2.0)))
                    .collect()
            })
            .collect();
        let z = net.logits(&seqs).unwrap().to_vec2::<f32>().unwrap();
        for (s, z) in seqs.iter().zip(&z) {
            let exact = model.logits(s);
            for k in 0..2 {
                assert!((exact[k] - z[k]).abs() < 1e-4, "{exact:?} vs {z:?}");
            }
        }
        // And back: the network rebuilt from the model holds the same weights.
        assert_eq!(
            TrainNet::from_seed(&model).unwrap().to_seed().unwrap(),
            model
        );
    }

    #[test]
    fn augmentation_keeps_the_length_and_draws_all_three_kinds() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let seq: Vec<[f32; SEED_INPUT]> = (1..=6).map(|t| [t as f32; SEED_INPUT]).collect();
        let (mut same, mut rev, mut zeroed) = (0, 0, 0);
        for _ in 0..400 {
            let a = augment(&seq, &mut rng);
            assert_eq!(a.len(), seq.len());
            let zeros = a.iter().filter(|r| r[0] == 0.0).count();
            if a == seq {
                same += 1;
            } else if a.iter().rev().eq(seq.iter()) {
                rev += 1;
            } else {
                assert!((1..=3).contains(&zeros), "{a:?}");
                // The other steps are unchanged.
                assert!(a.iter().zip(&seq).all(|(x, y)| x[0] == 0.0 || x == y));
                zeroed += 1;
            }
        }
        assert!((160..240).contains(&same), "{same}");
        assert!((70..130).contains(&rev), "{rev}");
        assert!((70..130).contains(&zeroed), "{zeroed}");
    }
}
