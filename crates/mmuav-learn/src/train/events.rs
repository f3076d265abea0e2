//! What training reports: per-epoch numbers, progress events, and binary classification
//! metrics.

/// Binary classification metrics at a threshold.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClassMetrics {
    /// tp / (tp + fp); 0 when nothing is predicted positive.
    pub precision: f32,
    /// tp / (tp + fn); 0 when there are no positives.
    pub recall: f32,
    /// (tp + tn) / n.
    pub accuracy: f32,
    pub tp: usize,
    pub fp: usize,
    pub tn: usize,
    pub fn_: usize,
}

impl ClassMetrics {
    /// Metrics of probabilities `probs` against boolean labels at `threshold`.
    pub fn compute(probs: &[f32], labels: &[bool], threshold: f32) -> Self {
        let (mut tp, mut fp, mut tn, mut fn_) = (0, 0, 0, 0);
        for (p, &l) in probs.iter().zip(labels) {
            match (*p >= threshold, l) {
                (true, true) => tp += 1,
                (true, false) => fp += 1,
                (false, false) => tn += 1,
                (false, true) => fn_ += 1,
            }
        }
        Self::from_counts(tp, fp, tn, fn_)
    }

    /// Metrics of the counts of true/false positives and negatives.
    pub fn from_counts(tp: usize, fp: usize, tn: usize, fn_: usize) -> Self {
        let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f32 / b as f32 };
        Self {
            precision: ratio(tp, tp + fp),
            recall: ratio(tp, tp + fn_),
            accuracy: ratio(tp + tn, tp + fp + tn + fn_),
            tp,
            fp,
            tn,
            fn_,
        }
    }
}

/// What a trainer reports at the end of an epoch.
#[derive(Debug, Clone, PartialEq)]
pub struct EpochReport {
    /// 1-based epoch number.
    pub epoch: usize,
    /// Maximum number of epochs.
    pub epochs: usize,
    /// Mean training loss over the epoch's mini-batches.
    pub train_loss: f32,
    /// Loss on the validation split (none without one).
    pub val_loss: Option<f32>,
    /// Cluster classifier: validation precision/recall/accuracy; spotter: of its candidates
    /// against the true targets (see [`crate::vision::spotter`]).
    pub val_metrics: Option<ClassMetrics>,
    /// Centre regressor: validation RMS centre error, metres; spotter: RMS position error of
    /// the found targets, pixels.
    pub val_rmse: Option<f32>,
    /// Crop classifier only: validation accuracy over the four types.
    pub val_accuracy: Option<f32>,
    /// Whether this epoch is the best so far (its weights are kept).
    pub best: bool,
}

/// Training progress, for a progress bar; the library itself never prints.
#[derive(Debug, Clone, PartialEq)]
pub enum TrainEvent {
    /// Training starts: sizes of the splits and the number of batches per epoch.
    Start {
        n_train: usize,
        n_val: usize,
        batches_per_epoch: usize,
        epochs: usize,
    },
    /// One mini-batch done.
    Batch {
        epoch: usize,
        batch: usize,
        batches: usize,
        loss: f32,
    },
    /// One epoch done.
    Epoch(EpochReport),
    /// Validation loss stopped improving; the best epoch's weights are restored.
    EarlyStop { epoch: usize, best_epoch: usize },
}
