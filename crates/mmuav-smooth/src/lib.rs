//! Offline trajectory completion and smoothing for mmuav: AR(3) completion, smoothing B-splines
//! with scipy `splrep` parity, bounded-velocity extrapolation of the unseen ends, and the
//! assembly that turns a sparse, gappy track into a position at every query time.
//!
//! * [`spline`]: FITPACK-`curfit`-style smoothing splines (`splrep`) and de Boor evaluation.
//! * [`ar`]: AR(3) fitting, stability guard and gap completion.
//! * [`extrapolate`]: hold / linear (original) / bounded-decaying-velocity / AR end strategies.
//! * [`assemble`]: resample → complete → smooth → extrapolate → evaluate
//!   ([`SmoothConfig::default`] = improved, [`SmoothConfig::original`] = the challenge winner's).

pub mod ar;
pub mod assemble;
pub mod extrapolate;
pub mod spline;

pub use ar::{Ar3, ArConfig, ArError};
pub use assemble::{
    interpolate_linear, smooth_trajectory, CompletionMethod, LinearEnds, SmoothConfig, SmoothError,
    SmoothedTrajectory, Smoothing, SmoothingFactor,
};
pub use extrapolate::{Extrapolation, Extrapolator, Side};
pub use spline::{splrep, FitStatus, Spline, SplineError, SplineFit};
