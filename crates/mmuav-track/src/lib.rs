//! Multi-object tracking after Stone Soup: one trait per tracking concept so that parts swap.
//!
//! * [`Predictor`] ([`KalmanPredictor`]): constant-velocity prediction with white-noise
//!   acceleration;
//! * [`Updater`] ([`KalmanUpdater`]): Kalman update, returning the innovation;
//! * [`MeasurementModel`] ([`SensorNoiseConfig`]): measurement noise per sensor (Cartesian
//!   for the lidars, range/angle for the radar);
//! * [`Hypothesiser`] ([`GatingHypothesiser`], [`HysteresisHypothesiser`] around it):
//!   pre-gating by a search radius, chi-square or Euclidean gating, the association cost and
//!   the track score ([`ScoreConfig`]);
//! * [`DataAssociator`] ([`GnnAssociator`], [`GreedyAssociator`]): global nearest neighbour by a
//!   hand-written Hungarian algorithm ([`hungarian`]), or greedy nearest neighbour;
//! * [`Initiator`] ([`MOfNInitiator`]): single-point initiation, M-of-N confirmation;
//! * [`Deleter`] ([`CompositeDeleter`]): covariance trace, consecutive misses, coast time;
//! * [`TrackMerger`] ([`CoalescenceMerger`]): track coalescence, duplicates that follow one
//!   object for several scans are merged into the one with the longer confirmed history;
//! * [`Smoother`] ([`RtsSmoother`]): fixed-interval Rauch–Tung–Striebel with the tracker's
//!   predictor;
//! * [`Tracker`]: cuts detections into scans and runs the parts on each; a [`Track`] changes
//!   only through its lifecycle methods; [`TrajectoryPicker`] ([`Tracker::picker`]),
//!   [`best_track`] and [`stitch`] pick and assemble the UAV's trajectory, and
//!   [`extend_back`] extends it into the past with the tracker run in reversed time;
//!   [`find_radar_line`] searches the whole sequence for a sparse radar target on a line.
//!
//! [`SeedTracker`] is the public code's tracker loop (Stone Soup's tutorial tracker with a
//! holding initiator), built from the same predictor, updater and greedy associator.
//!
//! [`TrackerConfig::default`] is the cluttered-data configuration,
//! [`TrackerConfig::original`] the UG2+ 2024 winner's.

pub mod associator;
pub mod backward;
pub mod clutter;
pub mod config;
pub mod deleter;
pub mod error;
pub mod evidence;
pub mod fov;
pub mod hungarian;
pub mod hypothesiser;
pub mod initiator;
pub mod merger;
pub mod models;
pub mod predictor;
pub mod radar_line;
pub mod seed;
pub mod selection;
pub mod smoother;
pub mod track;
pub mod tracker;
pub mod updater;

pub use associator::{DataAssociator, GnnAssociator, GreedyAssociator};
pub use backward::{extend_back, BackwardConfig};
pub use config::{ScanPolicy, SelectionConfig, StitchConfig, TrackerConfig};
pub use deleter::{CompositeDeleter, Deleter, TracePart};
pub use error::TrackError;
pub use hungarian::{Hungarian, HungarianError};
pub use hypothesiser::{
    retain_appended, Candidates, Gate, GatingHypothesiser, Hypothesis, Hypothesiser,
    HysteresisHypothesiser, PairScore, ScoreConfig,
};
pub use initiator::{Confirmation, Initiator, MOfNInitiator};
pub use merger::{CoalescenceMerger, Merge, MergeConfig, TrackMerger};
pub use models::{
    ConstantVelocity, GaussianState, MeasMatrix, MeasVector, MeasurementModel, SensorNoise,
    SensorNoiseConfig, SensorSet, StateMatrix, StateVector,
};
pub use predictor::{KalmanPredictor, Predictor};
pub use radar_line::{find_radar_line, RadarLine, RadarLineConfig};
pub use seed::{SeedTrack, SeedTracker, SeedTrackerConfig};
pub use selection::{best_track, stitch, Stitched, TrajectoryPicker};
pub use smoother::{RtsSmoother, Smoother};
pub use track::{
    DeleteReason, Deletion, Hit, PointKind, RangeTrend, StepKind, Track, TrackId, TrackPoint,
    TrackStatus, TrackStep,
};
pub use tracker::{track_detections, Tracker, TrackerStats};
pub use updater::{Innovation, KalmanUpdater, Updater};
