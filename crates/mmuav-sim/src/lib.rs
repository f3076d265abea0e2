//! A simulator of the MMAUD rig with ground truth: scene, flights, clutter, Mid-360, Avia,
//! radar and the fisheye camera's images. It is the project's source of labelled data and writes the exact dataset layout
//! (see `shared/docs/mmaud-format.md`).
//!
//! - [`simulate_sequence`] builds one sequence in memory ([`SimSequence`]);
//! - [`write_dataset`] simulates and writes `DIR/{train,val,test}/seqNNNN/...` plus the
//!   val/test query and truth CSVs.
//!
//! Everything is deterministic in ([`SimConfig`], split, index): each sequence, component and
//! frame draws from its own `ChaCha8Rng` (see [`seed`]), so results do not depend on how many
//! sequences are generated or on the thread count.
//!
//! Sequences are drawn to be observable, like MMAUD's (recorded with the rig set up to watch
//! the UAV): a flight that leaves the UAV unseen for most of the sequence is redrawn (see
//! [`SimConfig::min_observed_fraction`] and [`observe`]); stretches out of view remain.
//!
//! Modules: [`config`] (settings), [`seed`] (seeding and splits), [`clock`] (sensor clocks),
//! [`scene`] (static world and ray casting), [`flight`] (UAV trajectories), [`actors`]
//! (walkers, cars, birds), [`world`] (one sequence's world, lidar bias), [`sensors`] (one
//! module per sensor), [`observe`] (how well the UAV is observed), [`sequence`] (in-memory
//! sequences), [`worlds`] (named worlds and world ranges), [`writer`] (the dataset on disk),
//! [`render`] (the fisheye camera's images).

pub mod actors;
pub mod clock;
pub mod config;
pub mod fixtures;
pub mod flight;
pub mod observe;
pub mod render;
pub mod scene;
pub mod seed;
pub mod sensors;
pub mod sequence;
pub mod world;
pub mod worlds;
pub mod writer;

pub use config::{CameraSimConfig, ClutterConfig, FlightProfile, RadarConfig, SimConfig};
pub use flight::{FlightKind, Trajectory};
pub use observe::observed_fraction;
pub use seed::Split;
pub use sensors::Frame;
pub use sequence::{
    plan_sequence, sensor_models, sequence_name, simulate_sequence, SequencePlan, SimSequence,
};
pub use world::{lidar_bias, World};
pub use worlds::{Preset, WorldRanges, WorldSpec};
pub use writer::{write_dataset, write_sequence, DatasetSummary, SequenceSummary};

use std::path::PathBuf;

/// Why the simulator could not write a dataset.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("invalid simulator settings: {0}")]
    Config(String),
    #[error(transparent)]
    Write(#[from] mmuav_io::IoError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: cannot encode the image: {source}")]
    Image {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    #[error("{path}: {source}")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
}
