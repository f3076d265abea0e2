//! A learned network with its architecture, input normalisation and weights ([`Trained`]),
//! saved as two files: `NAME.safetensors` (the named weights) and `NAME.json`:
//!
//! ```json
//! { "format": 2,
//!   "schema": { "version": 1, "columns": ["mean_x", "mean_y", ...] },
//!   "config": { ... }, "norm": { ... } }
//! ```
//!
//! `schema` is the [`FeatureSchema`] of the feature columns the model reads; loading checks it
//! against this build's and fails, naming the file and the first differing column, where they
//! differ. Every load (a folder, given files, bytes in memory) goes through
//! [`Trained::from_blobs`].

use std::fmt::Debug;
use std::path::Path;

use mmuav_core::features::FeatureSchema;
use serde::{de::DeserializeOwned, Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::params::{Params, Weights};
use crate::store::{parse_json, save_json, Blob, ModelSource};

/// Version of the model JSON files (2: with the feature schema).
pub const MODEL_FORMAT: u32 = 2;

/// A network architecture that the training scaffold and the model files serve.
pub trait Network: Sized + Debug + Clone {
    /// Architecture (layer sizes, options).
    type Config: Debug + Clone + PartialEq + Serialize + DeserializeOwned;
    /// Input/output scaling learnt from the training set.
    type Norm: Debug + Clone + PartialEq + Serialize + DeserializeOwned;
    /// File names in a models directory.
    const WEIGHTS: &'static str;
    const CONFIG: &'static str;

    /// The feature columns the network reads under `config`, in order.
    fn schema(config: &Self::Config) -> FeatureSchema;

    /// What is wrong with a config and norm read from a file, if anything.
    fn check(config: &Self::Config, norm: &Self::Norm) -> std::result::Result<(), String>;

    /// The network's layers, from fresh or stored parameters.
    fn build(config: &Self::Config, params: &mut Params) -> Result<Self>;
}

/// A config error unless every one of `sizes` (layer widths, counts) is positive.
pub(crate) fn positive_sizes(what: &str, sizes: &[usize]) -> Result<()> {
    if sizes.contains(&0) {
        return Err(LearnError::Config(format!("{what} must be positive")));
    }
    Ok(())
}

/// A trained network: the classifier ([`crate::Classifier`]) and the centre regressor
/// ([`crate::CentreRegressor`]) are this for their [`Network`]s.
#[derive(Debug, Clone)]
pub struct Trained<N: Network> {
    pub(crate) config: N::Config,
    pub(crate) norm: N::Norm,
    pub(crate) net: N,
    weights: Weights,
}

#[derive(Deserialize)]
struct Header {
    // Wider than the written field, so that any number a file records is reported as a version.
    format: u64,
}

#[derive(Serialize, Deserialize)]
struct ModelFile<C, M> {
    format: u32,
    schema: FeatureSchema,
    config: C,
    norm: M,
}

impl<N: Network> Trained<N> {
    pub(crate) fn new(config: N::Config, norm: N::Norm, (net, weights): (N, Weights)) -> Self {
        Self {
            config,
            norm,
            net,
            weights,
        }
    }

    pub fn config(&self) -> &N::Config {
        &self.config
    }

    pub fn norm(&self) -> &N::Norm {
        &self.norm
    }

    /// The named weights.
    pub fn weights(&self) -> &Weights {
        &self.weights
    }

    /// Writes `N::WEIGHTS` and `N::CONFIG` into `dir` (atomically each).
    pub fn save(&self, dir: &Path) -> Result<()> {
        self.save_files(&dir.join(N::WEIGHTS), &dir.join(N::CONFIG))
    }

    /// Writes the weights and the config to the given files.
    pub fn save_files(&self, weights: &Path, config: &Path) -> Result<()> {
        self.weights.save(weights)?;
        save_json(
            config,
            &ModelFile {
                format: MODEL_FORMAT,
                schema: N::schema(&self.config),
                config: &self.config,
                norm: &self.norm,
            },
        )
    }

    /// Loads the model saved by [`Trained::save`] in `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        Self::load_files(&dir.join(N::WEIGHTS), &dir.join(N::CONFIG))
    }

    /// Loads a model from its weights and config files; errors name the file at fault.
    pub fn load_files(weights: &Path, config: &Path) -> Result<Self> {
        let config = Blob::read(config)?;
        Self::from_blobs(&Blob::read(weights)?, &config)
    }

    /// The model of a [`ModelSource`], `None` where it has no `N::CONFIG`.
    pub fn read_from(source: &dyn ModelSource) -> Result<Option<Self>> {
        let Some(config) = source.read(N::CONFIG)? else {
            return Ok(None);
        };
        let weights = source.require(N::WEIGHTS)?;
        Self::from_blobs(&weights, &config).map(Some)
    }

    /// A model from the bytes of its two files (the one loading path underneath the others).
    pub fn from_blobs(weights: &Blob, config: &Blob) -> Result<Self> {
        let bad = |msg: String| LearnError::Config(format!("{}: {msg}", config.path.display()));
        let header: Header = parse_json(config)?;
        mmuav_core::version::check("model", header.format, MODEL_FORMAT.into()).map_err(
            |mismatch| LearnError::Format {
                path: config.path.clone(),
                mismatch,
            },
        )?;
        let file: ModelFile<N::Config, N::Norm> = parse_json(config)?;
        file.schema
            .check(&N::schema(&file.config))
            .map_err(|mismatch| LearnError::Schema {
                path: config.path.clone(),
                mismatch,
            })?;
        N::check(&file.config, &file.norm).map_err(bad)?;
        let stored = Weights::from_blob(weights)?;
        let mut params = Params::stored(&stored);
        let net = N::build(&file.config, &mut params)?;
        Ok(Self::new(
            file.config,
            file.norm,
            (net, params.into_weights(&weights.path)),
        ))
    }
}
