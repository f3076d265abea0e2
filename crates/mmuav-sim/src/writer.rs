//! Writing a simulated dataset to disk in the exact MMAUD layout:
//! `DIR/{train,val,test}/seqNNNN/{lidar_360,livox_avia,radar_enhance_pcl}/<stem>.npy`, for
//! train also `ground_truth/<stem>.npy` (float64 (3,)) and `class/<stem>.npy` (int64 (1,)),
//! for val and test `DIR/{split}_timestamps.csv` (query rows) and `DIR/{split}_truth.csv`
//! (filled in). The settings are recorded in `DIR/mmuav_sim_config.json`, and the world each
//! split was drawn from in `DIR/<split>/world.json` ([`WorldRecord`]). With the camera on
//! (the default) every sequence also gets `Image/<stem>.png` ([`crate::render`]) and each
//! split `DIR/<split>/camera-truth.json`, the calibration the images were rendered with (the
//! simulator's truth: `mmuav train` and `mmuav run` must never read it). Every file is
//! written atomically; sequences are simulated and written in parallel (a sequence's frames
//! one after another on its worker).

use crate::config::SimConfig;
use crate::flight::FlightKind;
use crate::seed::Split;
use crate::sequence::{simulate_sequence, SimSequence};
use crate::SimError;
use mmuav_core::{Modality, UavType};
use mmuav_io::csv::ResultRow;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Name of the settings file written at the dataset root.
pub const CONFIG_FILE: &str = "mmuav_sim_config.json";

/// What was written for one sequence.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SequenceSummary {
    pub split: Split,
    pub name: String,
    pub uav: UavType,
    pub flight: FlightKind,
    pub lidar_360_frames: usize,
    pub avia_frames: usize,
    pub radar_frames: usize,
    pub truth_samples: usize,
    pub files: usize,
    /// Fraction of the ground-truth times at which some sensor has UAV returns nearby (see
    /// [`crate::observe`]).
    #[serde(default)]
    pub observed_fraction: f64,
    /// Flights drawn for the sequence (1: the first was kept).
    #[serde(default = "one")]
    pub flight_attempts: usize,
    /// Whether no drawn flight reached `min_observed_fraction` (the best was kept).
    #[serde(default)]
    pub observability_fallback: bool,
    /// Frames removed by dropouts (Mid-360, Avia, radar).
    #[serde(default)]
    pub dropped_frames: [usize; 3],
    /// The sequence's world: every knob's value ([`crate::worlds::KNOBS`]).
    #[serde(default)]
    pub world: std::collections::BTreeMap<String, f64>,
    /// Camera frames written (`Image/`).
    #[serde(default)]
    pub image_frames: usize,
    /// The site the sequence was recorded at ([`crate::render::site_of`]).
    #[serde(default)]
    pub site: usize,
}

fn one() -> usize {
    1
}

/// What was written.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DatasetSummary {
    /// Every sequence, in split order (train, val, test) then index order.
    pub sequences: Vec<SequenceSummary>,
    /// Files written, CSVs and the settings file included.
    pub files: usize,
}

pub(crate) fn io_err(path: &Path, source: std::io::Error) -> SimError {
    SimError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes one simulated sequence into `dir` (the `seqNNNN` folder). Labels are written for
/// splits that carry them. Stale modality folders from an earlier run are removed first.
pub fn write_sequence(seq: &SimSequence, dir: &Path, pad: bool) -> Result<usize, SimError> {
    let labelled = seq.split.has_labels();
    for m in [
        Modality::Lidar360,
        Modality::Avia,
        Modality::Radar,
        Modality::GroundTruth,
        Modality::Class,
    ] {
        let sub = dir.join(m.folder());
        if sub.exists() {
            std::fs::remove_dir_all(&sub).map_err(|e| io_err(&sub, e))?;
        }
    }
    let mut files = 0usize;
    for m in Modality::POINT_SENSORS {
        let sub = dir.join(m.folder());
        std::fs::create_dir_all(&sub).map_err(|e| io_err(&sub, e))?;
        for f in seq.frames(m) {
            let (data, shape) = f.to_array(pad, m == Modality::Radar);
            let path = sub.join(mmuav_io::stem_file_name(f.t, m.extension()));
            mmuav_io::npy::write_f64(&path, &data, &shape)?;
            files += 1;
        }
    }
    if labelled {
        let gt = dir.join(Modality::GroundTruth.folder());
        let cl = dir.join(Modality::Class.folder());
        for d in [&gt, &cl] {
            std::fs::create_dir_all(d).map_err(|e| io_err(d, e))?;
        }
        let class = [i64::from(seq.uav.index())];
        for s in &seq.truth {
            let p = s.value;
            let name = mmuav_io::stem_file_name(s.t, "npy");
            mmuav_io::npy::write_f64(&gt.join(&name), &[p.x, p.y, p.z], &[3])?;
            mmuav_io::npy::write_i64(&cl.join(&name), &class, &[1])?;
            files += 2;
        }
    }
    Ok(files)
}

/// The query and truth rows of one sequence.
fn csv_rows(seq: &SimSequence) -> (Vec<ResultRow>, Vec<ResultRow>) {
    seq.truth
        .iter()
        .map(|s| {
            (
                ResultRow {
                    sequence: seq.name.clone(),
                    t: s.t,
                    position: None,
                    class: None,
                },
                ResultRow {
                    sequence: seq.name.clone(),
                    t: s.t,
                    position: Some(s.value),
                    class: Some(seq.uav),
                },
            )
        })
        .unzip()
}

/// Name of the file in each split's folder that records the world it was drawn from.
pub const WORLD_FILE: &str = "world.json";

/// What `<split>/world.json` holds.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WorldRecord {
    /// The world's name and the ranges its sequences drew from (if any).
    pub world: crate::worlds::WorldSpec,
    /// Every knob's value in the dataset's configuration (before any ranges were drawn).
    pub values: std::collections::BTreeMap<String, f64>,
    /// Per sequence, every knob's value (differs from `values` only where ranges were drawn).
    pub sequences: std::collections::BTreeMap<String, std::collections::BTreeMap<String, f64>>,
}

/// Writes `<out>/<split>/world.json`; returns the files written (1).
fn write_world_file(
    cfg: &SimConfig,
    split: Split,
    done: &[(SequenceSummary, Vec<ResultRow>, Vec<ResultRow>)],
    out: &Path,
) -> Result<usize, SimError> {
    let record = WorldRecord {
        world: cfg.world.clone(),
        values: crate::worlds::values_of(cfg),
        sequences: done
            .iter()
            .filter(|d| d.0.split == split)
            .map(|d| (d.0.name.clone(), d.0.world.clone()))
            .collect(),
    };
    let path = out.join(split.name()).join(WORLD_FILE);
    let json = serde_json::to_vec_pretty(&record).map_err(|e| SimError::Json {
        path: path.clone(),
        source: e,
    })?;
    mmuav_io::atomic::write_bytes(&path, &json)?;
    Ok(1)
}

/// Writes `<split_dir>/camera-truth.json`, the calibration the split's images were rendered
/// with (removes a stale one when the camera is off); returns the files written.
fn write_camera_truth(
    cfg: &SimConfig,
    rig: &mmuav_camera::Rig,
    split_dir: &Path,
) -> Result<usize, SimError> {
    let path = split_dir.join(crate::render::CAMERA_TRUTH_FILE);
    if !cfg.camera.enabled {
        if path.exists() {
            std::fs::remove_file(&path).map_err(|e| io_err(&path, e))?;
        }
        return Ok(0);
    }
    mmuav_io::atomic::write_bytes(&path, rig.to_json().as_bytes())?;
    Ok(1)
}

/// A written sequence's summary, and its query and truth rows (empty for labelled splits).
type Done = (SequenceSummary, Vec<ResultRow>, Vec<ResultRow>);

/// Simulates sequence `index` of `split` and writes it (images through `rig`) under `out`.
fn simulate_and_write(
    cfg: &SimConfig,
    rig: &mmuav_camera::Rig,
    split: Split,
    index: usize,
    out: &Path,
) -> Result<Done, SimError> {
    let seq = simulate_sequence(cfg, split, index);
    let dir: PathBuf = out.join(split.name()).join(&seq.name);
    let images = crate::render::write_images(&seq, cfg, rig, &dir)?;
    let files = write_sequence(&seq, &dir, cfg.pad)? + images;
    let (q, t) = if split.has_labels() {
        (Vec::new(), Vec::new())
    } else {
        csv_rows(&seq)
    };
    let summary = SequenceSummary {
        split,
        name: seq.name.clone(),
        uav: seq.uav,
        flight: seq.flight,
        lidar_360_frames: seq.lidar_360.len(),
        avia_frames: seq.avia.len(),
        radar_frames: seq.radar.len(),
        truth_samples: seq.truth.len(),
        files,
        observed_fraction: seq.observed_fraction,
        flight_attempts: seq.flight_attempts,
        observability_fallback: seq.observability_fallback,
        dropped_frames: seq.dropped_frames,
        world: seq.world_values.clone(),
        image_frames: images,
        site: seq.site,
    };
    Ok((summary, q, t))
}

/// Simulates and writes the whole dataset under `out`. `on_sequence_done` is called with
/// `split/seqNNNN` after each sequence is on disk (from worker threads, in any order).
/// Byte-identical output for the same settings, whatever the thread count.
pub fn write_dataset(
    cfg: &SimConfig,
    out: &Path,
    on_sequence_done: &(dyn Fn(&str) + Sync),
) -> Result<DatasetSummary, SimError> {
    cfg.validate().map_err(SimError::Config)?;
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    let counts = [
        (Split::Train, cfg.train),
        (Split::Val, cfg.val),
        (Split::Test, cfg.test),
    ];
    let jobs: Vec<(Split, usize)> = counts
        .iter()
        .flat_map(|&(s, n)| (0..n).map(move |i| (s, i)))
        .collect();
    let rig = cfg.camera.rig();
    let done: Vec<Done> = jobs
        .par_iter()
        .map(|&(split, index)| {
            let done = simulate_and_write(cfg, &rig, split, index, out)?;
            on_sequence_done(&format!("{}/{}", split.name(), done.0.name));
            Ok(done)
        })
        .collect::<Result<_, SimError>>()?;

    let mut files: usize = done.iter().map(|d| d.0.files).sum();
    for &(split, n) in &counts {
        if split.has_labels() || n == 0 {
            continue;
        }
        let mut queries = Vec::new();
        let mut truth = Vec::new();
        for (s, q, t) in &done {
            if s.split == split {
                queries.extend(q.iter().cloned());
                truth.extend(t.iter().cloned());
            }
        }
        let qp = out.join(format!("{}_timestamps.csv", split.name()));
        mmuav_io::csv::write_results(&qp, &queries)?;
        let tp = out.join(format!("{}_truth.csv", split.name()));
        mmuav_io::csv::write_results(&tp, &truth)?;
        files += 2;
    }
    for &(split, n) in &counts {
        if n > 0 {
            files += write_world_file(cfg, split, &done, out)?;
            files += write_camera_truth(cfg, &rig, &out.join(split.name()))?;
        }
    }
    let cp = out.join(CONFIG_FILE);
    let json = serde_json::to_vec_pretty(cfg).map_err(|e| SimError::Json {
        path: cp.clone(),
        source: e,
    })?;
    mmuav_io::atomic::write_bytes(&cp, &json)?;
    files += 1;
    Ok(DatasetSummary {
        sequences: done.into_iter().map(|d| d.0).collect(),
        files,
    })
}
