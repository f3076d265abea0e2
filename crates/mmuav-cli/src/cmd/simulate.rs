//! `mmuav simulate`: a dataset with ground truth from the project's simulator.

use std::path::PathBuf;

use anyhow::Result;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(_a: Args) -> Result<()> {
    anyhow::bail!("the simulator is not wired in yet")
}
