//! `mmuav train`: every learned part from a split with ground truth.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{Context, Result};
use indicatif::ProgressBar;
use mmuav_learn::TrainEvent;
use mmuav_pipeline::train::{train, TrainOptions, TrainProgress, TrainReport};

use super::progress::bar;

#[derive(clap::Args)]
pub struct Args {
    /// A split (or dataset root, or sequence) with ground_truth/ and class/.
    #[arg(long)]
    pub data: PathBuf,
    /// Where the models go: DIR/full/, DIR/original/, DIR/uav_type.json (and DIR/vision/).
    /// The folder is replaced whole when training ends (built beside it in
    /// .DIR.mmuav-tmp-PID-N, then swapped in: a stopped run leaves the previous models as
    /// they were, and no model of an earlier training stays behind); a folder holding
    /// anything else is refused before training starts.
    #[arg(long)]
    pub models: PathBuf,
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Distance within which a cluster counts as the UAV, metres.
    #[arg(long, default_value_t = 1.5)]
    pub label_distance: f64,
    #[arg(long, default_value_t = 25)]
    pub epochs: usize,
    /// Skip the original method's models (then `--method original` cannot run with these).
    #[arg(long)]
    pub no_original: bool,
    /// Do not train the type stage from Image/ (the type then comes from the lidar cue).
    #[arg(long)]
    pub no_images: bool,
    /// A camera calibration file (JSON, see `mmuav simulate --camera`) to use as it is;
    /// without it the calibration is estimated from the split's images and ground truth.
    #[arg(long, value_name = "FILE")]
    pub camera: Option<PathBuf>,
    /// Epochs of the crop classifier. All of them run, on every recording: held-out
    /// recordings' loss rises long before their accuracy stops rising, so it does not stop
    /// early.
    #[arg(long, default_value_t = 40)]
    pub image_epochs: usize,
    /// Epochs of the spotter, the image detector for sequences no track frames (at most: it
    /// stops early on held-out views); 0 trains none.
    #[arg(long, default_value_t = 30)]
    pub spotter_epochs: usize,
}

pub fn run(a: Args) -> Result<()> {
    let opts = TrainOptions {
        seed: a.seed,
        label_distance_m: a.label_distance,
        classifier_epochs: a.epochs,
        centre_epochs: a.epochs,
        original: !a.no_original,
        images: !a.no_images,
        camera: a.camera,
        image_epochs: a.image_epochs,
        spotter_epochs: a.spotter_epochs,
        ..TrainOptions::default()
    };
    train_into(&a.data, &a.models, &opts)?;
    Ok(())
}

/// What a models folder holds at its top level (`PipelineModels::save`).
pub const MODELS: super::output::Folder = super::output::Folder {
    what: "models folder",
    owns: &[
        "full",
        "original",
        "vision",
        mmuav_pipeline::models::TYPE_MODEL,
    ],
};

/// Trains on `data` and replaces the models folder `models` whole with what it learned.
pub fn train_into(data: &Path, models: &Path, opts: &TrainOptions) -> Result<TrainReport> {
    super::output::prepare(models, &MODELS)?;
    let ds = mmuav_io::Dataset::open(data)?;
    let seqs: Vec<_> = ds.split("train").cloned().collect();
    let n = seqs.len();
    let collect_bar = bar(n * if opts.original { 2 } else { 1 }, "label");
    let model_bar: Mutex<Option<ProgressBar>> = Mutex::new(None);
    let progress = |p: TrainProgress| match p {
        TrainProgress::Collected { set, sequence } => {
            collect_bar.set_message(format!("{set} {sequence}"));
            collect_bar.inc(1);
        }
        TrainProgress::Model { set, model, event } => {
            let Ok(mut guard) = model_bar.lock() else {
                return;
            };
            match event {
                TrainEvent::Start {
                    epochs,
                    n_train,
                    n_val,
                    ..
                } => {
                    collect_bar.finish_and_clear();
                    if let Some(b) = guard.take() {
                        b.finish_and_clear();
                    }
                    let b = bar(epochs, model);
                    b.set_message(format!("{set}: {n_train} train / {n_val} val samples"));
                    *guard = Some(b);
                }
                TrainEvent::Epoch(r) => {
                    if let Some(b) = guard.as_ref() {
                        let m = r
                            .val_metrics
                            .map(|m| format!(" P {:.3} R {:.3}", m.precision, m.recall))
                            .unwrap_or_default();
                        let rmse = r
                            .val_rmse
                            .map(|v| format!(" rmse {v:.3} m"))
                            .unwrap_or_default();
                        b.set_message(format!(
                            "{set}: loss {:.4} val {:.4}{m}{rmse}",
                            r.train_loss,
                            r.val_loss.unwrap_or(f32::NAN)
                        ));
                        b.inc(1);
                    }
                }
                TrainEvent::EarlyStop { .. } => {
                    if let Some(b) = guard.take() {
                        b.finish_and_clear();
                    }
                }
                TrainEvent::Batch { .. } => {}
            }
        }
        TrainProgress::Vision(m) => {
            collect_bar.finish_and_clear();
            let Ok(mut guard) = model_bar.lock() else {
                return;
            };
            if guard.is_none() {
                *guard = Some(ProgressBar::new_spinner());
            }
            if let Some(b) = guard.as_ref() {
                b.set_message(format!("type stage: {m}"));
                b.tick();
            }
        }
    };
    let (trained, report) =
        train(&seqs, opts, &progress).with_context(|| format!("training on {}", data.display()))?;
    if let Ok(mut g) = model_bar.lock() {
        if let Some(b) = g.take() {
            b.finish_and_clear();
        }
    }
    super::output::whole_folder(models, |tmp| {
        trained
            .save(tmp)
            .with_context(|| format!("saving models into {}", models.display()))
    })?;
    let line = |name: &str, r: &mmuav_pipeline::train::SetReport| {
        eprintln!(
            "{name:>8}: {} sequences, {} candidates, {} UAV / {} of {} clutter used; centre RMSE {:.3} m (centroid {:.3} m, after bias {:.3} m)",
            r.sequences, r.candidates, r.positives, r.negatives_used, r.negatives_total, r.centre_rmse_m, r.centroid_rmse_m, r.corrected_rmse_m
        )
    };
    line("full", &report.full);
    if let Some(o) = &report.original {
        line("original", o);
    }
    match &report.vision {
        Some(v) => print_vision(v),
        None => eprintln!("    type: no Image/ frames (or --no-images): the lidar cue decides"),
    }
    eprintln!("models written to {}", models.display());
    Ok(report)
}

fn print_vision(v: &mmuav_pipeline::vision::VisionTrainReport) {
    eprintln!(
        "    type: {} sequences with images; cameras {}",
        v.sequences, v.calibration
    );
    for f in &v.views {
        eprintln!(
            "          {}: {} of {} correspondences inliers, reprojection median {:.2} px, p90 {:.2} px",
            f.view, f.inliers, f.correspondences, f.median_px, f.p90_px
        );
    }
    let pct = |x: Option<f64>| x.map_or("-".to_string(), |a| format!("{:.3}", a));
    eprintln!(
        "          {} crops (per type {:?}); fusion threshold {:.3}: {} groups, type purity {:.3}",
        v.crops, v.crops_per_type, v.fusion_threshold, v.fusion.groups, v.fusion.purity,
    );
    eprintln!(
        "          lidar weight {:.2}; held-out accuracy images {} vote {}; classifier val accuracy {}",
        v.lidar_weight,
        pct(v.heldout_images),
        pct(v.heldout_vote),
        pct(v.classifier_val_accuracy)
    );
    match &v.spotter {
        Some(s) => eprintln!(
            "          spotter: {} views ({} with the UAV); held-out recall {}, precision {}",
            s.views,
            s.views_with_uav,
            pct(s.val_recall),
            pct(s.val_precision)
        ),
        None => eprintln!("          spotter: none (no training view shows the UAV near enough)"),
    }
}
