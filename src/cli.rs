//! The command line's edge: the `calibrate` subcommand from its options to its output and
//! exit status. The only place that prints; the library below returns typed errors. The
//! binary parses the arguments (`src/bin_cli/`) and hands over [`CalibrateOptions`].
//!
//! Exit status: 0 success, 2 bad input (scene file, images), 3 the calibration gave no answer
//! (too few lines, quality gate), 1 anything else (writing the offsets, debug pictures,
//! stdout). On failure stderr holds exactly one line `error: ...` (plus log lines only when
//! asked for with `-v` or `RUST_LOG`), with `--json` stdout holds `{"error": "..."}`, and no
//! offsets file is written or touched.

use crate::calibration::{calibrate, Calibration, CalibrationError};
use crate::debug::{DebugDir, NoDebug};
use crate::report::{human_summary, to_json_line, CalibrationJson, ErrorJson};
use crate::scene::{one_line, Scene, SceneError};
use crate::store::{self, StoreError};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::SystemTime;

/// What `nao-camcal calibrate` is asked to do.
#[derive(Debug, Clone)]
pub struct CalibrateOptions {
    /// The scene file.
    pub scene: PathBuf,
    /// One JSON object on stdout instead of the summary (errors too).
    pub json: bool,
    /// Where pictures of every pipeline stage go, per view.
    pub debug_dir: Option<PathBuf>,
    /// The offsets file to write atomically on success.
    pub out: Option<PathBuf>,
}

/// Why `calibrate` failed; each maps to an exit status.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    /// The scene or its images.
    #[error("{0}")]
    Scene(SceneError),
    /// No answer from the calibration.
    #[error("{0}")]
    Calibration(CalibrationError),
    /// The offsets file could not be written.
    #[error("{0}")]
    Store(StoreError),
    /// The debug folder could not be created.
    #[error("cannot create the debug folder {path}: {cause}")]
    DebugDir {
        /// The folder.
        path: PathBuf,
        /// The operating system's reason.
        cause: std::io::Error,
    },
}

impl CalibrateError {
    /// Exit status: 2 bad input, 3 no calibration, 1 other.
    pub fn exit_code(&self) -> u8 {
        match self {
            CalibrateError::Scene(_) | CalibrateError::Calibration(CalibrationError::NoViews) => 2,
            CalibrateError::Calibration(_) => 3,
            CalibrateError::Store(_) | CalibrateError::DebugDir { .. } => 1,
        }
    }
}

/// What a successful run produced.
#[derive(Debug, Clone)]
pub struct Calibrated {
    /// The validated scene.
    pub scene: Scene,
    /// The accepted result.
    pub calibration: Calibration,
}

/// Runs `calibrate` and prints its result; the exit status to return from `main`.
pub fn run_calibrate(args: &CalibrateOptions) -> ExitCode {
    let printed = match calibrate_scene(args) {
        Ok(done) => {
            let text = if args.json {
                to_json_line(&CalibrationJson::of(&done.calibration))
            } else {
                human_summary(&done.calibration, &done.scene.fit)
                    .trim_end()
                    .to_string()
            };
            match print_stdout(&text) {
                Ok(()) => return ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: cannot write the result to stdout: {e}");
                    return ExitCode::from(1);
                }
            }
        }
        Err(e) => e,
    };
    let message = one_line(&printed.to_string());
    eprintln!("error: {message}");
    if args.json {
        let json = match &printed {
            CalibrateError::Calibration(c) => ErrorJson::of_calibration(message, c),
            _ => ErrorJson::message(message),
        };
        // The exit status and stderr already tell the failure; a closed stdout adds nothing.
        let _ = print_stdout(&to_json_line(&json));
    }
    ExitCode::from(printed.exit_code())
}

/// Validates the scene, loads and checks the images, calibrates and, on success, writes the
/// offsets file. Nothing is written when any step fails.
pub fn calibrate_scene(args: &CalibrateOptions) -> Result<Calibrated, CalibrateError> {
    let scene = Scene::from_file(&args.scene).map_err(CalibrateError::Scene)?;
    if let Some(out) = &args.out {
        // Fail before the work, not after it.
        store::check_target(out).map_err(CalibrateError::Store)?;
    }
    let input = scene.load_input().map_err(CalibrateError::Scene)?;
    tracing::info!(views = input.views.len(), scene = %args.scene.display(), "calibrating");
    let result = match &args.debug_dir {
        Some(dir) => {
            let mut sink = DebugDir::new(dir).map_err(|cause| CalibrateError::DebugDir {
                path: dir.clone(),
                cause,
            })?;
            let result = calibrate(&input, &mut sink);
            for failure in &sink.failures {
                tracing::warn!(%failure, "debug picture not written");
            }
            result
        }
        None => calibrate(&input, &mut NoDebug),
    };
    let calibration = result.map_err(CalibrateError::Calibration)?;
    if let Some(out) = &args.out {
        store::write_offsets(out, &calibration, &args.scene, SystemTime::now())
            .map_err(CalibrateError::Store)?;
        tracing::info!(out = %out.display(), "offsets written");
    }
    Ok(Calibrated { scene, calibration })
}

/// Sets up logging to stderr: warnings by default, `-v` info, `-vv` debug, `-vvv` trace;
/// `RUST_LOG` (tracing-subscriber's filter syntax) wins when set.
pub fn init_logging(verbose: u8) {
    let level = match verbose {
        0 => "warn",
        1 => "info",
        2 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

/// Prints one line on stdout and flushes it.
pub fn print_stdout(text: &str) -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "{text}")?;
    out.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_map_to_the_documented_exit_codes() {
        let scene = CalibrateError::Scene(SceneError {
            file: "s.toml".into(),
            line: None,
            problem: crate::scene::SceneProblem::NoViews,
        });
        assert_eq!(scene.exit_code(), 2);
        let none = CalibrationError::NoUsableView { reasons: vec![] };
        assert_eq!(CalibrateError::Calibration(none).exit_code(), 3);
        let gate = CalibrationError::Gate {
            reason: crate::calibration::gate::Refusal {
                kind: crate::calibration::gate::RefusalKind::Rms,
                message: "rms".into(),
            },
            views: vec![],
        };
        assert_eq!(CalibrateError::Calibration(gate).exit_code(), 3);
        let store = StoreError::Format("x".into());
        assert_eq!(CalibrateError::Store(store).exit_code(), 1);
    }
}
