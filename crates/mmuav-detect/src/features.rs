//! Per-frame feature sequences of a cluster followed through a window of frames: the
//! [`ClusterSeq`]s that detection hands the classifier. The type, its feature rows and their
//! named columns live in [`mmuav_core::features`], where the learned models see the same
//! definitions; this module re-exports them.

pub use mmuav_core::features::{
    mean, ClusterSeq, Feature, FeatureRow, FeatureSchema, FEATURES_VERSION, N_FEATURES,
};
