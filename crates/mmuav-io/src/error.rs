//! The error type of the data layer. Every variant names the file it is about.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a valid .npy file: {reason}")]
    NpyFormat { path: PathBuf, reason: String },
    #[error("{path}: unsupported .npy dtype {dtype} ({wanted})")]
    NpyDtype {
        path: PathBuf,
        dtype: String,
        wanted: &'static str,
    },
    #[error("{path}: wrong array shape {shape:?}: expected {expected}")]
    Shape {
        path: PathBuf,
        shape: Vec<u64>,
        expected: &'static str,
    },
    #[error("{path}: {reason}")]
    Value { path: PathBuf, reason: String },
    #[error("{path}: not a dataset, split or sequence folder: {reason}")]
    Layout { path: PathBuf, reason: String },
    #[error("{path}: not a regular file ({kind}); only regular files, or links to them, are read")]
    NotRegular { path: PathBuf, kind: &'static str },
    #[error("{path}: {size} bytes, over the limit of {cap} bytes for this kind of file")]
    TooLarge { path: PathBuf, size: u64, cap: u64 },
    /// An image frame that cannot be used: not a PNG or JPEG, truncated, corrupt, of the wrong
    /// size, grey, over the decoder's limits, or a crop that does not fit it.
    #[error("{path}: {reason}")]
    Image { path: PathBuf, reason: String },
    #[error("{path}, line {line}: {reason}")]
    Csv {
        path: PathBuf,
        line: u64,
        reason: String,
    },
}

impl IoError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        IoError::Io {
            path: path.into(),
            source,
        }
    }
}
