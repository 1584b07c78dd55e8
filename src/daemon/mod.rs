//! The on-robot service: configuration, triggers, systemd notifications and logging, wired to
//! the core calibration by the service loop.

pub mod config;
