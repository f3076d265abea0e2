//! The 3-D pose pipeline end to end: detection, learned scoring, tracking, completion; training
//! and the submission.

pub mod label;
pub mod query;
