//! nao-camcal: measures how the NAO V6 upper camera sits in its head from the white lines of
//! an SPL field.
#![deny(missing_docs)]

pub mod bench;
pub mod calibration;
pub mod cli;
pub mod cv;
pub mod daemon;
pub mod debug;
pub mod field;
pub mod files;
pub mod geometry;
pub mod inspect;
pub mod kinematics;
#[cfg(test)]
mod layers;
pub mod lock;
pub mod pipeline;
pub mod report;
pub mod robot;
pub mod scene;
pub mod sim;
pub mod store;
