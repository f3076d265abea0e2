//! The training scaffold every learned network uses: one loop ([`fit`]) of epochs over shuffled
//! mini-batches with AdamW, validation after each epoch, a snapshot of the best epoch's
//! weights, early stopping after [`Schedule::patience`] epochs without a better validation loss,
//! the best weights restored at the end, and [`TrainEvent`]s for a progress bar.
//!
//! A model supplies an [`Objective`] (the loss of a mini-batch, the numbers of a validation
//! pass) and its [`Network`]'s builder; the loop owns the parameters, the optimiser and the
//! bookkeeping. Every random draw (initial weights, shuffles, whatever the objective draws for
//! augmentation) comes from the one `ChaCha8Rng` the caller seeded from [`Schedule::seed`].

mod events;
pub(crate) mod split;

pub use events::{ClassMetrics, EpochReport, TrainEvent};

use std::path::Path;

use candle_core::Tensor;
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::model::Network;
use crate::params::{Params, Trainable, Weights};

/// How long and how fast to train, shared by every network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Schedule {
    /// Maximum number of epochs.
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    pub weight_decay: f64,
    /// Fraction of the samples held out for validation (0 = none: fixed epochs).
    pub val_fraction: f64,
    /// Stop after this many epochs without a better validation loss (`None`: never).
    pub patience: Option<usize>,
    /// Seed of the run's `ChaCha8Rng`.
    pub seed: u64,
}

impl Default for Schedule {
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

impl Schedule {
    pub(crate) fn validate(&self) -> Result<()> {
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

/// The numbers of one validation pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Validation {
    /// The loss the best epoch is chosen by.
    pub loss: f32,
    pub metrics: Option<ClassMetrics>,
    pub rmse: Option<f32>,
}

/// What a model trains on: sample indices in, a loss out.
pub(crate) trait Objective<N> {
    /// The training loss of the samples `ids` under `net` (trainable weights), `None` to skip
    /// the batch. Augmentations draw from `rng`.
    fn loss(&mut self, net: &N, ids: &[usize], rng: &mut ChaCha8Rng) -> Result<Option<Tensor>>;

    /// The validation numbers under `net` (detached weights); called only with a validation
    /// split.
    fn validate(&self, net: &N) -> Result<Validation>;
}

/// The best epoch so far and a copy of its weights.
struct Best {
    score: f32,
    epoch: usize,
    snapshot: Vec<Tensor>,
}

/// Trains a fresh `N` (initial weights drawn from `rng`) on the samples `train`, validating on
/// the objective's `n_val` held-out samples after every epoch, and returns the network with the
/// best epoch's weights (the last epoch's without validation).
pub(crate) fn fit<N: Network>(
    config: &N::Config,
    schedule: &Schedule,
    train: Vec<usize>,
    n_val: usize,
    rng: &mut ChaCha8Rng,
    objective: &mut dyn Objective<N>,
    progress: &mut dyn FnMut(TrainEvent),
) -> Result<(N, Weights)> {
    let mut params = Params::fresh(rng);
    let net = N::build(config, &mut params)?;
    let vars = params.into_trainable();
    let mut opt = AdamW::new(
        vars.vars().to_vec(),
        ParamsAdamW {
            lr: schedule.learning_rate,
            weight_decay: schedule.weight_decay,
            ..ParamsAdamW::default()
        },
    )?;
    let batches = train.len().div_ceil(schedule.batch_size);
    progress(TrainEvent::Start {
        n_train: train.len(),
        n_val,
        batches_per_epoch: batches,
        epochs: schedule.epochs,
    });
    let mut order = train;
    let mut best: Option<Best> = None;
    let mut since_best = 0usize;
    for epoch in 1..=schedule.epochs {
        order.shuffle(rng);
        let mut loss_sum = 0f64;
        for (bi, chunk) in order.chunks(schedule.batch_size).enumerate() {
            let Some(loss) = objective.loss(&net, chunk, rng)? else {
                continue;
            };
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
        let val = if n_val == 0 {
            None
        } else {
            Some(objective.validate(&detached::<N>(config, &vars)?.0)?)
        };
        let val_loss = val.map(|v| v.loss);
        let score = val_loss.unwrap_or(train_loss);
        let is_best = best
            .as_ref()
            .is_none_or(|b| val_loss.is_none() || score < b.score);
        if is_best {
            let snapshot = vars.snapshot()?;
            best = Some(Best {
                score,
                epoch,
                snapshot,
            });
            since_best = 0;
        } else {
            since_best += 1;
        }
        progress(TrainEvent::Epoch(EpochReport {
            epoch,
            epochs: schedule.epochs,
            train_loss,
            val_loss,
            val_metrics: val.and_then(|v| v.metrics),
            val_rmse: val.and_then(|v| v.rmse),
            best: is_best,
        }));
        if let (Some(p), Some(b)) = (schedule.patience, &best) {
            if val_loss.is_some() && since_best >= p && epoch < schedule.epochs {
                progress(TrainEvent::EarlyStop {
                    epoch,
                    best_epoch: b.epoch,
                });
                break;
            }
        }
    }
    if let Some(b) = &best {
        vars.restore(&b.snapshot)?;
    }
    detached::<N>(config, &vars)
}

/// The network on the variables' current values, without gradient tracking.
fn detached<N: Network>(config: &N::Config, vars: &Trainable) -> Result<(N, Weights)> {
    let current = vars.weights();
    let mut params = Params::stored(&current);
    let net = N::build(config, &mut params)?;
    Ok((net, params.into_weights(Path::new("<trained>"))))
}
