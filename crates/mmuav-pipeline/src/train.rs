//! Training every learned part from sequences with ground truth.
//!
//! Labels come from the truth, interpolated to each candidate's time ([`crate::label::Truth`]):
//! a candidate is the UAV when its centroid lies within `label_distance_m` of the truth (for
//! radar, within the larger of that and `radar_label_fraction` × range: the radar's 1.5° angle
//! noise puts a true return up to ~3σ ≈ 0.08 × range off the UAV). Candidates at times the truth does not cover are left out. Clutter candidates
//! far outnumber the UAV's; they are thinned evenly (every k-th, no randomness) to at most
//! `max_negatives_per_positive` per UAV sample, so training stays fast and balanced.
//!
//! Per model set (the full method's, on its per-frame clusters, and the report method's, on
//! its window clusters): the classifier on all labelled candidates, the centre regressor on
//! the UAV's lidar clusters (target: truth − centroid), then the bias model on what the centre
//! regressor leaves (target: truth − regressed centre, against the regressed centre). The UAV
//! type model on the UAV's lidar clusters of the full set. The seed method's LSTM on its own
//! samples, with the public recipe ([`crate::seed::train`]).

use mmuav_core::{Detection, Modality, Point, UavType, Vec3};
use mmuav_detect::{detect_candidates, ClusterSeq, DetectConfig};
use mmuav_io::Sequence;
use mmuav_learn::{
    BiasModel, CentreConfig, CentreRegressor, CentreTrainConfig, Classifier, ClassifierConfig,
    ClassifierTrainConfig, Models, Schedule, TrainEvent,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::label::Truth;
use crate::sensors::SensorData;
use crate::uavtype::TypeModel;
use crate::{PipelineError, PipelineModels};

/// Settings of `mmuav train`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainOptions {
    pub label_distance_m: f64,
    pub radar_label_fraction: f64,
    /// Longest truth gap interpolated across, µs.
    pub truth_max_gap_us: i64,
    pub max_negatives_per_positive: usize,
    pub classifier_epochs: usize,
    pub centre_epochs: usize,
    pub seed: u64,
    /// Also train the report method's models (in `DIR/original/`).
    pub original: bool,
    /// Train the type stage from the sequences' `Image/` frames ([`crate::vision`]).
    pub images: bool,
    /// A camera calibration file to use as it is, instead of estimating one from the split.
    pub camera: Option<std::path::PathBuf>,
    /// Epochs of the crop classifier.
    pub image_epochs: usize,
    /// Epochs of the spotter (at most: it stops early on held-out views); 0 trains none.
    pub spotter_epochs: usize,
    /// Epochs of the seed method's LSTM ([`crate::seed::train`], the public recipe's 20); 0
    /// trains none.
    pub seed_epochs: usize,
    /// Train the track judge ([`train_judge`]): two more classifier fits, on halves of the
    /// split, so that the judge learns from tracks the way a classifier that never saw them
    /// makes them.
    pub judge: bool,
}

impl TrainOptions {
    /// The labels' radius: [`TrainOptions::label_distance_m`], and for the radar
    /// [`TrainOptions::radar_label_fraction`] of the range.
    pub fn label_radius(&self) -> crate::label::LabelRadius {
        crate::label::LabelRadius {
            metres: self.label_distance_m,
            radar_fraction: self.radar_label_fraction,
        }
    }
}

impl Default for TrainOptions {
    fn default() -> Self {
        Self {
            label_distance_m: 1.5,
            radar_label_fraction: 0.08,
            truth_max_gap_us: 500_000,
            max_negatives_per_positive: 4,
            classifier_epochs: 25,
            centre_epochs: 25,
            seed: 7,
            original: true,
            images: true,
            camera: None,
            image_epochs: 40,
            spotter_epochs: 30,
            seed_epochs: 20,
            judge: true,
        }
    }
}

/// Progress of training, for a progress bar.
#[derive(Debug, Clone)]
pub enum TrainProgress {
    /// One sequence's candidates labelled.
    Collected { set: &'static str, sequence: String },
    /// An event of one model's training.
    Model {
        set: &'static str,
        model: &'static str,
        event: TrainEvent,
    },
    /// A step of the type stage's training.
    Vision(String),
}

/// What one sequence contributes.
#[derive(Debug, Clone, Default)]
pub struct Samples {
    pub classifier: Vec<(ClusterSeq, bool)>,
    pub centre: Vec<(Vec<Point>, Vec3)>,
    /// The UAV's lidar clusters as detections (for the type model).
    pub uav: Vec<Detection>,
    pub class: Option<UavType>,
    pub candidates: usize,
    pub unlabelled: usize,
}

/// Numbers worth printing after training.
#[derive(Debug, Clone, Default, Serialize)]
pub struct SetReport {
    pub sequences: usize,
    pub candidates: usize,
    pub positives: usize,
    pub negatives_used: usize,
    pub negatives_total: usize,
    pub centre_samples: usize,
    pub centroid_rmse_m: f64,
    pub centre_rmse_m: f64,
    pub corrected_rmse_m: f64,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct TrainReport {
    pub full: SetReport,
    pub original: Option<SetReport>,
    pub type_prior: Option<String>,
    /// The type stage's training, where the split has images.
    pub vision: Option<crate::vision::VisionTrainReport>,
    /// The seed method's LSTM (none with `seed_epochs` 0).
    pub seed: Option<crate::seed::train::SeedReport>,
    /// Why the seed LSTM was not trained, where the split could not train it (one class only).
    pub seed_skipped: Option<String>,
    /// The track judge's training figures, where it was trained.
    pub judge: Option<JudgeReport>,
    /// Why the track judge was not trained, where the split could not train it.
    pub judge_skipped: Option<String>,
}

/// What the track judge was trained on.
#[derive(Debug, Clone, Default, Serialize)]
pub struct JudgeReport {
    /// Eligible tracks over the split's sequences, and of them the UAV's.
    pub tracks: usize,
    pub uav_tracks: usize,
    /// Of those tracks, the last-resort pass's (tracked from every detection, in the air).
    pub last_resort_tracks: usize,
    /// Sequences in which some track is the UAV's, and in which the judge's pick is one.
    pub sequences_with_uav: usize,
    pub sequences_picked_right: usize,
    /// The same for the picker's rules, on the same tracks.
    pub sequences_rules_right: usize,
    pub train_accuracy: f64,
}

/// Labels one sequence's candidates under a detection config.
pub fn collect(
    seq: &Sequence,
    detect: &DetectConfig,
    opts: &TrainOptions,
) -> Result<Samples, PipelineError> {
    let truth = Truth::new(seq.ground_truth()?, opts.truth_max_gap_us);
    let class = seq.class()?;
    let data = SensorData::load(seq)?;
    collect_loaded(&data, &truth, class, detect, opts)
}

/// [`collect`] on data already in memory.
pub fn collect_loaded(
    data: &SensorData,
    truth: &Truth,
    class: Option<UavType>,
    detect: &DetectConfig,
    opts: &TrainOptions,
) -> Result<Samples, PipelineError> {
    let cands = detect_candidates(&data.mid360, &data.avia, &data.radar, detect)?.candidates;
    let mut out = Samples {
        class,
        candidates: cands.len(),
        ..Samples::default()
    };
    for c in cands {
        let Some(tp) = truth.at(c.t) else {
            out.unlabelled += 1;
            continue;
        };
        let lidar = c.sensor.is_lidar();
        let is_uav = opts.label_radius().contains(c.sensor, &tp, &c.centroid);
        if is_uav && lidar && !c.points.is_empty() {
            out.centre.push((c.points.clone(), tp - c.centroid));
            out.uav.push(Detection {
                t: c.t,
                position: c.centroid,
                sensor: c.sensor,
                score: 1.0,
                n_points: c.points.len(),
            });
        }
        out.classifier.push((c.seq, is_uav));
    }
    Ok(out)
}

/// Keeps every positive and an evenly spread subset of the negatives.
fn balance(
    samples: Vec<(ClusterSeq, bool)>,
    per_positive: usize,
) -> (Vec<(ClusterSeq, bool)>, usize, usize) {
    let pos = samples.iter().filter(|s| s.1).count();
    let neg = samples.len() - pos;
    let want = (pos.max(1) * per_positive).max(200);
    let step = neg.div_ceil(want).max(1);
    let mut k = 0usize;
    let mut used = 0usize;
    let kept: Vec<_> = samples
        .into_iter()
        .filter(|s| {
            if s.1 {
                return true;
            }
            k += 1;
            let keep = (k - 1).is_multiple_of(step);
            used += usize::from(keep);
            keep
        })
        .collect();
    (kept, used, neg)
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), e| (s + e * e, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

/// Trains one model set on the labelled samples.
fn train_set(
    set: &'static str,
    samples: Vec<Samples>,
    classifier_cfg: &ClassifierConfig,
    opts: &TrainOptions,
    progress: &(dyn Fn(TrainProgress) + Sync),
) -> Result<(Models, SetReport), PipelineError> {
    let mut rep = SetReport {
        sequences: samples.len(),
        ..SetReport::default()
    };
    let mut cls = Vec::new();
    let mut centre = Vec::new();
    for s in samples {
        rep.candidates += s.candidates;
        cls.extend(s.classifier);
        centre.extend(s.centre);
    }
    rep.positives = cls.iter().filter(|s| s.1).count();
    if rep.positives == 0 {
        return Err(PipelineError::Data(format!(
            "{set}: no candidate lies within {} m of the ground truth: nothing to learn the UAV from",
            opts.label_distance_m
        )));
    }
    let (cls, used, total) = balance(cls, opts.max_negatives_per_positive);
    rep.negatives_used = used;
    rep.negatives_total = total;
    let tc = ClassifierTrainConfig {
        schedule: Schedule {
            epochs: opts.classifier_epochs,
            seed: opts.seed,
            ..Schedule::default()
        },
        ..ClassifierTrainConfig::default()
    };
    let classifier = Classifier::fit(&cls, classifier_cfg, &tc, &mut |event| {
        progress(TrainProgress::Model {
            set,
            model: "classifier",
            event,
        })
    })?;
    rep.centre_samples = centre.len();
    let (centre_model, bias) = if centre.len() >= 20 {
        let cc = CentreTrainConfig {
            epochs: opts.centre_epochs,
            seed: opts.seed,
            ..CentreTrainConfig::default()
        };
        let reg = CentreRegressor::fit(&centre, &CentreConfig::default(), &cc, &mut |event| {
            progress(TrainProgress::Model {
                set,
                model: "centre",
                event,
            })
        })?;
        let pts: Vec<&[Point]> = centre.iter().map(|(p, _)| p.as_slice()).collect();
        let offsets = reg.predict(&pts)?;
        let mut bias_samples = Vec::with_capacity(centre.len());
        let mut e_mean = Vec::new();
        let mut e_reg = Vec::new();
        for ((p, truth_off), pred_off) in centre.iter().zip(&offsets) {
            let Some(m) = mmuav_detect::features::mean(p.iter()) else {
                debug_assert!(false, "a centre sample without points");
                continue;
            };
            let regressed = m + pred_off;
            let truth = m + truth_off;
            e_mean.push(truth_off.norm());
            e_reg.push((truth - regressed).norm());
            bias_samples.push((regressed, truth - regressed));
        }
        let bias = BiasModel::fit_with(&bias_samples, 1e-4)?;
        rep.centroid_rmse_m = rms(e_mean.into_iter());
        rep.centre_rmse_m = rms(e_reg.into_iter());
        rep.corrected_rmse_m = rms(bias_samples
            .iter()
            .map(|(p, r)| (r - bias.predict(*p)).norm()));
        (Some(reg), Some(bias))
    } else {
        (None, None)
    };
    Ok((
        Models {
            classifier: Some(classifier),
            centre: centre_model,
            bias,
            ..Models::default()
        },
        rep,
    ))
}

/// The sequences with ground truth; an error where none has.
pub(crate) fn labelled(seqs: &[Sequence]) -> Result<Vec<&Sequence>, PipelineError> {
    let labelled: Vec<&Sequence> = seqs
        .iter()
        .filter(|s| s.has(Modality::GroundTruth))
        .collect();
    if labelled.is_empty() {
        return Err(PipelineError::Data(
            "no sequence has ground_truth/: training needs a split with ground truth".into(),
        ));
    }
    Ok(labelled)
}

/// Trains every learned part on the sequences (each must have ground truth).
pub fn train(
    seqs: &[Sequence],
    opts: &TrainOptions,
    progress: &(dyn Fn(TrainProgress) + Sync),
) -> Result<(PipelineModels, TrainReport), PipelineError> {
    let labelled = labelled(seqs)?;
    let gather = |set: &'static str, cfg: &DetectConfig| -> Result<Vec<Samples>, PipelineError> {
        labelled
            .par_iter()
            .map(|s| {
                let r = collect(s, cfg, opts).map_err(|e| e.in_sequence(&s.name));
                progress(TrainProgress::Collected {
                    set,
                    sequence: s.name.clone(),
                });
                r
            })
            .collect()
    };
    let full_samples = gather("full", &DetectConfig::default())?;
    // Per labelled sequence, its type and UAV detections (where it has a type).
    let per_seq: Vec<Option<(UavType, Vec<Detection>)>> = full_samples
        .iter()
        .map(|s| s.class.map(|c| (c, s.uav.clone())))
        .collect();
    let type_data: Vec<(UavType, Vec<Detection>)> = per_seq.iter().flatten().cloned().collect();
    let uav_type = TypeModel::fit(&type_data);
    // The judge's folds need the samples before the full set's training takes them.
    let folds: Option<[Vec<Samples>; 2]> = opts.judge.then(|| {
        [0, 1].map(|k| {
            full_samples
                .iter()
                .enumerate()
                .filter(|(i, _)| i % 2 != k)
                .map(|(_, s)| s.clone())
                .collect()
        })
    });
    let (mut full, full_rep) = train_set(
        "full",
        full_samples,
        &ClassifierConfig::default(),
        opts,
        progress,
    )?;
    let (judge_rep, judge_skipped) = match folds {
        Some(folds) => match train_judge(&labelled, folds, opts, progress) {
            Ok((judge, rep)) => {
                full.judge = Some(judge);
                (Some(rep), None)
            }
            Err(PipelineError::Data(why))
            | Err(PipelineError::Learn(mmuav_learn::LearnError::Data(why))) => (None, Some(why)),
            Err(e) => return Err(e),
        },
        None => (None, None),
    };
    let (original, original_rep) = if opts.original {
        let samples = gather("original", &DetectConfig::original())?;
        let (m, r) = train_set(
            "original",
            samples,
            &ClassifierConfig::original(),
            opts,
            progress,
        )?;
        (m, Some(r))
    } else {
        (Models::default(), None)
    };
    let (vision, vision_rep) = if opts.images {
        match train_type_stage(&labelled, &per_seq, opts, progress)? {
            Some((m, r)) => (Some(m), Some(r)),
            None => (None, None),
        }
    } else {
        (None, None)
    };
    // The seed LSTM needs both classes among the Mid-360's window clusters; a split without
    // (a short or UAV-less one) still trains the rest, and its models folder then runs the
    // seed method with the built-in LSTM ([`PipelineModels::load`]).
    let (seed, seed_rep, seed_skipped) = match train_seed_lstm(seqs, opts, progress) {
        Ok(Some((m, r))) => (Some(m), Some(r), None),
        Ok(None) => (None, None, None),
        Err(PipelineError::Data(why))
        | Err(PipelineError::Learn(mmuav_learn::LearnError::Data(why))) => (None, None, Some(why)),
        Err(e) => return Err(e),
    };
    let report = TrainReport {
        full: full_rep,
        original: original_rep,
        type_prior: uav_type.prior.map(|t| t.name().to_string()),
        vision: vision_rep,
        seed: seed_rep,
        seed_skipped,
        judge: judge_rep,
        judge_skipped,
    };
    Ok((
        PipelineModels {
            full,
            original,
            uav_type,
            vision,
            seed,
        },
        report,
    ))
}

/// The track judge's ridge strength (on standardised columns, per sample). Not tuned: small,
/// to keep the Newton steps finite where a column separates the classes outright.
pub const JUDGE_RIDGE: f64 = 1e-3;

/// Trains the track judge by cross-fitting: the full set's classifier, centre and bias models
/// are fitted again on each half of the labelled sequences (`folds[k]` holds the samples of the
/// sequences whose index is not k modulo 2), and the full method's tracker runs on the other
/// half with them. Each eligible track's evidence row is labelled the UAV's when at least half
/// of its hits lie within the label radius of the truth at their time. Fitting on tracks of a
/// classifier that had seen their sequences would teach the judge a classifier surer than it
/// is on new data.
fn train_judge(
    labelled: &[&Sequence],
    folds: [Vec<Samples>; 2],
    opts: &TrainOptions,
    progress: &(dyn Fn(TrainProgress) + Sync),
) -> Result<(mmuav_learn::TrackJudge, JudgeReport), PipelineError> {
    let mut all: Vec<SequenceRows> = Vec::new();
    for (k, samples) in folds.into_iter().enumerate() {
        let set = if k == 0 {
            "judge fold 1"
        } else {
            "judge fold 2"
        };
        let (fold_models, _) =
            train_set(set, samples, &ClassifierConfig::default(), opts, progress)?;
        let models = PipelineModels {
            full: fold_models,
            ..PipelineModels::default()
        };
        let half: Vec<&Sequence> = labelled
            .iter()
            .enumerate()
            .filter(|(i, _)| i % 2 == k)
            .map(|(_, s)| *s)
            .collect();
        all.extend(judge_rows_of(&half, set, &models, opts, progress)?);
    }
    fit_judge(&all)
}

/// Refits only the track judge, on `seqs` (those with ground truth) tracked with `models` as
/// they are: models that never saw these sequences make the judge's tracks the way they make
/// them on new data, so no cross-fitting is needed. `models`' own judge plays no part (the
/// rules pick alone while the rows are gathered). For adapting a judge to more, or other,
/// worlds than its models were trained on, at the cost of one tracking pass.
pub fn train_judge_only(
    seqs: &[Sequence],
    models: &PipelineModels,
    opts: &TrainOptions,
    progress: &(dyn Fn(TrainProgress) + Sync),
) -> Result<(mmuav_learn::TrackJudge, JudgeReport), PipelineError> {
    let labelled = labelled(seqs)?;
    fit_judge(&judge_rows_of(&labelled, "judge", models, opts, progress)?)
}

/// The evidence rows of `seqs`, in their order, as the full method's tracker makes them with
/// `models` and the rules alone pick (no judge), each sequence reported to `progress` under
/// `set`.
fn judge_rows_of(
    seqs: &[&Sequence],
    set: &'static str,
    models: &PipelineModels,
    opts: &TrainOptions,
    progress: &(dyn Fn(TrainProgress) + Sync),
) -> Result<Vec<SequenceRows>, PipelineError> {
    let cfg = crate::PipelineConfig {
        track_judge: None,
        ..crate::PipelineConfig::method(crate::Method::Full)
    };
    let selection = cfg.tracker_config().selection;
    seqs.par_iter()
        .map(|s| {
            let r =
                judge_rows(s, &cfg, &selection, models, opts).map_err(|e| e.in_sequence(&s.name));
            progress(TrainProgress::Collected {
                set,
                sequence: s.name.clone(),
            });
            r
        })
        .collect()
}

/// Fits the judge to the sequences' rows and reports how it and the rules pick on them.
fn fit_judge(
    all: &[SequenceRows],
) -> Result<(mmuav_learn::TrackJudge, JudgeReport), PipelineError> {
    let rows: Vec<Vec<f64>> = all.iter().flat_map(|s| s.rows.iter().cloned()).collect();
    let labels: Vec<bool> = all.iter().flat_map(|s| s.labels.iter().copied()).collect();
    let judge = mmuav_learn::TrackJudge::fit(
        &mmuav_track::evidence::TRACK_FEATURES,
        &rows,
        &labels,
        JUDGE_RIDGE,
    )?;
    let mut rep = JudgeReport {
        tracks: rows.len(),
        uav_tracks: labels.iter().filter(|l| **l).count(),
        last_resort_tracks: all.iter().map(|s| s.last_resort).sum(),
        train_accuracy: judge.train_accuracy,
        ..JudgeReport::default()
    };
    for s in all.iter().filter(|s| s.labels.iter().any(|l| *l)) {
        rep.sequences_with_uav += 1;
        rep.sequences_rules_right += usize::from(s.rules_right);
        // The judge's pick: the likeliest row (the first of equals).
        let pick = s
            .rows
            .iter()
            .map(|r| judge.probability(r))
            .enumerate()
            .fold(None::<(usize, f64)>, |b, (i, p)| match b {
                Some((_, bp)) if bp >= p => b,
                _ => Some((i, p)),
            });
        rep.sequences_picked_right += usize::from(pick.is_some_and(|(i, _)| s.labels[i]));
    }
    Ok((judge, rep))
}

/// One sequence's evidence rows and labels, and whether the picker's rules chose a UAV track.
struct SequenceRows {
    rows: Vec<Vec<f64>>,
    labels: Vec<bool>,
    /// How many of the rows (the last ones) are the last-resort pass's.
    last_resort: usize,
    rules_right: bool,
}

fn judge_rows(
    seq: &Sequence,
    cfg: &crate::PipelineConfig,
    selection: &mmuav_track::SelectionConfig,
    models: &PipelineModels,
    opts: &TrainOptions,
) -> Result<SequenceRows, PipelineError> {
    let truth = Truth::new(seq.ground_truth()?, opts.truth_max_gap_us);
    let data = SensorData::load(seq)?;
    let s = crate::run::detect_and_score(&data, cfg, models)?;
    let kept = crate::run::tracker_input(&s.scored, s.ground.as_ref(), cfg);
    let Some(span) = crate::run::detection_span(&s.scored.detections) else {
        return Ok(SequenceRows {
            rows: Vec::new(),
            labels: Vec::new(),
            last_resort: 0,
            rules_right: false,
        });
    };
    let (tracks, _) = crate::run::track_stage(&kept, cfg)?;
    let radius = opts.label_radius();
    let is_uav = |t: &mmuav_track::Track| {
        let (mut n, mut near) = (0usize, 0usize);
        for st in t.steps() {
            if let mmuav_track::StepKind::Hit {
                sensor,
                measurement,
                ..
            } = &st.kind
            {
                if let Some(tp) = truth.at(st.t) {
                    n += 1;
                    near += usize::from(radius.contains(*sensor, &tp, measurement));
                }
            }
        }
        n > 0 && 2 * near >= n
    };
    let mut out = SequenceRows {
        rows: Vec::new(),
        labels: Vec::new(),
        last_resort: 0,
        rules_right: mmuav_track::best_track(&tracks, selection).is_some_and(is_uav),
    };
    let push = |out: &mut SequenceRows, tracks: &[mmuav_track::Track]| {
        for t in tracks.iter().filter(|t| selection.eligible(t)) {
            out.rows
                .push(mmuav_track::evidence::track_features(t, span).to_vec());
            out.labels.push(is_uav(t));
        }
    };
    push(&mut out, &tracks);
    // The judge weighs the last-resort pass's tracks too (every detection, however doubted):
    // it learns them as that pass makes them, not only from the tracks the classifier kept.
    if let Some(lr) = &cfg.last_resort {
        let (all, relaxed_cfg) = crate::run::last_resort_input(&s.scored, cfg, lr);
        let airborne = crate::run::last_resort_airborne(s.ground.as_ref(), lr);
        let (relaxed, _) = crate::run::track_stage_among(&all, &relaxed_cfg, &airborne)?;
        let before = out.rows.len();
        push(&mut out, &relaxed);
        out.last_resort = out.rows.len() - before;
    }
    Ok(out)
}

/// Only the seed method's LSTM (`mmuav train --method seed`), on the sequences with ground
/// truth: `None` with [`TrainOptions::seed_epochs`] 0.
pub fn train_seed_lstm(
    seqs: &[Sequence],
    opts: &TrainOptions,
    progress: &(dyn Fn(TrainProgress) + Sync),
) -> Result<Option<(mmuav_learn::SeedLstm, crate::seed::train::SeedReport)>, PipelineError> {
    if opts.seed_epochs == 0 {
        return Ok(None);
    }
    crate::seed::train::fit_seed_lstm(seqs, opts, progress).map(Some)
}

/// The type stage from the labelled sequences with images; the lidar cue of each sequence
/// comes from a size model fitted without it (leave one out), as it would at run time.
fn train_type_stage(
    labelled: &[&Sequence],
    per_seq: &[Option<(UavType, Vec<Detection>)>],
    opts: &TrainOptions,
    progress: &(dyn Fn(TrainProgress) + Sync),
) -> Result<
    Option<(
        crate::vision::VisionModels,
        crate::vision::VisionTrainReport,
    )>,
    PipelineError,
> {
    use crate::vision::{train_vision, VisionInput, VisionTrainOptions};
    let calibration = match &opts.camera {
        Some(p) => {
            Some(mmuav_camera::Rig::load(p).map_err(|e| PipelineError::Data(e.to_string()))?)
        }
        None => None,
    };
    let mut inputs = Vec::new();
    for (i, (s, own)) in labelled.iter().zip(per_seq).enumerate() {
        let Some((uav, own)) = own else {
            continue;
        };
        let truth = s
            .ground_truth()
            .map_err(|e| PipelineError::from(e).in_sequence(&s.name))?;
        let others: Vec<(UavType, Vec<Detection>)> = per_seq
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != i)
            .filter_map(|(_, d)| d.clone())
            .collect();
        let lidar = TypeModel::fit(&others).probabilities(own);
        inputs.push(VisionInput {
            seq: s,
            truth,
            uav: *uav,
            lidar,
        });
    }
    let mut vopts = VisionTrainOptions {
        calibration,
        ..VisionTrainOptions::default()
    };
    vopts.crop_train.schedule.epochs = opts.image_epochs;
    vopts.crop_train.schedule.seed = opts.seed;
    vopts.spotter_train = (opts.spotter_epochs > 0).then(|| {
        let mut c = vopts.spotter_train.clone().unwrap_or_default();
        c.schedule.epochs = opts.spotter_epochs;
        c.schedule.seed = opts.seed;
        c
    });
    train_vision(&inputs, &vopts, &|m: &str| {
        progress(TrainProgress::Vision(m.to_string()))
    })
}
