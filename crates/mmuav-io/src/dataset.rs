//! Opening a dataset root, a split or one sequence, and indexing each modality's messages.
//!
//! Indexing reads only folder listings: every file stem is parsed exactly into a
//! [`Timestamp`] and the frames are sorted by time; nothing is loaded until asked for. Files
//! that are not `<timestamp>.<ext>` (hidden files, other extensions, non-numeric stems) and
//! duplicate times are skipped and counted in [`Stream::skipped`], never silently.
//!
//! Extensions: each modality accepts [`Modality::extensions`]: `.npy` exactly for the point
//! clouds and labels; `.png`, `.jpg` and `.jpeg` in any case for `Image/`. Where two files share
//! a time, the one whose extension comes first in that list is kept (a `.png` over a `.jpg`:
//! the lossless original over a conversion), then the first by path; the others are skips.
//!
//! Entries that are not regular files (FIFOs, sockets, devices, folders, links to those, broken
//! links) are skipped and counted the same way; a link to a regular file is indexed (see
//! [`crate::file`]). A modality name that is not a folder (a file called `lidar_360`) is a
//! counted skip of the sequence ([`Sequence::skipped`]), not a silent absence.
//!
//! Folder aliases: `gt/` is read as `ground_truth/` (some tools renamed it locally); the
//! canonical name wins where both exist.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use mmuav_core::{Modality, Point, Stamped, Timestamp, UavType};

use crate::file;
use crate::npy::{self, CloudNotes};
use crate::IoError;

/// One message file of a modality.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameRef {
    pub t: Timestamp,
    pub path: PathBuf,
}

/// A file left out of the index, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Skip {
    pub path: PathBuf,
    pub reason: String,
}

/// The time-sorted index of one modality folder.
#[derive(Debug, Clone, Default)]
pub struct Stream {
    pub folder: PathBuf,
    pub frames: Vec<FrameRef>,
    pub skipped: Vec<Skip>,
}

/// One sequence folder (e.g. `val/seq0001`).
#[derive(Debug, Clone)]
pub struct Sequence {
    /// The folder name, as written in the submission (`seq0001`).
    pub name: String,
    /// The split it came from, where known (`train`, `val`, `test`).
    pub split: Option<String>,
    pub path: PathBuf,
    streams: BTreeMap<Modality, Stream>,
    /// Modality folder names that are not folders (a file named `lidar_360`), skipped.
    not_folders: Vec<Skip>,
}

/// Frames of a point-cloud stream, loaded, with the totals of what loading dropped.
pub type LoadedClouds = (Vec<Stamped<Vec<Point>>>, CloudNotes);

impl Sequence {
    /// Indexes a sequence folder. It must exist and hold at least one modality folder.
    pub fn open(path: &Path) -> Result<Self, IoError> {
        let meta = fs::metadata(path).map_err(|e| IoError::io(path, e))?;
        if !meta.is_dir() {
            return Err(IoError::Layout {
                path: path.to_path_buf(),
                reason: "not a folder".into(),
            });
        }
        let mut streams = BTreeMap::new();
        let mut not_folders = Vec::new();
        for m in Modality::ALL {
            if let Some(folder) = modality_folder(path, m, &mut not_folders) {
                streams.insert(m, index_folder(&folder, m)?);
            }
        }
        if streams.is_empty() {
            let names: Vec<&str> = Modality::ALL.iter().map(|m| m.folder()).collect();
            return Err(IoError::Layout {
                path: path.to_path_buf(),
                reason: format!("no modality folder ({}) inside", names.join(", ")),
            });
        }
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "seq".into());
        Ok(Sequence {
            name,
            split: None,
            path: path.to_path_buf(),
            streams,
            not_folders,
        })
    }

    /// The index of one modality, if its folder exists.
    pub fn stream(&self, m: Modality) -> Option<&Stream> {
        self.streams.get(&m)
    }

    /// The frames of one modality (empty where its folder is missing).
    pub fn frames(&self, m: Modality) -> &[FrameRef] {
        self.streams.get(&m).map_or(&[], |s| s.frames.as_slice())
    }

    pub fn has(&self, m: Modality) -> bool {
        self.streams.contains_key(&m)
    }

    /// The index of the frame of `m` nearest in time to `t`, where one lies within
    /// `tolerance_us` microseconds of it (inclusive); `None` where none does or the folder is
    /// missing. Exact integer arithmetic, a binary search over the sorted frames; of two frames
    /// equally near, the earlier. Sensors run on their own clocks, so a lookup by time needs a
    /// tolerance (half a frame period, ~16 ms for the 30 Hz cameras, finds the nearest one).
    pub fn nearest_frame(&self, m: Modality, t: Timestamp, tolerance_us: u64) -> Option<usize> {
        let frames = self.frames(m);
        let after = frames.partition_point(|f| f.t < t);
        let candidates = [after.checked_sub(1), Some(after)];
        candidates
            .into_iter()
            .flatten()
            .filter_map(|i| frames.get(i).map(|f| (f.t.abs_diff(t), i)))
            .filter(|(d, _)| *d <= tolerance_us)
            .min()
            .map(|(_, i)| i)
    }

    /// All skipped files over all modalities, then the modality names that are not folders.
    pub fn skipped(&self) -> impl Iterator<Item = &Skip> {
        self.streams
            .values()
            .flat_map(|s| s.skipped.iter())
            .chain(&self.not_folders)
    }

    /// Loads every frame of a point-cloud modality (empty where the folder is missing).
    pub fn load_points(&self, m: Modality) -> Result<LoadedClouds, IoError> {
        let mut notes = CloudNotes::default();
        let mut out = Vec::with_capacity(self.frames(m).len());
        let mut buf = Vec::new();
        for f in self.frames(m) {
            let c = npy::read_points_with(&f.path, &mut buf)?;
            notes.absorb(&c.notes);
            out.push(Stamped::new(f.t, c.points));
        }
        Ok((out, notes))
    }

    /// The ground-truth positions (empty where there is no `ground_truth/`).
    pub fn ground_truth(&self) -> Result<Vec<Stamped<Point>>, IoError> {
        self.frames(Modality::GroundTruth)
            .iter()
            .map(|f| npy::read_position(&f.path).map(|p| Stamped::new(f.t, p)))
            .collect()
    }

    /// The sequence's UAV type from `class/`: `None` without labels; an error where the files
    /// disagree (the challenge has one UAV per sequence).
    pub fn class(&self) -> Result<Option<UavType>, IoError> {
        let mut found: Option<(UavType, &Path)> = None;
        for f in self.frames(Modality::Class) {
            let c = npy::read_class(&f.path)?;
            match found {
                None => found = Some((c, &f.path)),
                Some((first, first_path)) if first != c => {
                    return Err(IoError::Value {
                        path: f.path.clone(),
                        reason: format!(
                            "class {} disagrees with {} in {}",
                            c.index(),
                            first.index(),
                            first_path.display()
                        ),
                    });
                }
                Some(_) => {}
            }
        }
        Ok(found.map(|(c, _)| c))
    }
}

/// The folder of modality `m` in a sequence: its canonical name, else the first alias that is a
/// folder. Each of those names that exists but is not a folder is pushed onto `not_folders`.
fn modality_folder(seq: &Path, m: Modality, not_folders: &mut Vec<Skip>) -> Option<PathBuf> {
    let candidates = std::iter::once(m.folder()).chain(m.aliases().iter().copied());
    let mut folder = None;
    for p in candidates.map(|f| seq.join(f)) {
        match fs::metadata(&p) {
            Ok(meta) if meta.is_dir() => {
                folder.get_or_insert(p);
            }
            Ok(meta) => not_folders.push(Skip {
                reason: format!(
                    "{} where the {} folder belongs",
                    file::kind_name(&meta.file_type()),
                    m.folder()
                ),
                path: p,
            }),
            Err(_) => {}
        }
    }
    folder
}

/// The stem of `name` and the rank of its extension among those `m` accepts (0 is preferred).
fn split_extension(name: &str, m: Modality) -> Option<(&str, usize)> {
    let (stem, ext) = name.rsplit_once('.')?;
    let rank = m.extensions().iter().position(|e| {
        if m.extensions_any_case() {
            ext.eq_ignore_ascii_case(e)
        } else {
            ext == *e
        }
    })?;
    Some((stem, rank))
}

/// "not a .npy file", "not a .png, .jpg or .jpeg file".
fn not_extension_reason(m: Modality) -> String {
    let dotted: Vec<String> = m.extensions().iter().map(|e| format!(".{e}")).collect();
    match dotted.split_last() {
        Some((last, rest)) if !rest.is_empty() => {
            format!("not a {} or {last} file", rest.join(", "))
        }
        _ => format!("not a {} file", dotted.concat()),
    }
}

fn index_folder(folder: &Path, m: Modality) -> Result<Stream, IoError> {
    let mut frames = Vec::new();
    let mut skipped = Vec::new();
    let entries = fs::read_dir(folder).map_err(|e| IoError::io(folder, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| IoError::io(folder, e))?;
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        let skip = |reason: String| Skip {
            path: path.clone(),
            reason,
        };
        if name.starts_with('.') {
            skipped.push(skip("hidden file".into()));
            continue;
        }
        let Some((stem, rank)) = split_extension(&name, m) else {
            skipped.push(skip(not_extension_reason(m)));
            continue;
        };
        let t = match Timestamp::parse(stem) {
            Ok(t) => t,
            Err(e) => {
                skipped.push(skip(format!("file stem is not a timestamp: {e}")));
                continue;
            }
        };
        match not_regular(&entry) {
            None => frames.push((FrameRef { t, path }, rank)),
            Some(why) => skipped.push(skip(why)),
        }
    }
    frames.sort_by(|(a, ra), (b, rb)| (a.t, ra).cmp(&(b.t, rb)).then_with(|| a.path.cmp(&b.path)));
    let mut unique: Vec<FrameRef> = Vec::with_capacity(frames.len());
    for (f, _) in frames {
        match unique.last() {
            Some(prev) if prev.t == f.t => skipped.push(Skip {
                reason: format!("same time as {}", prev.path.display()),
                path: f.path,
            }),
            _ => unique.push(f),
        }
    }
    skipped.sort_by(|a, b| a.path.cmp(&b.path));
    Ok(Stream {
        folder: folder.to_path_buf(),
        frames: unique,
        skipped,
    })
}

/// Why a well-named entry is not indexed: it is not a regular file, nor a link to one (see
/// [`crate::file`]). The entry's own type comes from the folder listing; only links cost a `stat`.
fn not_regular(entry: &fs::DirEntry) -> Option<String> {
    let own = match entry.file_type() {
        Ok(t) => t,
        Err(e) => return Some(format!("cannot read its type: {e}")),
    };
    if own.is_file() {
        return None;
    }
    if !own.is_symlink() {
        return Some(format!("not a regular file ({})", file::kind_name(&own)));
    }
    match fs::metadata(entry.path()) {
        Ok(m) if m.is_file() => None,
        Ok(m) => Some(format!(
            "a link to {}, not to a regular file",
            file::kind_name(&m.file_type())
        )),
        Err(e) => Some(format!("a broken link: {e}")),
    }
}

/// What a path given on the command line turned out to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DatasetKind {
    /// A root with split folders (`train/`, `val/`, `test/`).
    Root,
    /// A split folder of sequence folders.
    Split,
    /// One sequence folder.
    Sequence,
}

/// The sequences under a root, a split or one sequence folder, sorted by split and name.
#[derive(Debug, Clone)]
pub struct Dataset {
    pub path: PathBuf,
    pub kind: DatasetKind,
    pub sequences: Vec<Sequence>,
}

/// The split folder names looked for under a dataset root.
pub const SPLITS: [&str; 3] = ["train", "val", "test"];

/// A sequence folder that [`Dataset::folders`] found, not indexed yet: a caller that runs
/// sequences one by one indexes each when it gets to it ([`SequenceFolder::open`]), so that
/// the index of every sequence is never held at once.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SequenceFolder {
    pub path: PathBuf,
    /// The split it is in, where known.
    pub split: Option<String>,
}

impl SequenceFolder {
    /// Indexes the sequence ([`Sequence::open`]).
    pub fn open(&self) -> Result<Sequence, IoError> {
        let mut s = Sequence::open(&self.path)?;
        s.split = self.split.clone();
        Ok(s)
    }
}

impl Dataset {
    pub fn open(path: &Path) -> Result<Self, IoError> {
        let (kind, folders) = Self::folders(path)?;
        let sequences = folders
            .iter()
            .map(SequenceFolder::open)
            .collect::<Result<_, _>>()?;
        Ok(Dataset {
            path: path.to_path_buf(),
            kind,
            sequences,
        })
    }

    /// What [`Dataset::open`] would index: the kind of folder and its sequence folders, in
    /// order (the same errors for a folder that is not a dataset).
    pub fn folders(path: &Path) -> Result<(DatasetKind, Vec<SequenceFolder>), IoError> {
        let meta = fs::metadata(path).map_err(|e| IoError::io(path, e))?;
        if !meta.is_dir() {
            return Err(IoError::Layout {
                path: path.to_path_buf(),
                reason: "not a folder".into(),
            });
        }
        if is_sequence_dir(path) {
            let one = SequenceFolder {
                path: path.to_path_buf(),
                split: split_name(path.parent()),
            };
            return Ok((DatasetKind::Sequence, vec![one]));
        }
        let splits: Vec<PathBuf> = SPLITS
            .iter()
            .map(|s| path.join(s))
            .filter(|p| p.is_dir())
            .collect();
        if !splits.is_empty() {
            let mut sequences = Vec::new();
            for s in &splits {
                sequences.extend(split_folders(s)?);
            }
            return Ok((DatasetKind::Root, sequences));
        }
        let sequences = split_folders(path)?;
        if sequences.is_empty() {
            return Err(IoError::Layout {
                path: path.to_path_buf(),
                reason: "no sequence folders (with lidar_360/, livox_avia/, ... inside) and no train/val/test folders".into(),
            });
        }
        Ok((DatasetKind::Split, sequences))
    }

    /// The sequences of one split (all of them for a split or sequence path).
    pub fn split<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Sequence> + 'a {
        self.sequences
            .iter()
            .filter(move |s| self.kind != DatasetKind::Root || s.split.as_deref() == Some(name))
    }
}

fn split_name(dir: Option<&Path>) -> Option<String> {
    dir.and_then(|d| d.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .filter(|n| SPLITS.contains(&n.as_str()))
}

fn is_sequence_dir(path: &Path) -> bool {
    Modality::ALL
        .iter()
        .flat_map(|m| std::iter::once(m.folder()).chain(m.aliases().iter().copied()))
        .any(|f| path.join(f).is_dir())
}

fn split_folders(dir: &Path) -> Result<Vec<SequenceFolder>, IoError> {
    let mut dirs = Vec::new();
    for entry in fs::read_dir(dir).map_err(|e| IoError::io(dir, e))? {
        let p = entry.map_err(|e| IoError::io(dir, e))?.path();
        if p.is_dir() && is_sequence_dir(&p) {
            dirs.push(p);
        }
    }
    dirs.sort();
    let split = split_name(Some(dir));
    Ok(dirs
        .into_iter()
        .map(|path| SequenceFolder {
            path,
            split: split.clone(),
        })
        .collect())
}
