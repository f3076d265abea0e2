//! The `Deleter` concept: ends tracks whose covariance trace exceeds a threshold (the
//! original's rule), that missed K counted scans in a row, or that went without hit for
//! longer than a coast time; any combination of the three.

use mmuav_core::Timestamp;
use serde::{Deserialize, Serialize};

use crate::models::StateMatrix;
use crate::track::{DeleteReason, Track};

/// Which part of the covariance the trace rule looks at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TracePart {
    /// All six diagonal entries (m^2 and (m/s)^2 summed, as Stone Soup's
    /// `CovarianceBasedDeleter` does).
    Full,
    /// The three position variances only (m^2).
    Position,
}

/// Decides deletion (Stone Soup's `Deleter`).
pub trait Deleter: Send + Sync {
    /// `covariance` is the track's covariance at the scan time `now` (posterior after a hit,
    /// prediction otherwise). `Some` when the track must go.
    fn check(
        &self,
        track: &Track,
        covariance: &StateMatrix,
        now: Timestamp,
    ) -> Option<DeleteReason>;

    /// Whether `track` has gone without a hit for longer than the deleter allows at `now`,
    /// whatever the sensors of the scan. Deletion waits for a scan that counts for the track,
    /// and a sensor that went silent (no detection left in its frames) makes none: such a
    /// stale track lives on to pick its object up again, but must not claim other sensors'
    /// detections for its gate (see [`crate::MOfNInitiator::suppress_in_gates`]). `false` by
    /// default.
    fn stale(&self, _track: &Track, _now: Timestamp) -> bool {
        false
    }
}

/// The three deletion rules; `None` disables a rule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CompositeDeleter {
    /// Largest covariance trace (of `trace_part`) a track may have.
    pub max_covariance_trace: Option<f64>,
    pub trace_part: TracePart,
    /// Most counted misses in a row.
    pub max_consecutive_misses: Option<u32>,
    /// Seconds without hit.
    pub max_coast_s: Option<f64>,
}

impl Default for CompositeDeleter {
    fn default() -> Self {
        Self {
            max_covariance_trace: Some(50.0),
            trace_part: TracePart::Position,
            max_consecutive_misses: None,
            max_coast_s: Some(1.5),
        }
    }
}

impl CompositeDeleter {
    pub(crate) fn validate(&self) -> Result<(), String> {
        if self
            .max_covariance_trace
            .is_some_and(|v| v.is_nan() || v <= 0.0)
        {
            return Err("max_covariance_trace must be > 0".into());
        }
        if self.max_consecutive_misses == Some(0) {
            return Err("max_consecutive_misses must be >= 1".into());
        }
        if self.max_coast_s.is_some_and(|v| v.is_nan() || v < 0.0) {
            return Err("max_coast_s must be >= 0".into());
        }
        Ok(())
    }
}

impl Deleter for CompositeDeleter {
    fn check(
        &self,
        track: &Track,
        covariance: &StateMatrix,
        now: Timestamp,
    ) -> Option<DeleteReason> {
        if let Some(max) = self.max_covariance_trace {
            let tr = match self.trace_part {
                TracePart::Full => covariance.trace(),
                TracePart::Position => covariance[(0, 0)] + covariance[(1, 1)] + covariance[(2, 2)],
            };
            // A NaN covariance is deleted too.
            if tr.is_nan() || tr > max {
                return Some(DeleteReason::CovarianceTrace);
            }
        }
        if let Some(k) = self.max_consecutive_misses {
            if track.consecutive_misses() >= k {
                return Some(DeleteReason::ConsecutiveMisses);
            }
        }
        self.stale(track, now).then_some(DeleteReason::CoastTime)
    }

    /// Past the coast time.
    fn stale(&self, track: &Track, now: Timestamp) -> bool {
        self.max_coast_s
            .is_some_and(|coast| now.secs_since(track.last_hit()) > coast)
    }
}
