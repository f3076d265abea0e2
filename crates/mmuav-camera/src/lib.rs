//! The rig's fisheye cameras, in one place: the lens models ([`Lens`]: equidistant, and the
//! unified omnidirectional model with radial-tangential distortion that the MMAUD intrinsics
//! use), each view's placement in the side-by-side image and its extrinsics to the rig (lidar)
//! frame ([`Camera`]), the calibration file that holds them ([`Rig`], JSON), and what the type
//! pipeline asks of them: where a 3-D point lands in the image, and the region of interest of
//! an object of a given size there. [`estimate`] calibrates a rig from data: each view's
//! extrinsics (and, for the simulator's lens, its intrinsics) from where a detector saw the
//! UAV against its 3-D ground truth, robust to misses and wrong detections.
//!
//! Conventions: the rig frame is the lidar's (metres, z up). A camera frame has z along the
//! optical axis, x to the image's right and y down. Pixel coordinates are in the whole
//! side-by-side image (the right view's columns start at its `offset_x`), with integer values
//! at pixel centres (OpenCV's convention).
//!
//! Written by hand: the two lens models are a few lines each, and no well-kept crate offers
//! them without a computer-vision framework behind them.

pub mod error;
pub mod estimate;
pub mod lens;
pub mod rig;

pub use error::CameraError;
pub use estimate::{
    estimate, fit_view, Correspondence, Estimate, EstimateError, Fit, FitOptions, Free,
};
pub use lens::Lens;
pub use rig::{Camera, Extrinsics, Pixel, Rig, Roi, RIG_FORMAT};
