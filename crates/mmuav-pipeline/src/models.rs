//! The models directory: the full method's models in `DIR/full/`, the report method's in
//! `DIR/original/` (its name from before the method was renamed; they were trained on the
//! report's window clusters), and the UAV-type
//! model in `DIR/uav_type.json`, the type stage's (cameras, crop classifier, vote) in
//! `DIR/vision/`, the seed method's LSTM in `DIR/seed/lstm.safetensors`.
//!
//! The default models, trained on simulated data (see the README for the command that
//! reproduces them), live in the repository's `models/default/`; its seed LSTM is the public
//! code's shipped `lstm_model.pth` (MIT, `models/seed-weights-LICENSE`), converted to
//! safetensors under the same tensor names (`mmuav-learn`'s `seed_convert` example; the bytes
//! equal `../shared/data/seed-reference/lstm_model.safetensors`). They are embedded in the
//! binary ([`DEFAULT_FILES`], [`PipelineModels::embedded`]): an installed `mmuav` needs no
//! source tree. A folder on disk and the embedded files load through the same code
//! ([`PipelineModels::read_from`] over a [`ModelSource`]).

use std::path::{Path, PathBuf};

use mmuav_learn::{DirSource, MemorySource, ModelSource, Models, SubSource};

use crate::uavtype::TypeModel;
use crate::PipelineError;

pub const TYPE_MODEL: &str = "uav_type.json";

/// The format version of `uav_type.json` this build writes and reads. Files from before it
/// was recorded (no `"format"`) are read as this version: their layout is the same.
pub const TYPE_MODEL_FORMAT: u32 = 1;

#[derive(serde::Serialize)]
struct Versioned<'a, T> {
    format: u32,
    #[serde(flatten)]
    inner: &'a T,
}

/// `value` as pretty JSON with `"format": format` first.
pub(crate) fn versioned_json<T: serde::Serialize>(
    value: &T,
    format: u32,
) -> Result<String, serde_json::Error> {
    serde_json::to_string_pretty(&Versioned {
        format,
        inner: value,
    })
}

/// Parses a model file written by [`versioned_json`]: one that records another format version
/// than `reads` is refused, naming both; one without `"format"` is read as `reads`.
pub(crate) fn parse_versioned<T: serde::de::DeserializeOwned>(
    blob: &mmuav_learn::Blob,
    what: &'static str,
    reads: u32,
) -> Result<T, PipelineError> {
    #[derive(serde::Deserialize)]
    struct Header {
        format: Option<u64>,
    }
    let bad = |e: serde_json::Error| {
        PipelineError::Data(format!("{}: not a {what} file: {e}", blob.path.display()))
    };
    let header: Header = serde_json::from_slice(&blob.bytes).map_err(bad)?;
    mmuav_core::version::check(what, header.format.unwrap_or(reads.into()), reads.into())
        .map_err(|m| PipelineError::Data(format!("{}: {m}", blob.path.display())))?;
    serde_json::from_slice(&blob.bytes).map_err(bad)
}

/// `(name, bytes of models/default/name)`.
macro_rules! embed {
    ($name:literal) => {
        (
            $name,
            include_bytes!(concat!("../../../models/default/", $name)),
        )
    };
}
/// The files of `models/default/`, embedded at build time: `(path relative to the folder,
/// bytes)`.
pub const DEFAULT_FILES: &[(&str, &[u8])] = &[
    embed!("full/bias.json"),
    embed!("full/centre.json"),
    embed!("full/centre.safetensors"),
    embed!("full/classifier.json"),
    embed!("full/classifier.safetensors"),
    embed!("full/judge.json"),
    embed!("original/bias.json"),
    embed!("original/centre.json"),
    embed!("original/centre.safetensors"),
    embed!("original/classifier.json"),
    embed!("original/classifier.safetensors"),
    embed!("seed/lstm.safetensors"),
    embed!("uav_type.json"),
];

/// What errors about the embedded files call their folder.
const EMBEDDED_ORIGIN: &str = "<built-in>/models/default";

#[derive(Debug, Clone, Default)]
pub struct PipelineModels {
    pub full: Models,
    pub original: Models,
    pub uav_type: TypeModel,
    /// The type stage's models ([`crate::vision`]), from `DIR/vision/`.
    pub vision: Option<crate::vision::VisionModels>,
    /// The seed method's LSTM ([`crate::seed`]), from `DIR/seed/lstm.safetensors` (PyTorch's
    /// tensor names, so the file also loads in PyTorch).
    pub seed: Option<mmuav_learn::SeedLstm>,
}

/// Where a models folder keeps the seed method's LSTM.
pub const SEED_WEIGHTS: &str = "seed/lstm.safetensors";

/// Where the default models live in the source tree (what [`DEFAULT_FILES`] embeds). Only
/// meaningful inside the source tree (tests, retraining); a binary uses
/// [`PipelineModels::embedded`].
pub fn default_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/default")
}

impl PipelineModels {
    /// The models of a models folder on disk. A folder without a seed LSTM (trained before
    /// there was one, or with `--seed-epochs 0`) takes the built-in one, the public code's
    /// shipped weights, so that `--method seed` and the ablation run with any models folder.
    pub fn load(dir: &Path) -> Result<Self, PipelineError> {
        if !dir.is_dir() {
            return Err(PipelineError::Data(format!(
                "{}: no models folder (train one with `mmuav train`)",
                dir.display()
            )));
        }
        let mut m = Self::read_from(&DirSource(dir))?;
        if m.seed.is_none() {
            m.seed = Self::built_in_seed()?;
        }
        Ok(m)
    }

    /// The built-in seed LSTM (the public code's shipped weights).
    pub fn built_in_seed() -> Result<Option<mmuav_learn::SeedLstm>, PipelineError> {
        let source = MemorySource {
            origin: Path::new(EMBEDDED_ORIGIN),
            files: DEFAULT_FILES,
        };
        Ok(source
            .read(SEED_WEIGHTS)?
            .map(|blob| mmuav_learn::SeedLstm::from_safetensors(&blob.bytes, &blob.path))
            .transpose()?)
    }

    /// The default models embedded in the binary.
    pub fn embedded() -> Result<Self, PipelineError> {
        Self::read_from(&MemorySource {
            origin: Path::new(EMBEDDED_ORIGIN),
            files: DEFAULT_FILES,
        })
    }

    /// The models of any [`ModelSource`] laid out as a models folder.
    pub fn read_from(source: &dyn ModelSource) -> Result<Self, PipelineError> {
        let set = |folder| {
            Models::read_from(&SubSource {
                inner: source,
                folder,
            })
        };
        let full = set("full")?;
        let original = set("original")?;
        // A judge fitted on other evidence columns than this build's is refused, naming it.
        for (folder, m) in [("full", &full), ("original", &original)] {
            if let Some(j) = &m.judge {
                j.check_features(&mmuav_track::evidence::TRACK_FEATURES)
                    .map_err(|e| {
                        let path = source
                            .read(&format!("{folder}/{}", mmuav_learn::JUDGE_CONFIG))
                            .ok()
                            .flatten()
                            .map_or_else(
                                || format!("{folder}/{}", mmuav_learn::JUDGE_CONFIG),
                                |b| b.path.display().to_string(),
                            );
                        PipelineError::Data(format!("{path}: {e}"))
                    })?;
            }
        }
        let uav_type = match source.read(TYPE_MODEL)? {
            Some(blob) => parse_versioned(&blob, "UAV-type model", TYPE_MODEL_FORMAT)?,
            None => TypeModel::default(),
        };
        let vision = crate::vision::read_from(&SubSource {
            inner: source,
            folder: "vision",
        })?;
        let seed = source
            .read(SEED_WEIGHTS)?
            .map(|blob| mmuav_learn::SeedLstm::from_safetensors(&blob.bytes, &blob.path))
            .transpose()?;
        Ok(Self {
            full,
            original,
            uav_type,
            vision,
            seed,
        })
    }

    pub fn save(&self, dir: &Path) -> Result<(), PipelineError> {
        self.full.save(&dir.join("full"))?;
        self.original.save(&dir.join("original"))?;
        let text = versioned_json(&self.uav_type, TYPE_MODEL_FORMAT)
            .map_err(|e| PipelineError::Data(e.to_string()))?;
        mmuav_io::atomic::write_bytes(&dir.join(TYPE_MODEL), text.as_bytes())?;
        if let Some(v) = &self.vision {
            crate::vision::save(v, &dir.join("vision"))?;
        }
        if let Some(s) = &self.seed {
            let path = dir.join(SEED_WEIGHTS);
            if let Some(parent) = path.parent() {
                std::fs::create_dir_all(parent).map_err(|e| {
                    PipelineError::Data(format!("{}: cannot create: {e}", parent.display()))
                })?;
            }
            s.save(&path)?;
        }
        Ok(())
    }

    /// The model set a configuration uses.
    pub fn for_config(&self, cfg: &crate::PipelineConfig) -> &Models {
        if cfg.uses_original_models() {
            &self.original
        } else {
            &self.full
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every file below `dir`, as a `/`-separated path relative to it.
    fn files_below(dir: &Path, rel: &str, out: &mut Vec<String>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let entry = entry.unwrap();
            let name = entry.file_name().into_string().unwrap();
            let rel = if rel.is_empty() {
                name
            } else {
                format!("{rel}/{name}")
            };
            if entry.file_type().unwrap().is_dir() {
                files_below(&entry.path(), &rel, out);
            } else {
                out.push(rel);
            }
        }
    }

    #[test]
    fn embedded_files_equal_the_folder_byte_for_byte() {
        let dir = default_dir();
        let mut on_disk = Vec::new();
        files_below(&dir, "", &mut on_disk);
        on_disk.sort();
        let mut embedded: Vec<String> = DEFAULT_FILES.iter().map(|(n, _)| n.to_string()).collect();
        embedded.sort();
        assert_eq!(
            embedded, on_disk,
            "models/default and DEFAULT_FILES list other files"
        );
        for (name, bytes) in DEFAULT_FILES {
            let disk = std::fs::read(dir.join(name)).unwrap();
            assert!(
                disk == *bytes,
                "{name}: the embedded copy differs from the file"
            );
        }
    }

    #[test]
    fn embedded_models_load_like_the_folder() {
        let mem = PipelineModels::embedded().unwrap();
        let disk = PipelineModels::load(&default_dir()).unwrap();
        for (m, d) in [(&mem.full, &disk.full), (&mem.original, &disk.original)] {
            let (mc, dc) = (
                m.classifier.as_ref().unwrap(),
                d.classifier.as_ref().unwrap(),
            );
            assert_eq!(mc.config(), dc.config());
            assert_eq!(mc.norm(), dc.norm());
            assert_eq!(mc.weights().names(), dc.weights().names());
            assert_eq!(
                m.centre.as_ref().unwrap().norm(),
                d.centre.as_ref().unwrap().norm()
            );
            assert_eq!(m.bias, d.bias);
        }
        assert_eq!(
            serde_json::to_string(&mem.uav_type).unwrap(),
            serde_json::to_string(&disk.uav_type).unwrap()
        );
    }

    #[test]
    fn saving_the_embedded_models_writes_the_same_bytes() {
        let out = tempfile::tempdir().unwrap();
        PipelineModels::embedded()
            .unwrap()
            .save(out.path())
            .unwrap();
        for (name, bytes) in DEFAULT_FILES {
            let saved = std::fs::read(out.path().join(name)).unwrap();
            assert!(saved == *bytes, "{name}: saved again, it differs");
        }
    }

    #[test]
    fn errors_name_the_embedded_file() {
        let broken: Vec<(&str, &[u8])> = DEFAULT_FILES
            .iter()
            .map(|&(n, b)| {
                (
                    n,
                    if n == "full/centre.json" {
                        &b"{"[..]
                    } else {
                        b
                    },
                )
            })
            .collect();
        let e = PipelineModels::read_from(&MemorySource {
            origin: Path::new(EMBEDDED_ORIGIN),
            files: &broken,
        })
        .unwrap_err();
        assert!(
            e.to_string()
                .contains("<built-in>/models/default/full/centre.json"),
            "{e}"
        );
    }
}
