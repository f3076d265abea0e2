//! Output folders: the temporary files a killed run left (see `mmuav_core::atomic`) are
//! removed before a command writes there again.

use std::path::Path;

use anyhow::{Context, Result};

/// Removes what killed runs left in `dir` (and `depth` levels below it), saying so on stderr.
pub fn sweep(dir: &Path, depth: usize) -> Result<()> {
    let removed = mmuav_core::atomic::sweep_stale(dir, depth)
        .with_context(|| format!("looking for leftover temporary files in {}", dir.display()))?;
    if !removed.is_empty() {
        eprintln!(
            "removed {} temporary file(s) that a killed run left in {} (e.g. {})",
            removed.len(),
            dir.display(),
            removed[0].display()
        );
    }
    Ok(())
}

/// [`sweep`] of the folder a single output file goes into.
pub fn sweep_beside(file: &Path) -> Result<()> {
    match file.parent() {
        Some(p) if !p.as_os_str().is_empty() => sweep(p, 0),
        _ => sweep(Path::new("."), 0),
    }
}
