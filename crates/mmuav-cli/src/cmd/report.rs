//! `mmuav report`: an HTML report of a run: per sequence the estimate against the truth (top
//! view, altitude), the error over time, the detections by sensor, and the scores.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use mmuav_core::Detection;
use mmuav_eval::{evaluate, EvalConfig};
use mmuav_io::csv::{read_results, ResultRow};
use mmuav_report::{
    write_report, AblationRow, KeyframeCrop, ReportInput, Scores, SensorDetection, SequenceReport,
    SequenceScores, TimedPoint, TypeVote,
};

#[derive(clap::Args)]
pub struct Args {
    /// The split the prediction was made on (used for its ground truth where it has any).
    #[arg(long)]
    pub data: PathBuf,
    #[arg(long)]
    pub pred: PathBuf,
    /// A truth CSV; default: the split's own ground_truth/ if it has one.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// The trace JSON `mmuav run --trace` wrote (detections by sensor).
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// Ablation rows JSON `mmuav ablation --json` wrote.
    #[arg(long)]
    pub ablation: Option<PathBuf>,
    /// Output folder: DIR/index.html and DIR/plots/. It is replaced whole (built beside it
    /// in .DIR.mmuav-tmp-PID-N, then swapped in: a stopped run leaves the previous report as
    /// it was); a folder holding anything else is refused.
    #[arg(long)]
    pub out: PathBuf,
}

/// What a report's folder holds at its top level.
pub const REPORT: super::output::Folder = super::output::Folder {
    what: "report folder",
    owns: &["index.html", mmuav_report::PLOTS_DIR],
};

#[derive(serde::Deserialize)]
struct TraceSeq {
    name: String,
    detections: Vec<Detection>,
    used: Vec<bool>,
    #[serde(default)]
    type_stage: Option<mmuav_pipeline::vision::TypeOutcome>,
}

/// The keyframe crops of a sequence's type vote, read back from its `Image/` frames (a frame
/// that no longer reads shows as such; the report still writes).
fn type_vote(
    seq: Option<&mmuav_io::Sequence>,
    o: &mmuav_pipeline::vision::TypeOutcome,
) -> TypeVote {
    let frames = seq
        .map(|s| s.frames(mmuav_core::Modality::Image))
        .unwrap_or(&[]);
    let crop = |k: &mmuav_pipeline::vision::KeyframeVote| -> Option<String> {
        let f = frames.iter().find(|f| f.t == k.t)?;
        let img =
            mmuav_io::image::read_frame(&f.path, &mmuav_io::image::ReadOptions::default()).ok()?;
        let r = k.roi;
        let fits = u64::from(r.x) + u64::from(r.w) <= u64::from(img.width())
            && u64::from(r.y) + u64::from(r.h) <= u64::from(img.height())
            && r.w > 0
            && r.h > 0;
        if !fits {
            return None;
        }
        let c = image::imageops::crop_imm(&img, r.x, r.y, r.w, r.h).to_image();
        let c = image::imageops::resize(&c, 64, 64, image::imageops::FilterType::Triangle);
        let mut png = Vec::new();
        c.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .ok()?;
        Some(format!("data:image/png;base64,{}", base64::encode(&png)))
    };
    TypeVote {
        keyframes: o
            .evidence
            .keyframes
            .iter()
            .map(|k| KeyframeCrop {
                t_us: k.t.micros(),
                image: crop(k).unwrap_or_default(),
                probs: k.probs,
            })
            .collect(),
        scores: o.decision.scores,
        decided_by: format!("{:?}", o.decision.evidence).to_lowercase(),
        group: o.members.clone(),
    }
}

fn points(rows: &[&ResultRow]) -> Vec<TimedPoint> {
    rows.iter()
        .filter_map(|r| {
            r.position.map(|p| TimedPoint {
                t_us: r.t.micros(),
                x: p.x,
                y: p.y,
                z: p.z,
            })
        })
        .collect()
}

fn group(rows: &[ResultRow]) -> BTreeMap<&str, Vec<&ResultRow>> {
    let mut m: BTreeMap<&str, Vec<&ResultRow>> = BTreeMap::new();
    for r in rows {
        m.entry(r.sequence.as_str()).or_default().push(r);
    }
    m
}

pub fn run(a: Args) -> Result<()> {
    let ablation: Vec<AblationRow> = match &a.ablation {
        Some(p) => {
            let rows: Vec<mmuav_pipeline::ablation::Row> = serde_json::from_str(
                &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
            )
            .with_context(|| format!("{}: not ablation rows", p.display()))?;
            rows.into_iter().map(super::ablation::report_row).collect()
        }
        None => Vec::new(),
    };
    let summary = report(
        &a.data,
        &a.pred,
        a.truth.as_deref(),
        a.trace.as_deref(),
        ablation,
        Vec::new(),
        &a.out,
    )?;
    println!("{}", summary.display());
    Ok(())
}

/// Writes the report, replacing the folder `out` whole; returns the path of its index.html.
pub fn report(
    data: &Path,
    pred: &Path,
    truth: Option<&Path>,
    trace: Option<&Path>,
    ablation: Vec<AblationRow>,
    notes: Vec<String>,
    out: &Path,
) -> Result<PathBuf> {
    super::output::prepare(out, &REPORT)?;
    let pred_rows = read_results(pred)?;
    let truth_rows: Vec<ResultRow> = match truth {
        Some(t) => {
            let truth = mmuav_io::csv::read_truth(t)?;
            if let Some(note) = truth.position_note(t) {
                eprintln!("{note}");
            }
            truth.rows
        }
        None => {
            let ds = mmuav_io::Dataset::open(data)?;
            let mut rows = Vec::new();
            for s in &ds.sequences {
                let class = s.class()?;
                rows.extend(s.ground_truth()?.into_iter().map(|g| ResultRow {
                    sequence: s.name.clone(),
                    t: g.t,
                    position: Some(g.value),
                    class,
                }));
            }
            rows
        }
    };
    let traces: BTreeMap<String, TraceSeq> = match trace {
        Some(p) => {
            let v: Vec<TraceSeq> = serde_json::from_str(
                &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
            )
            .with_context(|| format!("{}: not a trace of `mmuav run`", p.display()))?;
            v.into_iter().map(|t| (t.name.clone(), t)).collect()
        }
        None => BTreeMap::new(),
    };
    let scores = if truth_rows.iter().any(|r| r.position.is_some()) {
        let e = evaluate(&pred_rows, &truth_rows, EvalConfig::default())?;
        Some(Scores {
            mse: e.mse,
            rmse: e.rmse,
            accuracy: e.accuracy,
            rows: e.rows,
            missing: e.missing.len(),
            per_sequence: e
                .per_sequence
                .iter()
                .map(|q| SequenceScores {
                    sequence: q.sequence.clone(),
                    rows: q.rows,
                    missing: q.missing,
                    mse: q.mse,
                    rmse: q.rmse,
                    max_error: q.max_error,
                    accuracy: q.accuracy,
                })
                .collect(),
        })
    } else {
        None
    };
    let dataset = mmuav_io::Dataset::open(data).ok();
    let seq_of = |name: &str| {
        dataset
            .as_ref()
            .and_then(|d| d.sequences.iter().find(|s| s.name == name))
    };
    let pg = group(&pred_rows);
    let tg = group(&truth_rows);
    let mut sequences = Vec::new();
    for (name, rows) in &pg {
        let truth = tg.get(name).map(|v| points(v)).unwrap_or_default();
        let detections = traces
            .get(*name)
            .map(|t| {
                t.detections
                    .iter()
                    .zip(&t.used)
                    .map(|(d, u)| SensorDetection::from_detection(d, *u))
                    .collect()
            })
            .unwrap_or_default();
        sequences.push(SequenceReport {
            name: name.to_string(),
            estimate: points(rows),
            truth,
            detections,
            class_pred: rows
                .first()
                .and_then(|r| r.class)
                .map(|c| c.name().to_string()),
            class_truth: tg
                .get(name)
                .and_then(|v| v.first())
                .and_then(|r| r.class)
                .map(|c| c.name().to_string()),
            type_vote: traces
                .get(*name)
                .and_then(|t| t.type_stage.as_ref())
                .map(|o| type_vote(seq_of(name), o)),
        });
    }
    let input = ReportInput {
        title: format!("mmuav results: {}", data.display()),
        sequences,
        scores,
        ablation,
        notes,
    };
    super::output::whole_folder(out, |tmp| {
        write_report(&input, tmp)
            .with_context(|| format!("writing the report into {}", out.display()))
    })?;
    Ok(out.join("index.html"))
}
