//! `mmuav ablation`: on a simulated split with truth, the pose MSE of the public code's method
//! (`seed`), of the report's, and of each improvement added in turn, with detection precision/recall, the oracle's MSE and the
//! association figures, and timings. The ladder, its scoring and its constants are
//! `mmuav_pipeline::ablation`; this prints and writes them.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::Result;
use indicatif::ProgressBar;
use mmuav_pipeline::ablation::{Ablation, AblationConfig, Progress, Row, Step};

use super::progress::bar;
use super::run::{load_models, with_seed_weights};

#[derive(clap::Args)]
pub struct Args {
    /// A simulated dataset root (with `<split>/` and `<split>_truth.csv`).
    #[arg(long)]
    pub data: PathBuf,
    #[arg(long, default_value = "test")]
    pub split: String,
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// The seed row's LSTM weights (`.pth` or `.safetensors`); default: the models' own (the
    /// built-in models hold the public code's shipped weights).
    #[arg(long, value_name = "FILE")]
    pub weights: Option<PathBuf>,
    /// Also write the rows as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Also print the last step's (the full method's) figures sequence by sequence.
    #[arg(long)]
    pub per_sequence: bool,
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
    let rows = ablation(&a.data, &a.split, a.models.as_deref(), a.weights.as_deref())?;
    print!("{}", table(&rows));
    if let Some(last) = rows.last() {
        print!("{}", type_table(last));
    }
    if let (true, Some(last)) = (a.per_sequence, rows.last()) {
        print!("\n{}", per_sequence_table(last));
    }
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
pub fn ablation(
    root: &Path,
    split: &str,
    models: Option<&Path>,
    weights: Option<&Path>,
) -> Result<Vec<Row>> {
    let models = with_seed_weights(load_models(models)?, weights)?;
    if models.seed.is_none() {
        anyhow::bail!(
            "the ablation starts at the seed method, and these models have no seed LSTM: \
             --weights FILE (the public code's lstm_model.pth), or models from `mmuav train`"
        );
    }
    let ab = Ablation::open(root, split, AblationConfig::default())?;
    Ok(ab.run(&models, &progress())?)
}

/// The rows as a fixed-width table.
pub fn table(rows: &[Row]) -> String {
    let mut s = format!(
        "{:<56} {:>10} {:>8} {:>6} {:>9} {:>7} {:>10} {:>10} {:>8} {:>9}\n",
        "stage",
        "MSE m²",
        "RMSE m",
        "acc",
        "det prec",
        "recall",
        "oracle m²",
        "near used",
        "covered",
        "ms/seq"
    );
    for r in rows {
        s += &format!(
            "{:<56} {:>10.3} {:>8.3} {:>6.3} {:>9.3} {:>7.3} {:>10} {:>10} {:>8} {:>9.1}\n",
            r.name,
            r.mse,
            r.rmse,
            r.accuracy,
            r.precision,
            r.recall,
            fixed(r.oracle_mse),
            fixed(r.near_truth_used),
            fixed(r.covered),
            r.ms_per_seq
        );
    }
    s
}

/// The type stage's variants of a row (empty without camera models).
pub fn type_table(row: &Row) -> String {
    if row.type_variants.is_empty() {
        return String::new();
    }
    let mut s = format!("\ntype stage ({}), accuracy per sequence:\n", row.name);
    for v in &row.type_variants {
        s += &format!(
            "  {:<30} {:>6.3}  ({} sequences)\n",
            v.name, v.accuracy, v.sequences
        );
    }
    s
}

/// A row's figures sequence by sequence, as a fixed-width table (shares in per cent).
pub fn per_sequence_table(row: &Row) -> String {
    let mut s = format!("{}, per sequence:\n", row.name);
    s += &format!(
        "{:<24} {:>10} {:>10} {:>11} {:>9}\n",
        "sequence", "MSE m²", "oracle m²", "near used %", "covered %"
    );
    for f in &row.per_sequence {
        s += &format!(
            "{:<24} {:>10.3} {:>10} {:>11} {:>9}\n",
            f.name,
            f.mse,
            fixed(f.oracle_mse),
            percent(f.near_truth_used),
            percent(f.covered)
        );
    }
    s
}

/// `v` with three decimals, or `-` without a value.
pub(crate) fn fixed(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{v:.3}"))
}

/// A share in per cent with one decimal, or `-` without a value.
fn percent(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{:.1}", v * 100.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmuav_pipeline::metrics::SequenceFigures;

    fn row(name: &str, oracle: Option<f64>) -> Row {
        Row {
            name: name.to_string(),
            mse: 2.25,
            rmse: 1.5,
            accuracy: 1.0,
            precision: 0.5,
            recall: 0.25,
            ms_per_seq: 12.34,
            oracle_mse: oracle,
            near_truth_used: oracle.map(|_| 0.75),
            covered: Some(0.5),
            per_sequence: vec![
                SequenceFigures {
                    name: "seq0001".to_string(),
                    mse: 4.0,
                    oracle_mse: Some(1.0),
                    near_truth_used: Some(0.125),
                    covered: Some(1.0),
                },
                SequenceFigures {
                    name: "seq0002".to_string(),
                    mse: 0.5,
                    oracle_mse: Some(0.25),
                    near_truth_used: None,
                    covered: Some(0.0),
                },
            ],
            type_variants: Vec::new(),
        }
    }

    #[test]
    fn the_table_has_the_oracle_and_association_columns() {
        let t = table(&[row("original", Some(0.5)), row("old", None)]);
        let lines: Vec<Vec<&str>> = t.lines().map(|l| l.split_whitespace().collect()).collect();
        assert_eq!(lines.len(), 3, "{t}");
        assert!(
            t.lines().next().unwrap().contains("oracle m²")
                && t.contains("near used")
                && t.contains("covered"),
            "{t}"
        );
        assert_eq!(
            lines[1],
            [
                "original", "2.250", "1.500", "1.000", "0.500", "0.250", "0.500", "0.750", "0.500",
                "12.3"
            ]
        );
        // A row read from a JSON written before the oracle has no oracle figures.
        assert_eq!(lines[2][6..], ["-", "-", "0.500", "12.3"]);
    }

    #[test]
    fn the_per_sequence_table_has_one_line_per_sequence_in_per_cent() {
        let t = per_sequence_table(&row("full", Some(0.5)));
        let lines: Vec<Vec<&str>> = t.lines().map(|l| l.split_whitespace().collect()).collect();
        assert_eq!(lines.len(), 4, "{t}");
        assert!(t.starts_with("full, per sequence:"), "{t}");
        assert_eq!(lines[2], ["seq0001", "4.000", "1.000", "12.5", "100.0"]);
        assert_eq!(lines[3], ["seq0002", "0.500", "0.250", "-", "0.0"]);
    }

    #[test]
    fn rows_written_before_the_oracle_still_read() {
        let old = r#"[{"name": "original", "mse": 1.0, "rmse": 1.0, "accuracy": 0.5,
            "precision": 0.5, "recall": 0.5, "ms_per_seq": 3.0}]"#;
        let rows: Vec<Row> = serde_json::from_str(old).unwrap();
        assert_eq!(rows[0].oracle_mse, None);
        assert!(rows[0].per_sequence.is_empty());
        assert_eq!(report_row(rows[0].clone()).mse, 1.0);
        // And the new rows survive their own JSON.
        let new = row("full", Some(0.5));
        let back: Vec<Row> =
            serde_json::from_str(&serde_json::to_string(&[&new]).unwrap()).unwrap();
        assert_eq!(back, [new]);
    }
}
