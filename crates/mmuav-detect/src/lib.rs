//! Dynamic point analysis: window accumulation, background suppression, DBSCAN clustering and
//! the per-frame feature sequences of each cluster (the report's "dynamic point analysis").

pub mod features;

pub use features::{ClusterSeq, FrameFeatures, N_FEATURES, N_ORIGINAL_FEATURES};
