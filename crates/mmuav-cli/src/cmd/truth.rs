//! `mmuav truth`: the truth CSV of a split with ground truth.

use std::path::Path;

use anyhow::{bail, Context, Result};
use mmuav_io::csv::{write_results, ResultRow};
use mmuav_io::Dataset;

pub fn run(data: &Path, out: &Path) -> Result<()> {
    let ds = Dataset::open(data)?;
    let mut rows = Vec::new();
    let mut without = Vec::new();
    for seq in &ds.sequences {
        let gt = seq.ground_truth()?;
        if gt.is_empty() {
            without.push(seq.name.clone());
            continue;
        }
        let class = seq.class()?;
        rows.extend(gt.into_iter().map(|g| ResultRow {
            sequence: seq.name.clone(),
            t: g.t,
            position: Some(g.value),
            class,
        }));
    }
    if rows.is_empty() {
        bail!(
            "{}: no sequence has ground_truth/ (a sensor-only split has no truth to export)",
            data.display()
        );
    }
    write_results(out, &rows).with_context(|| format!("writing {}", out.display()))?;
    eprintln!(
        "wrote {} rows of {} sequences to {}",
        rows.len(),
        ds.sequences.len() - without.len(),
        out.display()
    );
    if !without.is_empty() {
        eprintln!(
            "skipped {} sequences without ground truth: {}",
            without.len(),
            without.join(", ")
        );
    }
    Ok(())
}
