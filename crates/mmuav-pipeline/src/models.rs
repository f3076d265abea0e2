//! The models directory: the full method's models in `DIR/full/`, the original method's in
//! `DIR/original/` (they were trained on the original clustering's clusters), and the UAV-type
//! model in `DIR/uav_type.json`. The default models, trained on simulated data, are shipped in
//! the repository's `models/default/` (see the README for the command that reproduces them).

use std::path::{Path, PathBuf};

use mmuav_learn::Models;

use crate::uavtype::TypeModel;
use crate::PipelineError;

pub const TYPE_MODEL: &str = "uav_type.json";

#[derive(Debug, Clone, Default)]
pub struct PipelineModels {
    pub full: Models,
    pub original: Models,
    pub uav_type: TypeModel,
}

/// Where the shipped default models live in the source tree.
pub fn default_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/default")
}

impl PipelineModels {
    pub fn load(dir: &Path) -> Result<Self, PipelineError> {
        if !dir.is_dir() {
            return Err(PipelineError::Data(format!(
                "{}: no models folder (train one with `mmuav train`)",
                dir.display()
            )));
        }
        let full = Models::load(&dir.join("full"))?;
        let original = Models::load(&dir.join("original"))?;
        let p = dir.join(TYPE_MODEL);
        let uav_type = if p.exists() {
            let text = std::fs::read_to_string(&p)
                .map_err(|e| PipelineError::Data(format!("{}: {e}", p.display())))?;
            serde_json::from_str(&text).map_err(|e| {
                PipelineError::Data(format!("{}: not a UAV-type model: {e}", p.display()))
            })?
        } else {
            TypeModel::default()
        };
        Ok(Self {
            full,
            original,
            uav_type,
        })
    }

    pub fn save(&self, dir: &Path) -> Result<(), PipelineError> {
        self.full.save(&dir.join("full"))?;
        self.original.save(&dir.join("original"))?;
        let text = serde_json::to_string_pretty(&self.uav_type)
            .map_err(|e| PipelineError::Data(e.to_string()))?;
        mmuav_io::atomic::write_bytes(&dir.join(TYPE_MODEL), text.as_bytes())?;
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
