//! Errors of the camera layer; every one names the file or the parameter it is about.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a camera calibration file: {reason}")]
    Format { path: PathBuf, reason: String },
    #[error("camera calibration: {0}")]
    Invalid(String),
}
