//! Training the type stage from a labelled split:
//!
//! 1. **Calibration** (unless the user gives one): blobs against each sequence's still
//!    background in a few downscaled frames, paired with the ground truth at the frame's time
//!    ([`mmuav_vision::calibrate`]), fit each view robustly (`mmuav_camera::estimate`), from the
//!    initial rig (the simulator's default, or the user's intrinsics).
//! 2. **Crops**: the ground truth, projected through that calibration at each frame's time,
//!    frames the UAV exactly as the track does at run time ([`mmuav_vision::keyframes::Framing`]); the frames where it
//!    spans most pixels, spread in time, give the training crops, labelled with the sequence's
//!    type. Their frames also give each sequence's fusion descriptor.
//! 3. **Fusion threshold**: the lowest at which no group of training sequences mixes two types,
//!    plus [`FUSION_MARGIN`] ([`mmuav_vision::fusion::learn_threshold`]); the groups found there are the
//!    crops' groups (held out together, capped together).
//! 4. **Lidar weight**: a classifier trained without a quarter of the groups votes on that
//!    quarter, and the weight that decides it best is kept
//!    ([`mmuav_vision::vote::learn_lidar_weight`]). The keyframes of the held-out quarter come
//!    from the truth, not from a track: the weight is set where the images are at their best.
//! 5. **The crop classifier**, on every group.

use image::RgbImage;
use mmuav_camera::estimate::{estimate, FitOptions};
use mmuav_camera::Rig;
use mmuav_core::{Modality, Point, Stamped, UavType};
use mmuav_io::image::{load_frames, Downscale, Pick, ReadOptions};
use mmuav_io::Sequence;
use mmuav_learn::vision::{
    CropClassifier, CropConfig, CropSample, CropTrainConfig, Spotter, SpotterConfig, SpotterSample,
    SpotterTrainConfig,
};
use mmuav_learn::TrainEvent;
use mmuav_vision::blobs::BlobConfig;
use mmuav_vision::calibrate::{correspondences, SampledFrames};
use mmuav_vision::fusion::{
    group, learn_threshold, median_descriptor, similarities, GroupingScore,
};
use mmuav_vision::vote::{learn_lidar_weight, Ballots, Probs};
use rayon::prelude::*;
use serde::Serialize;

use super::{
    classify_with, interpolate, keyframes, spotter_frames, spotter_view, spread, to_spotter_view,
    VisionConfig, VisionModels,
};
use crate::PipelineError;

/// One labelled training sequence.
#[derive(Debug, Clone)]
pub struct VisionInput<'a> {
    pub seq: &'a Sequence,
    pub truth: Vec<Stamped<Point>>,
    pub uav: UavType,
    /// The lidar cue's probabilities for this sequence, where it has evidence.
    pub lidar: Option<Probs>,
}

/// How to train the type stage.
#[derive(Debug, Clone)]
pub struct VisionTrainOptions {
    /// A calibration to use as it is; `None`: estimate one from the split.
    pub calibration: Option<Rig>,
    /// Where the estimate starts (and its lens model).
    pub initial: Rig,
    /// Frames per sequence read for the calibration (downscaled by 4).
    pub calibration_frames: usize,
    /// Frames per sequence read for training crops.
    pub crop_frames: usize,
    /// Every `holdout_every`-th group is held out to set the lidar weight.
    pub holdout_every: usize,
    pub crop_train: CropTrainConfig,
    /// Frames per sequence read (downscaled, [`super::SPOTTER_DOWNSCALE`]) to train the spotter.
    pub spotter_frames: usize,
    /// How the spotter trains; `None`: no spotter.
    pub spotter_train: Option<SpotterTrainConfig>,
    pub config: VisionConfig,
}

impl Default for VisionTrainOptions {
    fn default() -> Self {
        VisionTrainOptions {
            calibration: None,
            initial: Rig::mmaud_default(),
            calibration_frames: 48,
            crop_frames: 100,
            holdout_every: 4,
            crop_train: fixed_epochs(CropTrainConfig::default()),
            spotter_frames: 6,
            spotter_train: Some(SpotterTrainConfig::default()),
            config: VisionConfig::default(),
        }
    }
}

/// The crop classifier's schedule here: its epochs on every group, no early stopping. On
/// held-out recordings the loss rises from the first epoch while the accuracy rises too (the
/// net grows confident, on some recordings wrongly), so stopping on that loss hands back a
/// net of one epoch: on a development split (64 recordings, tested on 21 others, 40 epochs)
/// it gave 0.29 of the crops and 0.33 of the recordings, fixed epochs 0.75 and 0.81.
fn fixed_epochs(mut c: CropTrainConfig) -> CropTrainConfig {
    c.schedule.val_fraction = 0.0;
    c.schedule.patience = None;
    c
}

/// Added to the lowest threshold at which no training group mixes two types. A wrong merge
/// is the costly error, and the most alike strangers of a test split may be a little more
/// alike than the training split's: on the development splits strangers reached 0.37 and
/// siblings went down to 0.54 (the rim descriptor of [`mmuav_vision::fusion`]), so 0.1 keeps
/// clear of both.
pub const FUSION_MARGIN: f64 = 0.1;

/// One view's calibration fit.
#[derive(Debug, Clone, Serialize)]
pub struct ViewFit {
    pub view: String,
    pub correspondences: usize,
    pub inliers: usize,
    pub median_px: f64,
    pub p90_px: f64,
}

/// What training the type stage found.
#[derive(Debug, Clone, Serialize)]
pub struct VisionTrainReport {
    pub sequences: usize,
    pub calibration: String,
    pub views: Vec<ViewFit>,
    pub crops: usize,
    /// Crops per type, in [`UavType::index`] order.
    pub crops_per_type: [usize; 4],
    pub fusion_threshold: f64,
    /// The training split's grouping against its types.
    pub fusion: GroupingScore,
    pub lidar_weight: f64,
    /// Held-out accuracy of the images alone and of the vote with the lidar cue.
    pub heldout_images: Option<f64>,
    pub heldout_vote: Option<f64>,
    pub classifier_val_accuracy: Option<f64>,
    /// The spotter's training, where one was trained.
    pub spotter: Option<SpotterReport>,
}

/// A sequence's crops (with each one's span in pixels) and descriptor.
struct SeqCrops {
    crops: Vec<(RgbImage, f64)>,
    descriptor: Option<Vec<f32>>,
}

/// The calibration and where it came from.
fn calibrate(
    inputs: &[VisionInput],
    opts: &VisionTrainOptions,
) -> Result<(Rig, String, Vec<ViewFit>), PipelineError> {
    if let Some(rig) = &opts.calibration {
        return Ok((rig.clone(), "given".into(), Vec::new()));
    }
    let read = ReadOptions {
        expected: Some((opts.initial.width, opts.initial.height)),
        crop: None,
        downscale: Downscale::X4,
    };
    let corr: Vec<_> = inputs
        .par_iter()
        .flat_map_iter(|inp| {
            let n = inp.seq.frames(Modality::Image).len();
            let picks: Vec<Pick> = spread(n, opts.calibration_frames)
                .into_iter()
                .map(Pick::Index)
                .collect();
            let (loaded, _) = load_frames(inp.seq, &picks, &read);
            let sampled = SampledFrames {
                scale: 4,
                frames: loaded.into_iter().map(|f| (f.t, f.image)).collect(),
            };
            correspondences(
                &opts.initial,
                &sampled,
                |t| interpolate(&inp.truth, t),
                &BlobConfig::default(),
            )
        })
        .collect();
    let est = match estimate(&opts.initial, &corr, &FitOptions::default()) {
        Ok(e) => e,
        // Too few sightings to fit: the initial rig, said so in the report (and the run's
        // keyframes then miss the UAV where the rig is off: pass --camera).
        Err(e) => {
            return Ok((
                opts.initial.clone(),
                format!("the initial rig (estimation from the split failed: {e})"),
                Vec::new(),
            ))
        }
    };
    let views = est
        .fits
        .iter()
        .map(|f| ViewFit {
            view: f.camera.name.clone(),
            correspondences: f.correspondences,
            inliers: f.inliers,
            median_px: f.median_px,
            p90_px: f.p90_px,
        })
        .collect();
    Ok((est.rig, "estimated from the training split".into(), views))
}

/// The training crops and descriptor of one sequence.
fn crops_of(inp: &VisionInput, rig: &Rig, opts: &VisionTrainOptions) -> SeqCrops {
    let kf = keyframes(
        inp.seq,
        &inp.truth,
        rig,
        &opts.config,
        opts.crop_frames,
        50_000,
        super::Finder::None,
    );
    SeqCrops {
        crops: kf
            .crops
            .into_iter()
            .map(|(c, crop, _)| (crop, c.confidence))
            .collect(),
        descriptor: kf.descriptor,
    }
}

/// The samples of the sequences `which` selects, each crop labelled with its sequence's type
/// and group.
fn samples(
    inputs: &[VisionInput],
    crops: &[SeqCrops],
    groups: &[usize],
    which: &dyn Fn(usize) -> bool,
) -> Vec<CropSample> {
    let mut out = Vec::new();
    for (i, sc) in crops.iter().enumerate().filter(|(i, _)| which(*i)) {
        for (img, _) in &sc.crops {
            out.push(CropSample {
                image: img.clone(),
                uav: inputs[i].uav,
                group: u32::try_from(groups[i]).unwrap_or(u32::MAX),
            });
        }
    }
    out
}

fn fit_crops(
    s: &[CropSample],
    opts: &VisionTrainOptions,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<(CropClassifier, Option<f64>), PipelineError> {
    let mut val = None;
    let model = CropClassifier::fit(s, &CropConfig::default(), &opts.crop_train, &mut |e| {
        if let TrainEvent::Epoch(r) = &e {
            val = r.val_accuracy.map(f64::from).or(val);
            progress(&format!(
                "crop classifier epoch {}: loss {:.3}",
                r.epoch, r.train_loss
            ));
        }
    })
    .map_err(|e| PipelineError::Data(format!("crop classifier: {e}")))?;
    Ok((model, val))
}

/// Smallest span (full-resolution pixels) of the UAV's body at which a spotter view counts it
/// as a target: below it the UAV is a pixel or two of the shrunk view, and such views are
/// left out of the spotter's training rather than taught as empty sky.
const SPOTTER_MIN_SPAN_PX: f64 = 8.0;
/// The body size those spans are of, metres (the Mavic 3's diagonal).
const SPOTTER_BODY_M: f64 = 0.38;

/// The spotter's training views of one sequence: `opts.spotter_frames` frames spread in time,
/// each view with the ground truth's pixel where the UAV spans at least
/// [`SPOTTER_MIN_SPAN_PX`], or none where it is out of the view.
fn spotter_samples(inp: &VisionInput, rig: &Rig, opts: &VisionTrainOptions) -> Vec<SpotterSample> {
    let frames = inp.seq.frames(Modality::Image);
    let (loaded, _) = spotter_frames(inp.seq, rig, opts.spotter_frames);
    let mut out = Vec::new();
    for fr in &loaded {
        let Some(meta) = frames.get(fr.index) else {
            continue;
        };
        let p = interpolate(&inp.truth, meta.t);
        for cam in &rig.cameras {
            let Some(view) = spotter_view(&fr.image, cam) else {
                continue;
            };
            let seen =
                p.and_then(|p| Some((cam.project(&p)?, cam.pixels_across(&p, SPOTTER_BODY_M)?)));
            let targets = match seen {
                None => Vec::new(),
                Some((_, span)) if span < SPOTTER_MIN_SPAN_PX => continue,
                Some((px, _)) => {
                    let [x, y] = to_spotter_view(cam, px);
                    let inside =
                        x >= 0.0 && y >= 0.0 && x < view.width() as f32 && y < view.height() as f32;
                    if !inside {
                        continue;
                    }
                    vec![[x, y]]
                }
            };
            out.push(SpotterSample {
                image: view,
                targets,
            });
        }
    }
    out
}

/// What training the spotter found.
#[derive(Debug, Clone, Serialize)]
pub struct SpotterReport {
    pub views: usize,
    pub views_with_uav: usize,
    /// On the held-out views: the share of UAVs found, and of finds that were UAVs.
    pub val_recall: Option<f64>,
    pub val_precision: Option<f64>,
}

/// Trains the spotter on every sequence's views, where the options ask for one and some
/// view shows a UAV.
fn fit_spotter(
    inputs: &[VisionInput],
    rig: &Rig,
    opts: &VisionTrainOptions,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<(Option<Spotter>, Option<SpotterReport>), PipelineError> {
    let Some(cfg) = &opts.spotter_train else {
        return Ok((None, None));
    };
    progress("reading the spotter's views");
    let samples: Vec<SpotterSample> = inputs
        .par_iter()
        .flat_map_iter(|inp| spotter_samples(inp, rig, opts))
        .collect();
    let with_uav = samples.iter().filter(|s| !s.targets.is_empty()).count();
    if with_uav == 0 {
        return Ok((None, None));
    }
    let mut report = SpotterReport {
        views: samples.len(),
        views_with_uav: with_uav,
        val_recall: None,
        val_precision: None,
    };
    let model = Spotter::fit(&samples, &SpotterConfig::default(), cfg, &mut |e| {
        if let TrainEvent::Epoch(r) = &e {
            if let Some(m) = &r.val_metrics {
                report.val_recall = Some(f64::from(m.recall));
                report.val_precision = Some(f64::from(m.precision));
            }
            progress(&format!(
                "spotter epoch {}: loss {:.3}",
                r.epoch, r.train_loss
            ));
        }
    })
    .map_err(|e| PipelineError::Data(format!("spotter: {e}")))?;
    Ok((Some(model), Some(report)))
}

/// The held-out quarter's vote: the lidar weight, and the accuracy of images alone and of
/// the vote.
fn lidar_weight(
    inputs: &[VisionInput],
    crops: &[SeqCrops],
    groups: &[usize],
    opts: &VisionTrainOptions,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<(f64, Option<f64>, Option<f64>), PipelineError> {
    let every = opts.holdout_every.max(2);
    let held = |i: usize| groups[i] % every == every - 1;
    let train = samples(inputs, crops, groups, &|i| !held(i));
    let held_idx: Vec<usize> = (0..inputs.len()).filter(|&i| held(i)).collect();
    let types: std::collections::BTreeSet<_> = train.iter().map(|s| s.uav).collect();
    if held_idx.is_empty() || types.len() < 2 {
        return Ok((opts.config.lidar_weight, None, None));
    }
    let (model, _) = fit_crops(&train, opts, progress)?;
    let mut ballots = Vec::new();
    for &i in &held_idx {
        let mut best: Vec<&(RgbImage, f64)> = crops[i].crops.iter().collect();
        best.sort_by(|a, b| b.1.total_cmp(&a.1));
        best.truncate(opts.config.keyframes);
        let imgs: Vec<RgbImage> = best.iter().map(|c| c.0.clone()).collect();
        let probs = if imgs.is_empty() {
            Vec::new()
        } else {
            classify_with(
                |c| model.predict(c).map_err(|e| e.to_string()),
                &imgs,
                opts.config.symmetric,
            )
            .map_err(|e| PipelineError::Data(format!("crop classifier: {e}")))?
        };
        ballots.push(Ballots {
            keyframes: probs,
            lidar: inputs[i].lidar,
        });
    }
    let g: Vec<usize> = held_idx.iter().map(|&i| groups[i]).collect();
    let truth: Vec<UavType> = held_idx.iter().map(|&i| inputs[i].uav).collect();
    let prior = truth.first().copied().unwrap_or(UavType::Mavic3);
    let w = learn_lidar_weight(&g, &ballots, &truth, prior);
    let acc = |weight: f64| {
        let d = mmuav_vision::vote::Vote {
            lidar_weight: weight,
            prior,
        }
        .decide(&g, &ballots);
        d.iter().zip(&truth).filter(|(d, t)| d.uav == **t).count() as f64 / truth.len() as f64
    };
    Ok((w, Some(acc(0.0)), Some(acc(w))))
}

/// Trains the type stage; `None` where no sequence has images.
pub fn train_vision(
    inputs: &[VisionInput],
    opts: &VisionTrainOptions,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Option<(VisionModels, VisionTrainReport)>, PipelineError> {
    let inputs: Vec<VisionInput> = inputs
        .iter()
        .filter(|i| !i.seq.frames(Modality::Image).is_empty())
        .cloned()
        .collect();
    if inputs.is_empty() {
        return Ok(None);
    }
    progress("calibrating the cameras");
    let (rig, calibration, views) = calibrate(&inputs, opts)?;
    progress("cutting training crops");
    let crops: Vec<SeqCrops> = inputs
        .par_iter()
        .map(|inp| crops_of(inp, &rig, opts))
        .collect();
    let descs: Vec<Vec<f32>> = crops
        .iter()
        .map(|c| c.descriptor.clone().unwrap_or_default())
        .collect();
    let types: Vec<UavType> = inputs.iter().map(|i| i.uav).collect();
    let with: Vec<Vec<f32>> = descs.iter().filter(|d| !d.is_empty()).cloned().collect();
    let reference = median_descriptor(&with).unwrap_or_default();
    let sim = similarities(&descs, Some(&reference));
    let th = learn_threshold(&sim, &types, None, FUSION_MARGIN);
    let groups = group(&sim, th.threshold);
    let (lidar_weight, heldout_images, heldout_vote) =
        lidar_weight(&inputs, &crops, &groups, opts, progress)?;
    let all = samples(&inputs, &crops, &groups, &|_| true);
    let mut crops_per_type = [0usize; 4];
    for s in &all {
        crops_per_type[usize::from(s.uav.index())] += 1;
    }
    let (classifier, val) = fit_crops(&all, opts, progress)?;
    let (spotter, spotter_report) = fit_spotter(&inputs, &rig, opts, progress)?;
    let config = VisionConfig {
        fusion_threshold: th.threshold,
        fusion_reference: reference,
        lidar_weight,
        calibration: calibration.clone(),
        ..opts.config.clone()
    };
    let report = VisionTrainReport {
        sequences: inputs.len(),
        calibration,
        views,
        crops: all.len(),
        crops_per_type,
        fusion_threshold: th.threshold,
        fusion: th.score,
        lidar_weight,
        heldout_images,
        heldout_vote,
        classifier_val_accuracy: val,
        spotter: spotter_report,
    };
    Ok(Some((
        VisionModels {
            rig,
            crops: Some(classifier),
            onnx: None,
            spotter,
            detector: None,
            config,
        },
        report,
    )))
}
