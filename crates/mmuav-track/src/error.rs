//! Errors of the tracker: invalid configuration, numerical failures (a covariance that is not
//! positive definite), out-of-order input and assignment failures.

use mmuav_core::Timestamp;

use crate::hungarian::HungarianError;

/// Everything that can go wrong while tracking.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackError {
    /// A configuration value is out of its valid range.
    #[error("invalid tracker configuration: {0}")]
    InvalidConfig(String),
    /// A matrix that must be symmetric positive definite was not (Cholesky failed).
    #[error("{0} is not positive definite")]
    NotPositiveDefinite(&'static str),
    /// A detection arrived earlier than the last processed scan.
    #[error("detection at {t} is older than the last processed scan at {last}")]
    OutOfOrder { t: Timestamp, last: Timestamp },
    /// A scan handed to `process_scan` was not sorted by time.
    #[error("scan detections are not sorted by time")]
    UnsortedScan,
    /// The assignment problem failed.
    #[error("assignment failed: {0}")]
    Assignment(#[from] HungarianError),
    /// A track has too few or inconsistent steps for the requested operation.
    #[error("track history is inconsistent: {0}")]
    BadHistory(&'static str),
}
