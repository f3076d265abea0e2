//! `mmuav`: multi-modal anti-UAV perception on MMAUD-layout data: simulate, train, run, score, report.
//! It reads the lidar and radar point clouds; camera images are not read yet.

mod cmd;

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "mmuav",
    version,
    about = "Multi-modal anti-UAV perception: find and track small drones from lidar and radar point clouds, tell their type from the fisheye cameras",
    long_about = "Multi-modal anti-UAV perception: find and track small drones from lidar and radar point \
                  clouds in the MMAUD layout, and tell their type from the fisheye camera images.\n\n\
                  The type comes from the cameras where the models have a camera part (trained by \
                  `mmuav train` on a split with Image/), with the lidar returns' size cue as a second \
                  voter; without one, from the size cue alone. Methods: seed (the challenge winner's \
                  public code), report (its report), full (this project's)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Worker threads (default: one per core, or RAYON_NUM_THREADS). Outputs are the same
    /// for any number.
    #[arg(long, global = true, value_name = "N")]
    jobs: Option<usize>,
}

#[derive(Subcommand)]
enum Command {
    /// The main job on built-in data: simulate, train, run, score, ablation, report (about
    /// 3½ minutes on two cores).
    Demo(cmd::demo::Args),
    /// Train every learned part on a split with ground truth.
    Train(cmd::train::Args),
    /// Write the submission CSV of a split.
    Run(cmd::run::Args),
    /// The ablation: MSE of the public code (seed), the report, then each improvement added, on a simulated split.
    Ablation(cmd::ablation::Args),
    /// The cross-world benchmark: train on one world, test on others (with the oracle).
    Worlds(cmd::worlds::Args),
    /// Time the whole pipeline on one sequence on one core.
    Bench(cmd::bench::Args),
    /// An HTML report with plots of a run.
    Report(cmd::report::Args),
    /// Simulate a dataset with ground truth in the exact MMAUD layout.
    Simulate(cmd::simulate::Args),
    /// Per-modality statistics of sequences or splits, side by side.
    Stats {
        /// Sequence, split or dataset folders; each gets a column.
        #[arg(required = true)]
        paths: Vec<PathBuf>,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Export the truth CSV (the challenge's four columns, filled) of a split with ground truth.
    Truth {
        #[arg(long)]
        data: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Score a submission CSV against a truth CSV.
    Eval(cmd::eval::Args),
}

/// Ctrl-C (or SIGTERM): the files and folders being written are removed, no more are
/// started, and the process exits with 130. Finished files are whole; the others, and the
/// output folders that are replaced whole, keep their previous content.
fn on_interrupt() {
    let removed = mmuav_core::atomic::abandon_in_flight();
    eprintln!(
        "\nmmuav: interrupted; {removed} unfinished output(s) removed. Outputs already \
         written are whole; the others keep their previous content."
    );
    std::process::exit(130);
}

/// A reader that stops reading (`mmuav eval --json | head`) closes the pipe, and `print!`
/// then panics with "failed printing to stdout: Broken pipe". That is no fault of the run:
/// like a tool killed by SIGPIPE, mmuav removes its unfinished outputs and exits quietly with
/// 141 (128 + SIGPIPE). Every other panic goes to the default hook.
fn quiet_on_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if message.starts_with("failed printing to stdout") && message.contains("Broken pipe") {
            mmuav_core::atomic::abandon_in_flight();
            std::process::exit(141);
        }
        default(info);
    }));
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    quiet_on_closed_stdout();
    ctrlc::set_handler(on_interrupt).context("installing the Ctrl-C handler")?;
    // Fault injection for the fault tests: stall every writer after N files, so that a test
    // can stop the process at a known point part-way through its output.
    if let Some(n) = std::env::var_os("MMUAV_FAULT_STALL_AFTER_WRITES") {
        let n = n
            .to_str()
            .and_then(|s| s.parse::<u64>().ok())
            .filter(|&n| n > 0)
            .context("MMUAV_FAULT_STALL_AFTER_WRITES: not a positive count")?;
        mmuav_core::atomic::stall_after_writes(n);
    }
    if let Some(n) = cli.jobs {
        if n == 0 {
            anyhow::bail!("--jobs must be at least 1");
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("setting up the worker threads")?;
    }
    match cli.command {
        Command::Demo(a) => cmd::demo::run(a),
        Command::Train(a) => cmd::train::run(a),
        Command::Run(a) => cmd::run::run(a),
        Command::Ablation(a) => cmd::ablation::run(a),
        Command::Worlds(a) => cmd::worlds::run(a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Report(a) => cmd::report::run(a),
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Stats { paths, json } => cmd::stats::run(&paths, json),
        Command::Truth { data, out } => cmd::truth::run(&data, &out),
        Command::Eval(a) => cmd::eval::run(a),
    }
}
