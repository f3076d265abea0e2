//! Dynamic point analysis: window accumulation, background suppression, DBSCAN clustering and
//! the per-frame feature sequences of each cluster (the report's "dynamic point analysis").
//!
//! * [`background`]: static-background and ground model of a sequence (or history).
//! * [`dbscan`]: exact, deterministic grid DBSCAN.
//! * [`window`]: windowed clustering of one lidar into [`Candidate`]s.
//! * [`radar`]: radar clouds into candidates (repeats, ghosts, static clutter dropped).
//! * [`detect`]: all three sensors of a sequence, [`detect_candidates`].
//! * [`features`]: per-frame feature rows of a cluster sequence, for the classifier.

pub mod background;
pub mod dbscan;
pub mod detect;
pub mod error;
pub mod features;
pub mod radar;
mod voxel;
pub mod window;

pub use background::{BackgroundConfig, BackgroundModel, BackgroundStats, GroundMap};
pub use dbscan::{Clustering, Dbscan};
pub use detect::{detect_candidates, DetectConfig, DetectStats, Detections};
pub use error::DetectError;
pub use features::{ClusterSeq, Feature, FeatureRow, N_FEATURES};
pub use radar::{radar_candidates, RadarConfig, RadarStats};
pub use window::{Candidate, Emit, WindowClusterer, WindowConfig, WindowStats};
