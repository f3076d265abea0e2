//! The crate's error type: candle failures wrapped, and loading/saving errors that name the file.

use std::path::PathBuf;

/// Everything that can go wrong in training, inference, saving and loading.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// A tensor operation failed.
    #[error("candle: {0}")]
    Candle(#[from] candle_core::Error),
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A JSON config could not be parsed or written.
    #[error("{}: bad JSON: {source}", path.display())]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    /// A weights file is not valid safetensors.
    #[error("{}: bad safetensors file: {msg}", path.display())]
    Safetensors { path: PathBuf, msg: String },
    /// A weights file lacks a tensor the config asks for.
    #[error("{}: missing tensor {name:?}", path.display())]
    MissingTensor { path: PathBuf, name: String },
    /// A tensor in a weights file has the wrong shape or type for the config.
    #[error("{}: tensor {name:?} has shape {found:?}, expected {expected:?} (f32)", path.display())]
    BadTensor {
        path: PathBuf,
        name: String,
        found: Vec<usize>,
        expected: Vec<usize>,
    },
    /// A model file records other feature columns than this build computes.
    #[error("{}: {mismatch} (the model was trained on another feature layout: retrain it)", path.display())]
    Schema {
        path: PathBuf,
        mismatch: mmuav_core::features::SchemaMismatch,
    },
    /// A model file of another format version than this build reads.
    #[error("{}: {mismatch}", path.display())]
    Format {
        path: PathBuf,
        mismatch: mmuav_core::version::FormatMismatch,
    },
    /// A config (from JSON or from the caller) is inconsistent.
    #[error("invalid config: {0}")]
    Config(String),
    /// The training data cannot be used (empty, one class only, non-finite values).
    #[error("invalid training data: {0}")]
    Data(String),
    /// An input to inference cannot be used (an empty image, a target outside its image).
    #[error("invalid input: {0}")]
    Input(String),
    /// A PyTorch `.pth` file could not be read (the error names it).
    #[error(transparent)]
    Pth(#[from] crate::pth::PthError),
    /// The bias regression could not be solved.
    #[error("bias model: {0}")]
    Solve(String),
}

/// Result with [`LearnError`].
pub type Result<T> = std::result::Result<T, LearnError>;
