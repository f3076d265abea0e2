//! The MMAUD dataset layer: sequence folders, npy point clouds, image frames, labels, the
//! query, truth and submission CSVs, statistics, and atomic writes.
//!
//! Layout (see `docs/mmaud-format.md` in the shared folder): a dataset root holds split folders
//! (`train/`, `val/`, `test/`), a split holds sequence folders (`seq0001/`), and a sequence holds
//! one folder per modality with one file per sensor message named by its timestamp.

pub mod atomic;
pub mod csv;
pub mod dataset;
pub mod error;
pub mod file;
pub mod image;
pub mod npy;
pub mod stats;

pub use dataset::{Dataset, DatasetKind, FrameRef, Sequence, SequenceFolder, Skip, Stream};
pub use error::IoError;
pub use npy::{CloudNotes, PointCloud};

use mmuav_core::Timestamp;

/// The file name of one message: `<seconds>.<6 decimals>.<ext>`.
pub fn stem_file_name(t: Timestamp, ext: &str) -> String {
    format!("{t}.{ext}")
}
