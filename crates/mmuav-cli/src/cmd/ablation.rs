//! `mmuav ablation`: on a simulated split with truth, the pose MSE of the original method and
//! of each improvement added in turn, with detection precision/recall and timings. The ladder,
//! its scoring and its constants are `mmuav_pipeline::ablation`; this prints and writes them.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::Result;
use indicatif::ProgressBar;
use mmuav_pipeline::ablation::{Ablation, AblationConfig, Progress, Row, Step};

use super::progress::bar;
use super::run::load_models;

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

/// The report's form of a row.
pub fn report_row(r: Row) -> mmuav_report::AblationRow {
    mmuav_report::AblationRow {
        name: r.name,
        mse: r.mse,
        rmse: r.rmse,
        precision: Some(r.precision),
        recall: Some(r.recall),
        ms_per_seq: Some(r.ms_per_seq),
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

/// A progress bar per step, and each step's MSE on stderr.
struct Bars(Mutex<Option<ProgressBar>>);

impl Bars {
    fn with(&self, f: impl FnOnce(&mut Option<ProgressBar>)) {
        // A poisoned lock only loses the bar.
        if let Ok(mut b) = self.0.lock() {
            f(&mut b);
        }
    }
}

impl Progress for Bars {
    fn step_started(&self, _step: &Step, sequences: usize) {
        self.with(|b| *b = Some(bar(sequences, "run")));
    }
    fn sequence_done(&self, sequence: &str) {
        self.with(|b| {
            if let Some(b) = b {
                b.set_message(sequence.to_string());
                b.inc(1);
            }
        });
    }
    fn step_run(&self, _step: &Step) {
        self.with(|b| {
            if let Some(b) = b.take() {
                b.finish_and_clear();
            }
        });
    }
    fn step_done(&self, row: &Row) {
        eprintln!("  {}: MSE {:.3}", row.name, row.mse);
    }
}

/// Progress on stderr: a bar per step, then the step's MSE.
pub fn progress() -> impl Progress {
    Bars(Mutex::new(None))
}

/// Runs the whole ladder on `<root>/<split>` with progress on stderr.
pub fn ablation(root: &Path, split: &str, models: Option<&Path>) -> Result<Vec<Row>> {
    let models = load_models(models)?;
    let ab = Ablation::open(root, split, AblationConfig::default())?;
    Ok(ab.run(&models, &progress())?)
}

/// The rows as a fixed-width table.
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
