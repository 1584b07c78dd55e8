//! The on-robot service: configuration, triggers, systemd notifications and logging, wired to
//! the core calibration by the service loop.

pub mod cli;
pub mod config;
pub mod gesture;
pub mod logging;
pub mod notify;
pub mod service;
pub mod session;
pub mod standalone;
pub mod trigger;
