//! The public code's training samples for its LSTM, and the fit (`../shared/docs/seed-method.md`,
//! § 6).
//!
//! Per sequence with ground truth: its Mid-360 frames cut into the non-overlapping windows of
//! [`WINDOW_FRAMES`] only (no tail window, unlike at run time), each keyed by its **first**
//! frame's time; DBSCAN(1 m, 10) on the window's points (not the 2 m of the run); per cluster
//! the 9 features of [`super::windows::clusters`]; the ground truth nearest in time to the key
//! (integer microseconds; of two equally near, the earlier); a cluster is the UAV when in any
//! frame where it has points its mean lies within [`LABEL_RADIUS_M`] of that truth.
//!
//! [`fit_seed_lstm`] holds out a deterministic share of the sequences ([`VAL_SHARE`], at least one
//! where there are two or more; drawn from the training seed over the sequences sorted by
//! name) for choosing the best epoch, and trains on the rest with
//! [`mmuav_learn::fit_seed_lstm`].

use mmuav_core::{Modality, Point, Stamped, Timestamp};
use mmuav_detect::{Clustering, Dbscan};
use mmuav_io::Sequence;
use mmuav_learn::seed::SeedLstm;
use mmuav_learn::{SeedSample, SeedTrainConfig, SeedTrainReport};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use super::windows::{clusters, windows, WindowCluster, WindowPoints, WINDOW_FRAMES};
use crate::train::{TrainOptions, TrainProgress};
use crate::PipelineError;

/// DBSCAN radius of the training windows, metres.
pub const LABEL_EPS_M: f64 = 1.0;
/// DBSCAN points of the training windows.
pub const LABEL_MIN_POINTS: usize = 10;
/// A cluster whose mean in some frame lies within this of the truth is the UAV, metres.
pub const LABEL_RADIUS_M: f64 = 1.0;
/// Share of the sequences held out for validation.
pub const VAL_SHARE: f64 = 0.2;

/// One training window: its key, the truth used, and its clusters with their labels.
#[derive(Debug, Clone)]
pub struct LabelledWindow {
    /// The window's first frame's time.
    pub key: Timestamp,
    /// The ground truth nearest in time to the key, and its time.
    pub truth: Stamped<Point>,
    pub clusters: Vec<(WindowCluster, bool)>,
}

/// The ground truth nearest in time to `t` in `truth` (ascending in time): of two equally
/// near, the earlier.
pub fn nearest_truth(truth: &[Stamped<Point>], t: Timestamp) -> Option<Stamped<Point>> {
    let after = truth.partition_point(|s| s.t < t);
    [after.checked_sub(1), Some(after)]
        .into_iter()
        .flatten()
        .filter_map(|i| truth.get(i).map(|s| (s.t.abs_diff(t), i)))
        .min()
        .and_then(|(_, i)| truth.get(i).cloned())
}

/// The labelled windows of a sequence's Mid-360 `frames` against its `truth` (both ascending
/// in time). Windows without points are left out; without truth there are none.
pub fn label_windows(
    frames: &[Stamped<Vec<Point>>],
    truth: &[Stamped<Point>],
) -> Result<Vec<LabelledWindow>, PipelineError> {
    let mut ranges = windows(frames.len());
    // The last range is the run's tail window; training uses the non-overlapping ones only.
    ranges.truncate(frames.len() / WINDOW_FRAMES);
    let mut dbscan = Dbscan::new(LABEL_EPS_M, LABEL_MIN_POINTS)?;
    let mut clustering = Clustering::default();
    let mut out = Vec::new();
    for range in ranges {
        let Some(win) = frames.get(range) else {
            continue;
        };
        let Some(key) = win.first().map(|f| f.t) else {
            continue;
        };
        let w = WindowPoints::stack(win);
        if w.points.is_empty() {
            continue;
        }
        let Some(gt) = nearest_truth(truth, key) else {
            continue;
        };
        dbscan.run_into(&w.points, &mut clustering);
        let labelled = clusters(&w, &clustering)
            .into_iter()
            .map(|c| {
                let uav = c
                    .means
                    .iter()
                    .flatten()
                    .any(|m| (m - gt.value).norm() <= LABEL_RADIUS_M);
                (c, uav)
            })
            .collect();
        out.push(LabelledWindow {
            key,
            truth: gt,
            clusters: labelled,
        });
    }
    Ok(out)
}

/// The labelled windows of one sequence, loaded from its folder (its Mid-360 frames and its
/// ground truth).
pub fn sequence_windows(seq: &Sequence) -> Result<Vec<LabelledWindow>, PipelineError> {
    let (frames, _) = seq.load_points(Modality::Lidar360)?;
    let mut truth = seq.ground_truth()?;
    truth.sort_by_key(|s| s.t);
    label_windows(&frames, &truth)
}

/// The LSTM's samples of some labelled windows.
pub fn samples_of(windows: &[LabelledWindow]) -> Vec<SeedSample> {
    windows
        .iter()
        .flat_map(|w| w.clusters.iter().map(|(c, uav)| (c.features.clone(), *uav)))
        .collect()
}

/// What the seed LSTM's training did.
#[derive(Debug, Clone, Serialize)]
pub struct SeedReport {
    pub train_sequences: usize,
    pub val_sequences: usize,
    /// Windows with points, over all sequences.
    pub windows: usize,
    /// Cluster samples and UAV samples, over all sequences.
    pub samples: usize,
    pub positives: usize,
    /// The fit: samples per split, best epoch, its validation loss and accuracy.
    pub fit: SeedTrainReport,
}

/// Indices into `seqs` held out for validation: [`VAL_SHARE`] of them (rounded, at least one
/// where there are two or more, never all), drawn with `seed` from the sequences sorted by
/// name; ascending.
pub fn validation_sequences(seqs: &[&Sequence], seed: u64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..seqs.len()).collect();
    order.sort_by(|&a, &b| seqs[a].name.cmp(&seqs[b].name).then(a.cmp(&b)));
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    let n = seqs.len();
    let mut k = (n as f64 * VAL_SHARE).round() as usize;
    if n >= 2 {
        k = k.clamp(1, n - 1);
    } else {
        k = 0;
    }
    let mut val: Vec<usize> = order.into_iter().take(k).collect();
    val.sort_unstable();
    val
}

/// Trains the seed LSTM on the sequences with ground truth (others are left out), with the
/// public recipe for [`TrainOptions::seed_epochs`] epochs and [`TrainOptions::seed`].
pub fn fit_seed_lstm(
    seqs: &[Sequence],
    opts: &TrainOptions,
    progress: &(dyn Fn(TrainProgress) + Sync),
) -> Result<(SeedLstm, SeedReport), PipelineError> {
    let labelled = crate::train::labelled(seqs)?;
    let per_seq: Vec<Vec<LabelledWindow>> = labelled
        .par_iter()
        .map(|s| {
            let r = sequence_windows(s).map_err(|e| e.in_sequence(&s.name));
            progress(TrainProgress::Collected {
                set: "seed",
                sequence: s.name.clone(),
            });
            r
        })
        .collect::<Result<_, _>>()?;
    let val_idx = validation_sequences(&labelled, opts.seed);
    let mut train = Vec::new();
    let mut val = Vec::new();
    for (i, w) in per_seq.iter().enumerate() {
        let s = samples_of(w);
        if val_idx.binary_search(&i).is_ok() {
            val.extend(s);
        } else {
            train.extend(s);
        }
    }
    let samples = train.len() + val.len();
    let positives = train.iter().chain(&val).filter(|s| s.1).count();
    if positives == 0 {
        return Err(PipelineError::Data(format!(
            "seed: no Mid-360 cluster comes within {LABEL_RADIUS_M} m of the ground truth: \
             nothing to learn the UAV from"
        )));
    }
    let config = SeedTrainConfig {
        epochs: opts.seed_epochs,
        seed: opts.seed,
        ..SeedTrainConfig::default()
    };
    let (model, fit) = mmuav_learn::fit_seed_lstm(&train, &val, &config, &mut |event| {
        progress(TrainProgress::Model {
            set: "seed",
            model: "lstm",
            event,
        })
    })?;
    Ok((
        model,
        SeedReport {
            train_sequences: labelled.len() - val_idx.len(),
            val_sequences: val_idx.len(),
            windows: per_seq.iter().map(Vec::len).sum(),
            samples,
            positives,
            fit,
        },
    ))
}
