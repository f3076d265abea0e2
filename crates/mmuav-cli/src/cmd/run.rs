//! `mmuav run`: the submission CSV of a split.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use mmuav_core::Timestamp;
use mmuav_io::csv::{read_results, write_results};
use mmuav_pipeline::run::{run_dataset, run_folders_answers, submission_rows, SequenceResult};
use mmuav_pipeline::{Method, PipelineConfig, PipelineModels};

use super::progress::bar;

#[derive(clap::Args)]
pub struct Args {
    /// A split, dataset root or sequence folder.
    #[arg(long)]
    pub data: PathBuf,
    /// The submission CSV to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Query times (test_timestamps.csv); else each sequence's ground_truth/ stems, else its
    /// lidar_360/ stems.
    #[arg(long)]
    pub timestamps: Option<PathBuf>,
    /// A models folder from `mmuav train`; default: the repository's default models, built in.
    #[arg(long)]
    pub models: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "full")]
    pub method: MethodArg,
    /// The seed method's LSTM weights: a PyTorch state_dict (`.pth`, legacy or zip, as the
    /// public code's shipped lstm_model.pth) or a `.safetensors` file of the same tensors.
    #[arg(long, value_name = "FILE")]
    pub weights: Option<PathBuf>,
    /// Also write the detections, their use and the tracked trajectory as JSON (for `mmuav report`).
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// A camera calibration file (mmuav-camera's JSON) to use instead of the models' own;
    /// with models that have no camera part, the type stage then runs with its default
    /// settings (and needs a crop classifier: --type-onnx).
    #[arg(long, value_name = "FILE")]
    pub camera: Option<PathBuf>,
    /// A user's ONNX crop classifier (input [1, 3, S, S] RGB in [0, 1], first output [1, 4]
    /// scores in the type order 0 = Mavic 3, 1 = M30, 2 = M300, 3 = Phantom 4), used instead
    /// of the built-in one.
    #[arg(long, value_name = "FILE")]
    pub type_onnx: Option<PathBuf>,
    /// The side S of the ONNX classifier's input.
    #[arg(long, default_value_t = 32, value_name = "S")]
    pub type_onnx_size: usize,
    /// The ONNX classifier's first output is already probabilities (else: logits).
    #[arg(long)]
    pub type_onnx_probabilities: bool,
    /// A user's YOLO-style ONNX detector (input [1, 3, S, S] RGB in [0, 1], output
    /// [1, 4 + classes, boxes] or [1, boxes, 4 + classes]: centre, size, class scores), which
    /// proposes the keyframe boxes of sequences no track frames, instead of the built-in
    /// spotter. Needs camera models or --camera.
    #[arg(long, value_name = "FILE")]
    pub detect_onnx: Option<PathBuf>,
    /// The class the ONNX detector's boxes are kept for (COCO "airplane", 4, as the report).
    #[arg(long, default_value_t = mmuav_vision::onnx::COCO_AIRPLANE, value_name = "N")]
    pub detect_onnx_class: usize,
    /// The side S of the ONNX detector's input.
    #[arg(long, default_value_t = 640, value_name = "S")]
    pub detect_onnx_size: usize,
}

/// The methods of `--method`: each is the baseline of the next.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// The public code of the challenge winner, step by step (Avia thinning, Mid-360 windows
    /// and a plain LSTM, one fusion DBSCAN, Stone Soup's tracker, linear interpolation). Its
    /// LSTM: --weights, else the models folder's seed/lstm.safetensors, else the built-in one
    /// (the public code's shipped weights).
    Seed,
    /// The winner's report where it says more than the code: attention-LSTM, PointNet centre,
    /// polynomial bias, AR(3) and a smoothing spline over both lidars' window clusters.
    /// `original` is an alias (its name before the public code was reproduced).
    #[value(alias = "original")]
    Report,
    /// This project's method.
    Full,
    /// The full method with the paper's AR(3) + smoothing-spline finish instead of the RTS
    /// smoother.
    FullSpline,
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Seed => Method::Seed,
            MethodArg::Report => Method::Report,
            MethodArg::Full => Method::Full,
            MethodArg::FullSpline => Method::FullSpline,
        }
    }
}

/// `models` with the seed method's LSTM read from `weights` (a PyTorch `.pth` state_dict or
/// a `.safetensors` file of the same tensors), where given.
pub fn with_seed_weights(
    mut models: PipelineModels,
    weights: Option<&Path>,
) -> Result<PipelineModels> {
    if let Some(w) = weights {
        models.seed = Some(
            mmuav_learn::SeedLstm::load(w)
                .with_context(|| format!("loading the seed LSTM weights {}", w.display()))?,
        );
    }
    Ok(models)
}

/// Refuses a method the models cannot run, before any work.
pub fn check_models(cfg: &PipelineConfig, models: &PipelineModels) -> Result<()> {
    if cfg.stages.seed {
        if models.seed.is_none() {
            bail!(
                "--method seed needs the public code's LSTM weights: --weights FILE (its lstm_model.pth, \
                 or a .safetensors of the same tensors), or --models DIR with seed/lstm.safetensors \
                 (from `mmuav train`)"
            );
        }
    } else if cfg.uses_original_models() && models.original.classifier.is_none() {
        bail!("these models have no report-method set (trained with --no-original?)");
    }
    Ok(())
}

pub fn load_models(dir: Option<&Path>) -> Result<PipelineModels> {
    match dir {
        Some(d) => {
            PipelineModels::load(d).with_context(|| format!("loading models from {}", d.display()))
        }
        None => PipelineModels::embedded().context("loading the built-in default models"),
    }
}

pub fn queries(path: Option<&Path>) -> Result<Option<BTreeMap<String, Vec<Timestamp>>>> {
    Ok(match path {
        Some(p) => Some(mmuav_pipeline::query::by_sequence(&read_results(p)?)),
        None => None,
    })
}

/// Runs a split with a progress bar.
pub fn run_split(
    data: &Path,
    q: Option<&BTreeMap<String, Vec<Timestamp>>>,
    cfg: &PipelineConfig,
    models: &PipelineModels,
) -> Result<Vec<SequenceResult>> {
    run_split_as(data, q, cfg, models, true)
}

/// [`run_split`]; without `detail` the results hold the answers alone (memory that does not
/// grow with the detections of every sequence; see `run_dataset_answers`).
pub fn run_split_as(
    data: &Path,
    q: Option<&BTreeMap<String, Vec<Timestamp>>>,
    cfg: &PipelineConfig,
    models: &PipelineModels,
    detail: bool,
) -> Result<Vec<SequenceResult>> {
    let on_done = |b: &indicatif::ProgressBar, name: &str| {
        b.set_message(name.to_string());
        b.inc(1);
    };
    let (b, res) = if detail {
        let ds = mmuav_io::Dataset::open(data)?;
        let b = bar(ds.sequences.len(), "run");
        let res = run_dataset(&ds.sequences, q, cfg, models, &|n| on_done(&b, n))?;
        (b, res)
    } else {
        let (_, folders) = mmuav_io::Dataset::folders(data)?;
        let b = bar(folders.len(), "run");
        let res = run_folders_answers(&folders, q, cfg, models, &|n| on_done(&b, n))?;
        (b, res)
    };
    b.finish_and_clear();
    Ok(res)
}

/// The models' type stage with the user's calibration, ONNX classifier and ONNX detector,
/// where given.
pub fn with_camera_overrides(
    mut models: PipelineModels,
    camera: Option<&Path>,
    onnx: Option<(&Path, usize, bool)>,
    detector: Option<(&Path, mmuav_vision::onnx::OnnxConfig)>,
) -> Result<PipelineModels> {
    use mmuav_pipeline::vision::{VisionConfig, VisionModels};
    if camera.is_none() && onnx.is_none() && detector.is_none() {
        return Ok(models);
    }
    let rig = match camera {
        Some(p) => Some(mmuav_camera::Rig::load(p)?),
        None => None,
    };
    let mut vm = match (models.vision.take(), rig) {
        (Some(mut v), Some(r)) => {
            v.rig = r;
            v.config.calibration = "given to run (--camera)".into();
            v
        }
        (Some(v), None) => v,
        (None, Some(r)) => VisionModels {
            rig: r,
            crops: None,
            onnx: None,
            spotter: None,
            detector: None,
            config: VisionConfig {
                calibration: "given to run (--camera)".into(),
                ..VisionConfig::default()
            },
        },
        (None, None) => bail!(
            "--type-onnx and --detect-onnx need a camera calibration: models trained on images, or --camera FILE"
        ),
    };
    if let Some((path, size, probabilities)) = onnx {
        vm.onnx = Some(
            mmuav_vision::onnx::OnnxClassifier::load(path, size, probabilities)
                .with_context(|| format!("loading {}", path.display()))?,
        );
    }
    if let Some((path, config)) = detector {
        vm.detector = Some(
            mmuav_vision::onnx::OnnxDetector::load(path, config)
                .with_context(|| format!("loading {}", path.display()))?,
        );
    }
    models.vision = Some(vm);
    Ok(models)
}

pub fn run(a: Args) -> Result<()> {
    let models = with_camera_overrides(
        load_models(a.models.as_deref())?,
        a.camera.as_deref(),
        a.type_onnx
            .as_deref()
            .map(|p| (p, a.type_onnx_size, a.type_onnx_probabilities)),
        a.detect_onnx.as_deref().map(|p| {
            let config = mmuav_vision::onnx::OnnxConfig {
                input: (a.detect_onnx_size, a.detect_onnx_size),
                class: a.detect_onnx_class,
                ..Default::default()
            };
            (p, config)
        }),
    )?;
    let models = with_seed_weights(models, a.weights.as_deref())?;
    let cfg = PipelineConfig::method(a.method.into());
    check_models(&cfg, &models)?;
    super::output::sweep_beside(&a.out)?;
    if let Some(t) = &a.trace {
        super::output::sweep_beside(t)?;
    }
    let q = queries(a.timestamps.as_deref())?;
    // The detections are kept only where the trace shows them.
    let results = run_split_as(&a.data, q.as_ref(), &cfg, &models, a.trace.is_some())?;
    write_outputs(&results, &a.out, a.trace.as_deref())?;
    Ok(())
}

pub fn write_outputs(results: &[SequenceResult], out: &Path, trace: Option<&Path>) -> Result<()> {
    let rows = submission_rows(results);
    write_results(out, &rows).with_context(|| format!("writing {}", out.display()))?;
    let fallbacks: Vec<String> = results
        .iter()
        .filter_map(|r| r.fallback.as_ref().map(|f| format!("{}: {f}", r.name)))
        .collect();
    eprintln!(
        "wrote {} rows of {} sequences to {}",
        rows.len(),
        results.len(),
        out.display()
    );
    for f in &fallbacks {
        eprintln!("  fallback in {f}");
    }
    for r in results {
        if let Some(c) = &r.candidate_cap {
            eprintln!("  candidate cap in {}: {c}", r.name);
        }
    }
    eprintln!("{}", type_summary(results));
    if let Some(t) = trace {
        let text = serde_json::to_string(results)?;
        mmuav_io::atomic::write_bytes(t, text.as_bytes())?;
        eprintln!("wrote the trace to {}", t.display());
    }
    Ok(())
}

/// One line on where the types came from.
pub fn type_summary(results: &[SequenceResult]) -> String {
    let staged: Vec<_> = results
        .iter()
        .filter_map(|r| r.type_stage.as_ref())
        .collect();
    if staged.is_empty() {
        return "type: from the lidar cue (no camera models, or no Image/)".into();
    }
    let with_images = staged.iter().filter(|o| o.evidence.frames > 0).count();
    let keyframes: usize = staged.iter().map(|o| o.evidence.keyframes.len()).sum();
    let spotted = staged
        .iter()
        .flat_map(|o| &o.evidence.keyframes)
        .filter(|k| k.source == mmuav_vision::keyframes::Source::Spotter)
        .count();
    let skipped: usize = staged.iter().map(|o| o.evidence.skipped.len()).sum();
    let mut groups: Vec<usize> = staged.iter().map(|o| o.group).collect();
    groups.sort_unstable();
    groups.dedup();
    let mut by: std::collections::BTreeMap<String, usize> = Default::default();
    for o in &staged {
        *by.entry(format!("{:?}", o.decision.evidence)).or_default() += 1;
    }
    let by: Vec<String> = by.iter().map(|(k, n)| format!("{n} by {k}")).collect();
    format!(
        "type: {with_images} of {} sequences with images, {keyframes} keyframes ({spotted} framed by the spotter, which vote only in groups no track framed), {} fused groups; decided {}{}",
        staged.len(),
        groups.len(),
        by.join(", "),
        if skipped > 0 { format!("; {skipped} frames skipped (see the trace)") } else { String::new() }
    )
}
