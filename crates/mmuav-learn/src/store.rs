//! Persistence helpers: atomic file writes (through `mmuav_core::atomic`), named-tensor safetensors files, JSON, and the
//! [`ModelSource`]s a model set is read from: a folder on disk ([`DirSource`]) or files held
//! in memory ([`MemorySource`], e.g. embedded in a binary). Both hand the loaders [`Blob`]s,
//! the bytes of one file with the path that errors name, so loading has one code path.

use std::borrow::Cow;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::Tensor;
use serde::{de::DeserializeOwned, Serialize};

use crate::error::{LearnError, Result};

fn io_err(path: &Path, source: std::io::Error) -> LearnError {
    LearnError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes `bytes` to `path` atomically ([`mmuav_core::atomic`]).
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    mmuav_core::atomic::write_bytes(path, bytes).map_err(|e| io_err(path, e))
}

/// Saves a value as pretty JSON, atomically.
pub(crate) fn save_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_vec_pretty(value).map_err(|source| LearnError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    write_atomic(path, &text)
}

/// Parses a JSON blob; errors name its file.
pub(crate) fn parse_json<T: DeserializeOwned>(blob: &Blob) -> Result<T> {
    serde_json::from_slice(&blob.bytes).map_err(|source| LearnError::Json {
        path: blob.path.clone(),
        source,
    })
}

/// Saves named tensors as a safetensors file, atomically.
pub(crate) fn save_tensors(path: &Path, tensors: &[(&str, &Tensor)]) -> Result<()> {
    let map: HashMap<String, Tensor> = tensors
        .iter()
        .map(|(n, t)| ((*n).to_string(), (*t).clone()))
        .collect();
    mmuav_core::atomic::replace_with(
        path,
        |tmp| {
            candle_core::safetensors::save(&map, tmp).map_err(|e| LearnError::Safetensors {
                path: path.to_path_buf(),
                msg: e.to_string(),
            })
        },
        |e| io_err(path, e),
    )
}

/// The bytes of one model file, and the path that errors about it name.
#[derive(Debug, Clone)]
pub struct Blob<'a> {
    pub path: PathBuf,
    pub bytes: Cow<'a, [u8]>,
}

impl Blob<'static> {
    /// Reads a file from disk; errors name it.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            bytes: Cow::Owned(bytes),
        })
    }
}

/// Where the files of a model set come from. Names are relative, `/`-separated
/// (`"classifier.json"`, `"full/centre.json"`).
pub trait ModelSource {
    /// The file `name`, or `None` when the set has no such file.
    fn read(&self, name: &str) -> Result<Option<Blob<'_>>>;

    /// The file `name`, which must exist (else a not-found error naming it).
    fn require(&self, name: &str) -> Result<Blob<'_>> {
        self.read(name)?.ok_or_else(|| LearnError::Io {
            path: self.path(name),
            source: std::io::ErrorKind::NotFound.into(),
        })
    }

    /// How errors name the file `name`.
    fn path(&self, name: &str) -> PathBuf;
}

/// A model set in a folder on disk.
#[derive(Debug, Clone, Copy)]
pub struct DirSource<'a>(pub &'a Path);

impl ModelSource for DirSource<'_> {
    fn read(&self, name: &str) -> Result<Option<Blob<'_>>> {
        let path = self.path(name);
        match std::fs::read(&path) {
            Ok(bytes) => Ok(Some(Blob {
                path,
                bytes: Cow::Owned(bytes),
            })),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(io_err(&path, e)),
        }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

/// A model set held in memory: `(relative name, bytes)` pairs; `origin` is the folder errors
/// name (for embedded files, where they were embedded from).
#[derive(Debug, Clone, Copy)]
pub struct MemorySource<'a> {
    pub origin: &'a Path,
    pub files: &'a [(&'a str, &'a [u8])],
}

impl ModelSource for MemorySource<'_> {
    fn read(&self, name: &str) -> Result<Option<Blob<'_>>> {
        Ok(self
            .files
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, bytes)| Blob {
                path: self.path(name),
                bytes: Cow::Borrowed(*bytes),
            }))
    }

    fn path(&self, name: &str) -> PathBuf {
        self.origin.join(name)
    }
}

/// The files of `inner` under the folder `folder`.
#[derive(Clone, Copy)]
pub struct SubSource<'a> {
    pub inner: &'a dyn ModelSource,
    pub folder: &'a str,
}

impl ModelSource for SubSource<'_> {
    fn read(&self, name: &str) -> Result<Option<Blob<'_>>> {
        self.inner.read(&format!("{}/{name}", self.folder))
    }

    fn path(&self, name: &str) -> PathBuf {
        self.inner.path(&format!("{}/{name}", self.folder))
    }
}
