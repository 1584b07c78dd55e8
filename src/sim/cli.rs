//! The `render` command: writes scenarios with known truth as scene directories that
//! `nao-camcal calibrate` reads, one scene or a numbered series, or the whole accuracy suite.
//! The binary turns its flags into a [`RenderJob`] (`src/bin_cli/render.rs`).

use super::dressing::lab_ball_count;
use super::scenario::{render_scenario, ScenarioParams};
use super::suite::accuracy_suite;
use super::write::write_scenario;
use std::path::{Path, PathBuf};

/// What `nao-camcal render` is asked to write.
#[derive(Debug, Clone)]
pub struct RenderJob {
    /// Directory to write into (scene.toml, frames, truth.toml; or scene-000/, ...).
    pub out: PathBuf,
    /// Seed of the first scene; scene k gets seed + k.
    pub seed: u64,
    /// Number of scenes.
    pub count: usize,
    /// The scenes' params.
    pub params: ScenarioParams,
    /// Each scene draws its own number of balls, as a lab hall has them (the lab level
    /// without a ball count given).
    pub lab_balls: bool,
    /// The whole accuracy suite into `out/<name>/` instead (the other fields ignored).
    pub suite: bool,
}

/// Renders and writes the scenes; returns the written `scene.toml` paths in order.
pub fn run_render(args: &RenderJob) -> Result<Vec<PathBuf>, String> {
    if args.suite {
        return accuracy_suite()
            .iter()
            .map(|(name, seed, params)| write_one(&args.out.join(name), *seed, params))
            .collect();
    }
    if args.count == 0 {
        return Err("--count 0: nothing to render, expected at least 1".to_string());
    }
    let params = &args.params;
    (0..args.count)
        .map(|k| {
            let dir = if args.count == 1 {
                args.out.clone()
            } else {
                args.out.join(format!("scene-{k:03}"))
            };
            let seed = args.seed.wrapping_add(k as u64);
            if args.lab_balls {
                let params = ScenarioParams {
                    balls: lab_ball_count(seed),
                    ..params.clone()
                };
                return write_one(&dir, seed, &params);
            }
            write_one(&dir, seed, params)
        })
        .collect()
}

fn write_one(dir: &Path, seed: u64, params: &ScenarioParams) -> Result<PathBuf, String> {
    let scenario = render_scenario(seed, params).map_err(|e| e.to_string())?;
    write_scenario(dir, &scenario)
        .map_err(|e| format!("cannot write scene into {}: {e}", dir.display()))
}
