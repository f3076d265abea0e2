//! `mmuav train`: every learned part from a split with ground truth (`--method seed`: only the
//! seed method's LSTM; `--method judge`: only the track judge, for given models).

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{Context, Result};
use indicatif::ProgressBar;
use mmuav_learn::TrainEvent;
use mmuav_pipeline::seed::train::SeedReport;
use mmuav_pipeline::train::{
    train, train_judge_only, train_seed_lstm, JudgeReport, TrainOptions, TrainProgress, TrainReport,
};

use super::progress::bar;

/// What `mmuav train` trains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TrainMethod {
    /// Every learned part (the seed method's LSTM included).
    All,
    /// Only the seed method's LSTM: the models folder then holds just seed/lstm.safetensors.
    Seed,
    /// Only the track judge, refitted on the split's tracks as the models of `--from` (the
    /// built-in ones by default) make them: the models folder then holds those models with
    /// the new judge.
    Judge,
}

#[derive(clap::Args)]
pub struct Args {
    /// A split (or dataset root, or sequence) with ground_truth/ and class/.
    #[arg(long)]
    pub data: PathBuf,
    /// Where the models go: DIR/full/, DIR/original/, DIR/uav_type.json (and DIR/vision/,
    /// DIR/seed/lstm.safetensors; with `--method seed` only the latter).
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
    /// Skip the report method's models (then `--method report` cannot run with these).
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
    /// What to train: everything, only the seed method's LSTM, or only the track judge.
    #[arg(long, value_enum, default_value_t = TrainMethod::All)]
    pub method: TrainMethod,
    /// With `--method judge`: the models that track the split and that the new judge joins
    /// (a models folder; default: the built-in ones).
    #[arg(long, value_name = "DIR")]
    pub from: Option<PathBuf>,
    /// Epochs of the seed method's LSTM (the public recipe's 20; the best validation epoch is
    /// kept); 0 trains none.
    #[arg(long, default_value_t = 20)]
    pub seed_epochs: usize,
    /// Train no track judge (the picker's rules then choose the UAV's track); the judge costs
    /// two more classifier fits, on halves of the split.
    #[arg(long)]
    pub no_judge: bool,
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
        seed_epochs: a.seed_epochs,
        judge: !a.no_judge,
        ..TrainOptions::default()
    };
    if a.from.is_some() && a.method != TrainMethod::Judge {
        anyhow::bail!(
            "--from names the models of --method judge; other methods train from scratch"
        );
    }
    match a.method {
        TrainMethod::All => {
            train_into(&a.data, &a.models, &opts)?;
        }
        TrainMethod::Seed => {
            train_seed_into(&a.data, &a.models, &opts)?;
        }
        TrainMethod::Judge => {
            train_judge_into(&a.data, a.from.as_deref(), &a.models, &opts)?;
        }
    }
    Ok(())
}

/// What a models folder holds at its top level (`PipelineModels::save`).
pub const MODELS: super::output::Folder = super::output::Folder {
    what: "models folder",
    owns: &[
        "full",
        "original",
        "vision",
        "seed",
        mmuav_pipeline::models::TYPE_MODEL,
    ],
};

/// The bars of a training run: one over the sequences labelled, one per model trained.
struct Bars {
    collect: ProgressBar,
    model: Mutex<Option<ProgressBar>>,
}

impl Bars {
    fn new(collections: usize) -> Self {
        Self {
            collect: bar(collections, "label"),
            model: Mutex::new(None),
        }
    }

    fn on(&self, p: TrainProgress) {
        match p {
            TrainProgress::Collected { set, sequence } => {
                self.collect.set_message(format!("{set} {sequence}"));
                self.collect.inc(1);
            }
            TrainProgress::Model { set, model, event } => {
                let Ok(mut guard) = self.model.lock() else {
                    return;
                };
                match event {
                    TrainEvent::Start {
                        epochs,
                        n_train,
                        n_val,
                        ..
                    } => {
                        self.collect.finish_and_clear();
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
                self.collect.finish_and_clear();
                let Ok(mut guard) = self.model.lock() else {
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
        }
    }

    fn finish(&self) {
        self.collect.finish_and_clear();
        if let Ok(mut g) = self.model.lock() {
            if let Some(b) = g.take() {
                b.finish_and_clear();
            }
        }
    }
}

/// The training sequences of `data` (its `train` split).
fn sequences(data: &Path) -> Result<Vec<mmuav_io::Sequence>> {
    let ds = mmuav_io::Dataset::open(data)?;
    Ok(ds.split("train").cloned().collect())
}

/// Trains on `data` and replaces the models folder `models` whole with what it learned.
pub fn train_into(data: &Path, models: &Path, opts: &TrainOptions) -> Result<TrainReport> {
    super::output::prepare(models, &MODELS)?;
    let seqs = sequences(data)?;
    let passes = 1
        + usize::from(opts.original)
        + usize::from(opts.seed_epochs > 0)
        + usize::from(opts.judge);
    let bars = Bars::new(seqs.len() * passes);
    let (trained, report) = train(&seqs, opts, &|p| bars.on(p))
        .with_context(|| format!("training on {}", data.display()))?;
    bars.finish();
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
    match (&report.judge, &report.judge_skipped) {
        (Some(j), _) => print_judge(j, "from classifiers fitted on the other half"),
        (None, Some(why)) => {
            eprintln!("   judge: not trained ({why}); the picker's rules choose the track")
        }
        (None, None) => {
            eprintln!("   judge: not trained (--no-judge); the picker's rules choose the track")
        }
    }
    match &report.seed {
        Some(s) => print_seed(s),
        None => match &report.seed_skipped {
            Some(why) => {
                eprintln!("    seed: not trained ({why}); the seed method uses the built-in LSTM")
            }
            None => eprintln!("    seed: not trained (--seed-epochs 0)"),
        },
    }
    eprintln!("models written to {}", models.display());
    Ok(report)
}

/// Trains only the seed method's LSTM on `data` and replaces the models folder `models` whole
/// with it (just `seed/lstm.safetensors`).
pub fn train_seed_into(data: &Path, models: &Path, opts: &TrainOptions) -> Result<SeedReport> {
    if opts.seed_epochs == 0 {
        anyhow::bail!("--method seed with --seed-epochs 0 trains nothing");
    }
    super::output::prepare(models, &MODELS)?;
    let seqs = sequences(data)?;
    let bars = Bars::new(seqs.len());
    let trained = train_seed_lstm(&seqs, opts, &|p| bars.on(p))
        .with_context(|| format!("training the seed LSTM on {}", data.display()))?;
    bars.finish();
    let Some((model, report)) = trained else {
        anyhow::bail!("the seed LSTM was not trained");
    };
    super::output::whole_folder(models, |tmp| {
        let path = tmp.join(mmuav_pipeline::models::SEED_WEIGHTS);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("creating {}", parent.display()))?;
        }
        model
            .save(&path)
            .with_context(|| format!("saving the seed LSTM into {}", models.display()))
    })?;
    print_seed(&report);
    eprintln!("models written to {}", models.display());
    Ok(report)
}

/// Refits only the track judge on `data`, with the models of `from` (the built-in ones
/// without it) tracking the sequences, and replaces the models folder `models` whole with
/// those models and the new judge. `from` may be `models` itself: it is read before anything
/// is written.
pub fn train_judge_into(
    data: &Path,
    from: Option<&Path>,
    models: &Path,
    opts: &TrainOptions,
) -> Result<JudgeReport> {
    let mut base = super::run::load_models(from)?;
    super::output::prepare(models, &MODELS)?;
    let seqs = sequences(data)?;
    let bars = Bars::new(seqs.len());
    let (judge, report) = train_judge_only(&seqs, &base, opts, &|p| bars.on(p))
        .with_context(|| format!("training the track judge on {}", data.display()))?;
    bars.finish();
    base.full.judge = Some(judge);
    super::output::whole_folder(models, |tmp| {
        base.save(tmp)
            .with_context(|| format!("saving models into {}", models.display()))
    })?;
    print_judge(&report, "from the models as they are");
    eprintln!("models written to {}", models.display());
    Ok(report)
}

fn print_judge(j: &JudgeReport, whose: &str) {
    eprintln!(
        "   judge: {} tracks ({} the UAV's, {} of the last-resort pass) {whose}; in {} sequences with a UAV track it picks one in {} (the rules: {}); training accuracy {:.3}",
        j.tracks, j.uav_tracks, j.last_resort_tracks, j.sequences_with_uav, j.sequences_picked_right, j.sequences_rules_right, j.train_accuracy
    );
}

fn print_seed(s: &SeedReport) {
    let f = &s.fit;
    let opt = |x: Option<f32>| x.map_or("-".to_string(), |v| format!("{v:.4}"));
    eprintln!(
        "    seed: {} windows of {}+{} sequences, {} clusters ({} UAV); best epoch {}, val loss {}, val accuracy {} ({} train / {} val samples)",
        s.windows, s.train_sequences, s.val_sequences, s.samples, s.positives, f.best_epoch,
        opt(f.val_loss), opt(f.val_accuracy), f.n_train, f.n_val
    );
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
