//! The calibration pipeline, one stage per file, in the order data flows through it.

pub mod detected;
pub mod matching;
pub mod measure;
pub mod warp;
