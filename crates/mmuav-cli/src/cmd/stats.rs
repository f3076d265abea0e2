//! `mmuav stats`: per-modality statistics (and, where `Image/` exists, the camera frames' count,
//! rate and size, from the index and one header), one column per path.

use std::path::PathBuf;

use anyhow::{Context, Result};

pub fn run(paths: &[PathBuf], json: bool) -> Result<()> {
    let mut all = Vec::new();
    for p in paths {
        all.push(
            mmuav_io::stats::sequence_stats(p)
                .with_context(|| format!("statistics of {}", p.display()))?,
        );
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&all)?);
    } else {
        print!("{}", mmuav_io::stats::format_table(&all));
    }
    Ok(())
}
