//! Persistence helpers: atomic file writes, named-tensor safetensors files, JSON configs, and
//! the parameter sources a network's weights are built from (seeded random init for training,
//! a loaded file for inference).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use candle_core::{DType, Device, Tensor, Var};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{de::DeserializeOwned, Serialize};

use crate::error::{LearnError, Result};

static TMP_COUNTER: AtomicU64 = AtomicU64::new(0);

fn io_err(path: &Path, source: std::io::Error) -> LearnError {
    LearnError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A temporary sibling of `path` (same directory, so the final rename is atomic).
fn tmp_path(path: &Path) -> PathBuf {
    let n = TMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}-{n}", std::process::id()))
}

/// Writes through `write` into a temporary file next to `path`, then renames it over `path`.
fn write_atomic_with(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let tmp = tmp_path(path);
    let res = write(&tmp).and_then(|()| std::fs::rename(&tmp, path).map_err(|e| io_err(path, e)));
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// Writes `bytes` to `path` atomically (temporary file + rename).
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |tmp| {
        std::fs::write(tmp, bytes).map_err(|e| io_err(path, e))
    })
}

/// Saves a value as pretty JSON, atomically.
pub(crate) fn save_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_vec_pretty(value).map_err(|source| LearnError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    write_atomic(path, &text)
}

/// Loads a JSON value; errors name the file.
pub(crate) fn load_json<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
    serde_json::from_slice(&bytes).map_err(|source| LearnError::Json {
        path: path.to_path_buf(),
        source,
    })
}

/// Saves named tensors as a safetensors file, atomically.
pub(crate) fn save_tensors(path: &Path, tensors: &[(&str, &Tensor)]) -> Result<()> {
    let map: HashMap<String, Tensor> = tensors
        .iter()
        .map(|(n, t)| ((*n).to_string(), (*t).clone()))
        .collect();
    write_atomic_with(path, |tmp| {
        candle_core::safetensors::save(&map, tmp).map_err(|e| LearnError::Safetensors {
            path: path.to_path_buf(),
            msg: e.to_string(),
        })
    })
}

/// How a parameter is initialised when training starts.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Init {
    /// Uniform in ±1/sqrt(fan_in).
    FanIn(usize),
    /// All zeros.
    Zeros,
    /// LSTM gate bias, gate order `[i, f, o, g]`: 1 for the forget gate, 0 elsewhere.
    LstmBias(usize),
}

/// Where a network's parameters come from.
pub(crate) trait ParamSource {
    /// The parameter `name` of shape `shape`.
    fn param(&mut self, name: &str, shape: &[usize], init: Init) -> Result<Tensor>;
}

/// Fresh, trainable parameters drawn from a seeded RNG (never candle's thread RNG).
pub(crate) struct RandomSource<'a> {
    pub rng: &'a mut ChaCha8Rng,
    pub vars: Vec<Var>,
}

impl ParamSource for RandomSource<'_> {
    fn param(&mut self, _name: &str, shape: &[usize], init: Init) -> Result<Tensor> {
        let n: usize = shape.iter().product();
        let values: Vec<f32> = match init {
            Init::FanIn(fan_in) => {
                let a = 1.0 / (fan_in.max(1) as f32).sqrt();
                (0..n).map(|_| self.rng.random_range(-a..=a)).collect()
            }
            Init::Zeros => vec![0.0; n],
            Init::LstmBias(h) => (0..n)
                .map(|i| if (h..2 * h).contains(&i) { 1.0 } else { 0.0 })
                .collect(),
        };
        let t = Tensor::from_vec(values, shape, &Device::Cpu)?;
        let var = Var::from_tensor(&t)?;
        let out = var.as_tensor().clone();
        self.vars.push(var);
        Ok(out)
    }
}

/// Parameters read from a safetensors file, checked against the expected shapes.
pub(crate) struct FileSource {
    pub path: PathBuf,
    pub tensors: HashMap<String, Tensor>,
}

impl FileSource {
    /// Reads a safetensors file; errors name it.
    pub fn open(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
        let tensors = candle_core::safetensors::load_buffer(&bytes, &Device::Cpu).map_err(|e| {
            LearnError::Safetensors {
                path: path.to_path_buf(),
                msg: e.to_string(),
            }
        })?;
        Ok(Self {
            path: path.to_path_buf(),
            tensors,
        })
    }
}

impl ParamSource for FileSource {
    fn param(&mut self, name: &str, shape: &[usize], _init: Init) -> Result<Tensor> {
        let t = self
            .tensors
            .remove(name)
            .ok_or_else(|| LearnError::MissingTensor {
                path: self.path.clone(),
                name: name.to_string(),
            })?;
        if t.dims() != shape || t.dtype() != DType::F32 {
            return Err(LearnError::BadTensor {
                path: self.path.clone(),
                name: name.to_string(),
                found: t.dims().to_vec(),
                expected: shape.to_vec(),
            });
        }
        Ok(t)
    }
}
