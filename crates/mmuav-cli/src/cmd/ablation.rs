//! `mmuav ablation`: on a simulated split with truth, the pose MSE of the original method and
//! of each improvement added in turn, with detection precision/recall and timings.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use mmuav_eval::{evaluate, EvalConfig};
use mmuav_io::csv::{read_results, ResultRow};
use mmuav_pipeline::config::Stages;
use mmuav_pipeline::label::Truth;
use mmuav_pipeline::metrics::{detection_counts, DetectionCounts};
use mmuav_pipeline::run::submission_rows;
use mmuav_pipeline::PipelineConfig;
use serde::Serialize;

use super::run::{load_models, run_split};

#[derive(clap::Args)]
pub struct Args {
    /// A simulated dataset root (with `<split>/` and `<split>_truth.csv`).
    #[arg(long)]
    pub data: PathBuf,
    #[arg(long, default_value = "test")]
    pub split: String,
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Also write the rows as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct Row {
    pub name: String,
    pub mse: f64,
    pub rmse: f64,
    pub accuracy: f64,
    pub precision: f64,
    pub recall: f64,
    pub ms_per_seq: f64,
}

impl From<Row> for mmuav_report::AblationRow {
    fn from(r: Row) -> Self {
        Self {
            name: r.name,
            mse: r.mse,
            rmse: r.rmse,
            precision: Some(r.precision),
            recall: Some(r.recall),
            ms_per_seq: Some(r.ms_per_seq),
        }
    }
}

pub fn run(a: Args) -> Result<()> {
    let rows = ablation(&a.data, &a.split, a.models.as_deref())?;
    print!("{}", table(&rows));
    if let Some(p) = &a.json {
        mmuav_io::atomic::write_bytes(p, serde_json::to_string_pretty(&rows)?.as_bytes())?;
    }
    Ok(())
}

/// Truth per sequence from a truth CSV.
pub fn truth_by_sequence(rows: &[ResultRow]) -> std::collections::BTreeMap<String, Truth> {
    let mut m: std::collections::BTreeMap<String, Vec<mmuav_core::Stamped<mmuav_core::Point>>> =
        Default::default();
    for r in rows {
        if let Some(p) = r.position {
            m.entry(r.sequence.clone())
                .or_default()
                .push(mmuav_core::Stamped::new(r.t, p));
        }
    }
    m.into_iter()
        .map(|(k, v)| (k, Truth::new(v, 500_000)))
        .collect()
}

pub fn ablation(root: &Path, split: &str, models: Option<&Path>) -> Result<Vec<Row>> {
    let models = load_models(models)?;
    let truth_path = root.join(format!("{split}_truth.csv"));
    let truth = read_results(&truth_path)
        .with_context(|| format!("the ablation needs {}", truth_path.display()))?;
    let truths = truth_by_sequence(&truth);
    let q = mmuav_pipeline::query::by_sequence(&truth);
    let data = root.join(split);
    let mut out = Vec::new();
    for (name, stages) in Stages::ladder() {
        let cfg = PipelineConfig::from_stages(stages);
        let clock = Instant::now();
        let results = run_split(&data, Some(&q), &cfg, &models)?;
        let secs = clock.elapsed().as_secs_f64();
        let rep = evaluate(&submission_rows(&results), &truth, EvalConfig::default())?;
        let mut c = DetectionCounts::default();
        for r in &results {
            if let Some(t) = truths.get(&r.name) {
                c.add(&detection_counts(
                    r,
                    t,
                    f64::from(cfg.threshold),
                    1.5,
                    100_000,
                ));
            }
        }
        out.push(Row {
            name: name.to_string(),
            mse: rep.mse,
            rmse: rep.rmse,
            accuracy: rep.accuracy,
            precision: c.precision(),
            recall: c.recall(),
            ms_per_seq: 1e3 * secs / results.len().max(1) as f64,
        });
        eprintln!("  {name}: MSE {:.3}", rep.mse);
    }
    Ok(out)
}

pub fn table(rows: &[Row]) -> String {
    let mut s = format!(
        "{:<56} {:>10} {:>8} {:>6} {:>9} {:>7} {:>9}\n",
        "stage", "MSE m²", "RMSE m", "acc", "det prec", "recall", "ms/seq"
    );
    for r in rows {
        s += &format!(
            "{:<56} {:>10.3} {:>8.3} {:>6.3} {:>9.3} {:>7.3} {:>9.1}\n",
            r.name, r.mse, r.rmse, r.accuracy, r.precision, r.recall, r.ms_per_seq
        );
    }
    s
}
