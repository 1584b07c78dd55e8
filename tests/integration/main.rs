//! The integration tests, one binary so OpenCV is linked once: each module is one part's tests
//! (the accuracy suite, the CLI, the daemon, the store, the joint memories, the bad-input
//! table, the fuzz targets, ...). Run one part with a filter on its module, e.g.
//! `cargo test --release --test integration accuracy:: -- --nocapture`. The vivid VM test is
//! its own binary (`tests/vivid.rs`, no harness); `tests/common` is shared with it.

#[path = "../common/mod.rs"]
mod common;

mod accuracy;
mod bad_input;
mod body;
mod camera;
mod cli;
mod config;
mod daemon;
mod daemon_cli;
mod daemon_signals;
mod fuzz;
mod joints_shm;
mod placement_prior;
mod real_frames;
mod real_posed;
mod soak;
mod standalone;
mod store;

/// The name libtest gives test `test` of the module at `module` (its `module_path!()`, which
/// starts with this crate's name): what `--exact` matches when a test re-runs this binary.
pub fn harness_name(module: &str, test: &str) -> String {
    match module.split_once("::") {
        Some((_crate, path)) => format!("{path}::{test}"),
        None => test.to_string(),
    }
}
