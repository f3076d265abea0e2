//! `mmuav`: multi-modal anti-UAV perception on MMAUD-layout data: simulate, inspect, score.

mod cmd;

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "mmuav",
    version,
    about = "Multi-modal anti-UAV perception: find, track and type small drones from lidar, radar and camera data"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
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

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Stats { paths, json } => cmd::stats::run(&paths, json),
        Command::Truth { data, out } => cmd::truth::run(&data, &out),
        Command::Eval(a) => cmd::eval::run(a),
    }
}
