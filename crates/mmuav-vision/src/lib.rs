//! The UAV's type from the fisheye images, after the report's classification pipeline:
//!
//! 1. sequence fusion by image similarity ([`fusion`]): the short sequences of one recording
//!    are grouped, so that a vote pools them;
//! 2. candidates and keyframes ([`keyframes`]): where the UAV is in a frame (the 3-D track
//!    projected into the fisheye, an image detector, or a user's ONNX detector), and the few
//!    frames that show it best;
//! 3. the soft vote ([`vote`]): the keyframes' softmax summed over a group, with the lidar's
//!    size cue as a second voter, copied to every member.
//!
//! The networks themselves (the crop classifier, the spotter) live in `mmuav-learn`; the
//! camera geometry in `mmuav-camera`.

pub mod blobs;
pub mod calibrate;
pub mod fusion;
pub mod keyframes;
pub mod onnx;
pub mod onnx_build;
pub mod refine;
pub mod vote;
