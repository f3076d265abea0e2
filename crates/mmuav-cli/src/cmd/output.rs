//! Output files and folders. The temporary files a killed run left (see `mmuav_core::atomic`)
//! are removed before a command writes there again; the commands whose output is a folder
//! (`simulate`, `train`, `report`) build it in a temporary sibling and swap it in whole
//! ([`whole_folder`]).

use std::path::Path;

use anyhow::{Context, Result};
use mmuav_core::atomic::{ASIDE_MARK, TEMP_MARK};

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

/// An output folder that a command replaces whole: what it holds at its top level.
pub struct Folder<'a> {
    /// What the command calls it in messages ("models folder").
    pub what: &'a str,
    /// The names the command writes at the folder's top level.
    pub owns: &'a [&'a str],
}

/// Gets `dir` ready to be replaced whole: repairs what a killed run left beside it
/// (`mmuav_core::atomic::recover_dir`, saying so on stderr) and refuses a folder that holds
/// anything the command does not write (it would be lost with the old folder).
pub fn prepare(dir: &Path, folder: &Folder) -> Result<()> {
    let rec = mmuav_core::atomic::recover_dir(dir)
        .with_context(|| format!("repairing what a killed run left beside {}", dir.display()))?;
    if let Some(a) = &rec.restored {
        eprintln!(
            "put back the previous {} {} (a run killed while swapping in its output left it at {})",
            folder.what,
            dir.display(),
            a.display()
        );
    }
    if !rec.removed.is_empty() {
        eprintln!(
            "removed {} temporary file(s) or folder(s) that a killed run left beside {} (e.g. {})",
            rec.removed.len(),
            dir.display(),
            rec.removed[0].display()
        );
    }
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotADirectory => {
            anyhow::bail!("{}: exists and is not a folder", dir.display())
        }
        Err(e) => return Err(e).with_context(|| format!("listing {}", dir.display())),
    };
    let mut foreign = Vec::new();
    for e in entries {
        let e = e.with_context(|| format!("listing {}", dir.display()))?;
        let name = e.file_name().to_string_lossy().into_owned();
        let ours = folder.owns.contains(&name.as_str())
            || (name.starts_with('.') && (name.contains(TEMP_MARK) || name.contains(ASIDE_MARK)));
        if !ours {
            foreign.push(name);
        }
    }
    if !foreign.is_empty() {
        foreign.sort();
        let shown: Vec<&str> = foreign.iter().take(5).map(String::as_str).collect();
        anyhow::bail!(
            "{}: this {} is replaced whole, and it holds {} that this command does not write ({}{}); \
             choose a new or empty folder, or move them out",
            dir.display(),
            folder.what,
            if foreign.len() == 1 { "an entry" } else { "entries" },
            shown.join(", "),
            if foreign.len() > shown.len() { ", ..." } else { "" }
        );
    }
    Ok(())
}

/// Writes the folder `dir` whole: `fill` writes into a fresh temporary sibling folder, which
/// then replaces `dir` (`mmuav_core::atomic::replace_dir_with`). A failure or an interrupt
/// leaves `dir` as it was; so does a kill, once the next run's [`prepare`] has repaired it.
pub fn whole_folder<T>(dir: &Path, fill: impl FnOnce(&Path) -> Result<T>) -> Result<T> {
    mmuav_core::atomic::replace_dir_with(dir, fill, anyhow::Error::from)
}
