//! The 3-D pose pipeline end to end, as the report describes it and then better: detection
//! ([`mmuav_detect`]), learned scoring and centre correction ([`mmuav_learn`]), tracking
//! ([`mmuav_track`]), completion and smoothing ([`mmuav_smooth`]); training of every learned
//! part and the submission rows.
//!
//! - [`config`]: the methods (`seed`, `report`, `full`), the stages between them, and every tuned value;
//! - [`ablation`]: the ablation ladder from `seed` through `report` to `full`, run and scored on a split;
//! - [`seed`]: the public code's pose method, step by step;
//! - [`sensors`]: one sequence's point clouds, loaded;
//! - [`stage`]: candidates → scored, centre-corrected [`mmuav_core::Detection`]s;
//! - [`train`]: training data from ground truth, and training;
//! - [`run`]: one sequence from sensors to positions at the query times (detect and score, then
//!   track and finish);
//! - [`models`]: the models directory, and the default models shipped in the repository;
//! - [`oracle`]: a step's answer with the true association instead of the classifier's;
//! - [`metrics`]: detection precision and recall, and the association's per-sequence figures;
//! - [`label`], [`query`]: truth at any time, and the times to answer.

pub mod ablation;
pub mod config;
pub mod error;
pub mod label;
pub mod metrics;
pub mod models;
pub mod oracle;
pub mod query;
pub mod run;
pub mod seed;
pub mod sensors;
pub mod stage;
pub mod train;
pub mod uavtype;
pub mod vision;

pub use config::{Finish, Method, PipelineConfig};
pub use error::PipelineError;
pub use models::PipelineModels;
pub use run::{run_sequence, SequenceResult};
