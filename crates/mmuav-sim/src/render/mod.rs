//! The fisheye camera's images: `Image/<stem>.png`, 2560×960 RGB, the rig's two views side
//! by side (the calibration [`mmuav_camera::Rig`] the frames are rendered with, by default
//! [`Rig::mmaud_default`](mmuav_camera::Rig::mmaud_default)), on the camera's own clock
//! ([`crate::clock::camera_clock`], 10 Hz by default where the real camera runs at ~30 Hz).
//!
//! A frame is, in order:
//! - the **background** ([`background`]), precomputed per sequence from each pixel's ray:
//!   the sky ([`sky`]: a zenith-to-horizon gradient whose colours follow the weather, clear,
//!   hazy, overcast or evening; the sun's disc with bloom), the site's skyline at the rim
//!   ([`site`]: buildings, trees and hills as silhouettes drawn from the site's seed, so
//!   sequences of one site look alike), vignetting, black outside the image circle; and
//!   clouds (fractal value noise, [`noise`], on a curved layer) drifting with the wind;
//! - the **UAV** ([`model`]: body, arms, rotors, landing gear and camera per type, at real
//!   size) at its true position at the frame's time, nose along its flight and tilted with
//!   its acceleration ([`pose`]), ray-traced through the lens in every view that sees it,
//!   shaded by the sky (dark from below, darker against the sun), supersampled so a far one
//!   fades to a few pixels, smeared along its image-plane motion over the exposure
//!   ([`draw`]); and birds, the world's and a few only the camera sees, flapping;
//! - **sensor noise** and the PNG encoding ([`sensor`]).
//!
//! Written by hand: a small purpose-built ray tracer (three analytic primitives, rays from
//! the calibration's own lens models, a per-sequence precomputed sky). A general renderer
//! crate would bring a GPU or a scene graph the simulator does not need, and would not use
//! [`mmuav_camera::Lens`] for its rays.
//!
//! Everything draws from streams of its own (`camera`, `camera-clock`, `camera-scene`,
//! `camera-frame` of the sequence's seed, and the site's seed), so the other sensors' data
//! are the same with images on or off. The images are rendered, nothing is measured from
//! them: a frame's UAV pixels are where [`mmuav_camera::Camera::project`] puts its centre.

pub mod background;
pub mod colour;
pub mod draw;
pub mod frames;
pub mod model;
pub mod noise;
pub mod pose;
pub mod scene;
pub mod sensor;
pub mod site;
pub mod sky;

pub use draw::Object;
pub use frames::{site_of, write_images, SequenceCamera};
/// The calibration the frames are rendered with (re-exported for the simulator's users).
pub use mmuav_camera::Rig;
pub use model::{bird_model, uav_model, Model};
pub use pose::Pose;
pub use scene::CameraScene;
pub use sensor::encode_png;
pub use site::{site_seed, Site};
pub use sky::{Sky, SkyKind};

/// Name of the file in a split's folder that records the calibration its images were
/// rendered with. It is the simulator's truth, for tests and evaluation only: `mmuav train`
/// and `mmuav run` must never read it (they estimate or are given a calibration).
pub const CAMERA_TRUTH_FILE: &str = "camera-truth.json";
