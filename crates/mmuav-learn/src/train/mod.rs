//! The training scaffold every learned network uses: one loop (`fit`) of epochs over shuffled
//! mini-batches with AdamW, validation after each epoch, a snapshot of the best epoch's
//! weights, early stopping after [`Schedule::patience`] epochs without a better validation loss,
//! the best weights restored at the end, and [`TrainEvent`]s for a progress bar.
//!
//! A model supplies an `Objective` (the loss of a mini-batch, the numbers of a validation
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
    /// Lower the learning rate along a half cosine, from `learning_rate` in the first epoch to
    /// near zero in the last (`false`: constant). With fixed epochs the last epoch's weights
    /// are kept, and a decayed rate lets them settle instead of ending on a noisy step.
    pub cosine: bool,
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
            cosine: false,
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

impl Schedule {
    /// The learning rate of epoch `epoch` (1-based): constant, or on the half cosine from
    /// `learning_rate` at epoch 1 down to about `learning_rate · (π / 2·epochs)²` at the last.
    pub fn rate_at(&self, epoch: usize) -> f64 {
        if !self.cosine || self.epochs <= 1 {
            return self.learning_rate;
        }
        let done = (epoch.saturating_sub(1)) as f64 / self.epochs as f64;
        self.learning_rate * 0.5 * (1.0 + (std::f64::consts::PI * done).cos())
    }
}

/// The numbers of one validation pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Validation {
    /// The loss the best epoch is chosen by.
    pub loss: f32,
    pub metrics: Option<ClassMetrics>,
    pub rmse: Option<f32>,
    /// Multi-class accuracy (the crop classifier).
    pub accuracy: Option<f32>,
}

/// What a model trains on: sample indices in, a loss out.
pub(crate) trait Objective<N> {
    /// The training loss of the samples `ids` under `net` (trainable weights), `None` to skip
    /// the batch. Augmentations draw from `rng`.
    fn loss(&mut self, net: &N, ids: &[usize], rng: &mut ChaCha8Rng) -> Result<Option<Tensor>>;

    /// The validation numbers under `net` (detached weights); called only with a validation
    /// split.
    fn validate(&mut self, net: &N) -> Result<Validation>;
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
        opt.set_learning_rate(schedule.rate_at(epoch));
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
            val_accuracy: val.and_then(|v| v.accuracy),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cosine_rate_falls_from_the_full_rate_to_near_zero() {
        let s = Schedule {
            epochs: 40,
            learning_rate: 2e-3,
            cosine: true,
            ..Schedule::default()
        };
        assert_eq!(s.rate_at(1), 2e-3);
        assert!(
            (s.rate_at(21) - 1e-3).abs() < 1e-12,
            "half way: half the rate"
        );
        let last = s.rate_at(40);
        let expected = 2e-3 * (std::f64::consts::PI / 80.0).powi(2);
        assert!(
            (last - expected).abs() < 0.05 * expected,
            "{last} vs {expected}"
        );
        assert!((1..40).all(|e| s.rate_at(e + 1) < s.rate_at(e)));
        let flat = Schedule { cosine: false, ..s };
        assert!((1..=40).all(|e| flat.rate_at(e) == 2e-3));
    }
    use crate::nn::linear::Linear;
    use candle_core::Device;
    use mmuav_core::features::FeatureSchema;
    use rand::SeedableRng;

    /// `y = x W + b` on 2 inputs.
    #[derive(Debug, Clone)]
    struct Toy(Linear);

    impl Network for Toy {
        type Config = usize;
        type Norm = ();
        const WEIGHTS: &'static str = "toy.safetensors";
        const CONFIG: &'static str = "toy.json";
        fn schema(_: &usize) -> FeatureSchema {
            FeatureSchema::of(&[])
        }
        fn check(_: &usize, _: &()) -> std::result::Result<(), String> {
            Ok(())
        }
        fn build(outputs: &usize, p: &mut Params) -> Result<Self> {
            Ok(Toy(Linear::new(p, "w", "b", 2, *outputs)?))
        }
    }

    /// The network's outputs at (0,0), (1,0), (0,1): `b`, `w0 + b`, `w1 + b`.
    fn values(net: &Toy) -> Vec<f32> {
        let probe = Tensor::from_vec(vec![0f32, 0.0, 1.0, 0.0, 0.0, 1.0], (3, 2), &Device::Cpu);
        let out = net.0.forward(&probe.unwrap()).unwrap();
        out.flatten_all().unwrap().to_vec1().unwrap()
    }

    /// Least squares towards `y = x0 − 2 x1`, with scripted validation losses; records what
    /// each validation saw.
    struct Scripted {
        x: Tensor,
        y: Tensor,
        val_losses: Vec<f32>,
        seen: Vec<Vec<f32>>,
    }

    impl Scripted {
        fn new(val_losses: Vec<f32>) -> Self {
            let xs: Vec<f32> = (0..16)
                .flat_map(|i| [i as f32 / 8.0, (i % 5) as f32])
                .collect();
            let ys: Vec<f32> = xs.chunks(2).map(|c| c[0] - 2.0 * c[1]).collect();
            Self {
                x: Tensor::from_vec(xs, (16, 2), &Device::Cpu).unwrap(),
                y: Tensor::from_vec(ys, (16, 1), &Device::Cpu).unwrap(),
                val_losses,
                seen: Vec::new(),
            }
        }
    }

    impl Objective<Toy> for Scripted {
        fn loss(&mut self, net: &Toy, ids: &[usize], _: &mut ChaCha8Rng) -> Result<Option<Tensor>> {
            let rows: Vec<u32> = ids.iter().map(|&i| i as u32).collect();
            let idx = Tensor::from_vec(rows, ids.len(), &Device::Cpu)?;
            let pred = net.0.forward(&self.x.index_select(&idx, 0)?)?;
            let d = (pred - self.y.index_select(&idx, 0)?)?;
            Ok(Some(d.sqr()?.mean_all()?))
        }

        fn validate(&mut self, net: &Toy) -> Result<Validation> {
            let loss = self.val_losses[self.seen.len()];
            self.seen.push(values(net));
            Ok(Validation {
                loss,
                metrics: None,
                rmse: None,
                accuracy: None,
            })
        }
    }

    fn schedule(epochs: usize, patience: Option<usize>, seed: u64) -> Schedule {
        Schedule {
            epochs,
            batch_size: 4,
            learning_rate: 0.05,
            patience,
            seed,
            ..Schedule::default()
        }
    }

    fn run(s: &Schedule, n_val: usize, obj: &mut Scripted) -> (Toy, Vec<TrainEvent>) {
        let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
        let mut events = Vec::new();
        let train = (0..16).collect();
        let (net, _) =
            fit::<Toy>(&1, s, train, n_val, &mut rng, obj, &mut |e| events.push(e)).unwrap();
        (net, events)
    }

    fn epochs(events: &[TrainEvent]) -> Vec<(usize, bool)> {
        events
            .iter()
            .filter_map(|e| match e {
                TrainEvent::Epoch(r) => Some((r.epoch, r.best)),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn same_seed_same_weights_other_seed_other_weights() {
        let fit = |seed| values(&run(&schedule(3, None, seed), 0, &mut Scripted::new(vec![])).0);
        assert_eq!(fit(5), fit(5));
        assert_ne!(fit(5), fit(6));
    }

    #[test]
    fn patience_stops_early_and_the_best_epoch_is_restored() {
        let mut obj = Scripted::new(vec![3.0, 1.0, 2.0, 2.5, 2.7, 0.5, 0.4]);
        let (net, events) = run(&schedule(7, Some(2), 1), 1, &mut obj);
        assert_eq!(
            epochs(&events),
            vec![(1, true), (2, true), (3, false), (4, false)]
        );
        assert_eq!(
            events.last(),
            Some(&TrainEvent::EarlyStop {
                epoch: 4,
                best_epoch: 2
            })
        );
        assert_eq!(obj.seen.len(), 4);
        assert_ne!(obj.seen[1], obj.seen[3], "training moved the weights");
        assert_eq!(values(&net), obj.seen[1]);
    }

    #[test]
    fn without_validation_every_epoch_runs_and_the_last_is_kept() {
        let mut obj = Scripted::new(vec![]);
        let (net, events) = run(&schedule(4, Some(1), 2), 0, &mut obj);
        assert_eq!(
            epochs(&events),
            vec![(1, true), (2, true), (3, true), (4, true)]
        );
        let batches = events
            .iter()
            .filter(|e| matches!(e, TrainEvent::Batch { .. }))
            .count();
        assert_eq!(batches, 16);
        assert!(obj.seen.is_empty());
        assert!(matches!(
            events[0],
            TrainEvent::Start {
                n_train: 16,
                n_val: 0,
                batches_per_epoch: 4,
                epochs: 4
            }
        ));
        // It learnt: the loss of the last epoch is below the first's.
        let losses: Vec<f32> = events
            .iter()
            .filter_map(|e| match e {
                TrainEvent::Epoch(r) => Some(r.train_loss),
                _ => None,
            })
            .collect();
        assert!(losses[3] < losses[0], "{losses:?}");
        assert_eq!(values(&net).len(), 3);
    }
}
