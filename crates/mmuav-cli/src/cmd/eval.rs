//! `mmuav eval`: score a submission against a truth CSV.

use std::path::PathBuf;

use anyhow::Result;
use mmuav_eval::{evaluate, EvalConfig, MissingPolicy};
use mmuav_io::csv::{read_results, read_truth};

#[derive(clap::Args)]
#[command(
    after_help = "Rows that the prediction lacks (no row within the tolerance, or an empty Position or \
Classification) are listed and counted. With --missing origin (the default) a missing position is scored as the \
rig's origin [0, 0, 0] and a missing class as wrong; with --missing exclude they are left out of MSE and accuracy."
)]
pub struct Args {
    /// The submission CSV (Sequence,Timestamp,Position,Classification).
    #[arg(long)]
    pred: PathBuf,
    /// The truth CSV, same columns, filled.
    #[arg(long)]
    truth: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// How rows missing from the prediction are scored.
    #[arg(long, value_enum, default_value = "origin")]
    missing: Missing,
    /// Largest time difference, in microseconds, between a prediction and the truth row it answers.
    #[arg(long, default_value_t = 1000)]
    tolerance_us: i64,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum Missing {
    Origin,
    Exclude,
}

pub fn run(a: Args) -> Result<()> {
    let pred = read_results(&a.pred)?;
    let truth = read_truth(&a.truth)?;
    if let Some(note) = truth.position_note(&a.truth) {
        eprintln!("{note}");
    }
    let truth = truth.rows;
    let missing = match a.missing {
        Missing::Origin => MissingPolicy::Origin,
        Missing::Exclude => MissingPolicy::Exclude,
    };
    let report = evaluate(
        &pred,
        &truth,
        EvalConfig {
            tolerance_us: a.tolerance_us,
            missing,
        },
    )?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.to_table());
    }
    Ok(())
}
