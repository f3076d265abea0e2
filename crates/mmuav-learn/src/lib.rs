//! Learned parts of mmuav, in candle on the CPU: the attention-LSTM cluster classifier
//! ([`classifier`]), the PointNet-style centre regressor ([`centre`]) and the polynomial bias
//! model ([`bias`], plain least squares).
//!
//! Every model saves into a models directory (`classifier.safetensors` + `classifier.json`,
//! `centre.safetensors` + `centre.json`, `bias.json`) with atomic writes; loading errors name
//! the file. Training is deterministic: every random draw comes from a `ChaCha8Rng` seeded by
//! the training config, and training reports progress through a callback (the library never
//! prints).

pub mod bias;
pub mod centre;
pub mod classifier;
pub mod error;
pub mod nn;
mod store;

use std::path::Path;

pub use bias::{BiasModel, BIAS_CONFIG, N_MONOMIALS};
pub use centre::{
    CentreConfig, CentreNorm, CentreRegressor, CentreTrainConfig, CENTRE_CONFIG, CENTRE_WEIGHTS,
};
pub use classifier::{
    Augment, Classifier, ClassifierConfig, ClassifierTrainConfig, FeatureNorm, FeatureSet,
    CLASSIFIER_CONFIG, CLASSIFIER_WEIGHTS,
};
pub use error::{LearnError, Result};
pub use nn::{ClassMetrics, EpochReport, TrainEvent};

/// The models of a models directory; each is optional.
#[derive(Debug, Clone, Default)]
pub struct Models {
    pub classifier: Option<Classifier>,
    pub centre: Option<CentreRegressor>,
    pub bias: Option<BiasModel>,
}

impl Models {
    /// Loads whichever models `dir` holds. A model whose config file is absent is `None`; a
    /// model whose files are present but broken is an error naming the file.
    pub fn load(dir: &Path) -> Result<Self> {
        let classifier = if dir.join(CLASSIFIER_CONFIG).exists() {
            Some(Classifier::load(dir)?)
        } else {
            None
        };
        let centre = if dir.join(CENTRE_CONFIG).exists() {
            Some(CentreRegressor::load(dir)?)
        } else {
            None
        };
        let bias = if dir.join(BIAS_CONFIG).exists() {
            Some(BiasModel::load(dir)?)
        } else {
            None
        };
        Ok(Self {
            classifier,
            centre,
            bias,
        })
    }

    /// Saves the models present into `dir` (created if needed).
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|source| LearnError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        if let Some(c) = &self.classifier {
            c.save(dir)?;
        }
        if let Some(c) = &self.centre {
            c.save(dir)?;
        }
        if let Some(b) = &self.bias {
            b.save(dir)?;
        }
        Ok(())
    }
}
