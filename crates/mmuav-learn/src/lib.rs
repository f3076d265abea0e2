//! Learned parts of mmuav, in candle on the CPU: the attention-LSTM cluster classifier
//! ([`classifier`]), the PointNet-style centre regressor ([`centre`]), the polynomial bias
//! model ([`bias`], plain least squares), and the image networks ([`vision`]): the UAV-type
//! classifier of region-of-interest crops and the UAV spotter of fisheye views.
//!
//! The networks share their scaffolding: layers ([`nn`]) built from a named parameter store
//! ([`params`]), one training loop ([`train`]), and one model-file format ([`model`]:
//! safetensors + JSON with the feature schema, checked on load). A new network implements
//! [`Network`] and an objective, and gets training, saving and loading from these.
//!
//! Every model saves into a models directory (`classifier.safetensors` + `classifier.json`,
//! `centre.safetensors` + `centre.json`, `bias.json`, `crop-classifier.safetensors` +
//! `crop-classifier.json`, `spotter.safetensors` + `spotter.json`, the track judge's
//! `judge.json`) with atomic writes, and loads from a
//! folder or from bytes in memory ([`ModelSource`]); loading errors name the file. Training is
//! deterministic: every random draw comes from a `ChaCha8Rng` seeded by the training schedule,
//! and training reports progress through a callback (the library never prints).
//!
//! [`pth`] reads PyTorch `.pth` state_dicts (the legacy stream and the zip format) into
//! row-major f32 tensors, for importing weights trained in PyTorch.

pub mod bias;
pub mod centre;
pub mod classifier;
pub mod error;
pub mod judge;
pub mod model;
pub mod nn;
pub mod params;
pub mod pth;
pub mod seed;
pub mod seed_train;
mod store;
pub mod train;
pub mod vision;

pub use bias::{BiasModel, BIAS_CONFIG, N_MONOMIALS};
pub use centre::{
    CentreConfig, CentreNet, CentreNorm, CentreRegressor, CentreTrainConfig, CENTRE_CONFIG,
    CENTRE_WEIGHTS,
};
pub use classifier::{
    Augment, Classifier, ClassifierConfig, ClassifierNet, ClassifierTrainConfig, FeatureNorm,
    FeatureSet, CLASSIFIER_CONFIG, CLASSIFIER_WEIGHTS,
};
pub use error::{LearnError, Result};
pub use judge::{TrackJudge, JUDGE_CONFIG};
pub use model::{Network, Trained, MODEL_FORMAT};
pub use seed::SeedLstm;
pub use seed_train::{fit_seed_lstm, SeedSample, SeedTrainConfig, SeedTrainReport};
pub use store::{Blob, DirSource, MemorySource, ModelSource, SubSource};
pub use train::{ClassMetrics, EpochReport, Schedule, TrainEvent};
pub use vision::{CropClassifier, Spotter};

use std::path::Path;

/// The models of a models directory; each is optional.
#[derive(Debug, Clone, Default)]
pub struct Models {
    pub classifier: Option<Classifier>,
    pub centre: Option<CentreRegressor>,
    pub bias: Option<BiasModel>,
    /// The UAV-type classifier of image crops ([`vision::crops`]).
    pub crop_classifier: Option<CropClassifier>,
    /// The UAV spotter of fisheye views ([`vision::spotter`]).
    pub spotter: Option<Spotter>,
    /// The track judge ([`judge`]): which whole track is the UAV.
    pub judge: Option<TrackJudge>,
}

impl Models {
    /// Loads whichever models `dir` holds. A model whose config file is absent is `None`; a
    /// model whose files are present but broken is an error naming the file.
    pub fn load(dir: &Path) -> Result<Self> {
        Self::read_from(&DirSource(dir))
    }

    /// [`Models::load`] from any [`ModelSource`] (a folder, files in memory).
    pub fn read_from(source: &dyn ModelSource) -> Result<Self> {
        Ok(Self {
            classifier: Classifier::read_from(source)?,
            centre: CentreRegressor::read_from(source)?,
            bias: BiasModel::read_from(source)?,
            crop_classifier: CropClassifier::read_from(source)?,
            spotter: Spotter::read_from(source)?,
            judge: TrackJudge::read_from(source)?,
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
        if let Some(c) = &self.crop_classifier {
            c.save(dir)?;
        }
        if let Some(s) = &self.spotter {
            s.save(dir)?;
        }
        if let Some(j) = &self.judge {
            j.save(dir)?;
        }
        Ok(())
    }
}
