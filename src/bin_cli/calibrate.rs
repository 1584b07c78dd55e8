//! `nao-camcal calibrate` and `lines`: their arguments, and usage errors as JSON when
//! `--json` is asked for.

use clap::Args;
use nao_camcal::cli::{print_stdout, CalibrateOptions};
use nao_camcal::report::{to_json_line, ErrorJson};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `nao-camcal calibrate`.
#[derive(Debug, Clone, Args)]
pub struct CalibrateArgs {
    /// The scene file: camera, field, views (see README and docs/conventions.md).
    pub scene: PathBuf,
    /// Print one JSON object on stdout instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Write pictures of every pipeline stage, per view, into this folder.
    #[arg(long, value_name = "DIR")]
    pub debug_dir: Option<PathBuf>,
    /// Write the offsets atomically to this TOML file (only on success).
    #[arg(long, value_name = "OFFSETS.toml")]
    pub out: Option<PathBuf>,
}

impl CalibrateArgs {
    /// The options these arguments ask for.
    pub fn options(self) -> CalibrateOptions {
        CalibrateOptions {
            scene: self.scene,
            json: self.json,
            debug_dir: self.debug_dir,
            out: self.out,
        }
    }
}

/// Arguments of `lines`.
#[derive(Debug, Args)]
pub struct LinesArgs {
    /// Frames (PNG or JPEG, colour or grey).
    #[arg(required = true)]
    pub frames: Vec<PathBuf>,
    /// Write `<frame>.line-edges.png` overlays here (line edges cyan, other edges red,
    /// straight pieces yellow).
    #[arg(long)]
    pub debug_dir: Option<PathBuf>,
}

/// Reports a command-line usage error as clap does (usage on stderr, exit 2) and, when the
/// arguments ask for `--json`, also as `{"error": ...}` on stdout. Help and version requests
/// print normally and exit 0.
pub fn usage_error(e: clap::Error) -> ExitCode {
    if e.use_stderr() && std::env::args().any(|a| a == "--json") {
        let rendered = e.render().to_string();
        // The message is what comes before clap's usage block, without its tips.
        let message = rendered
            .lines()
            .map(str::trim)
            .take_while(|l| !l.starts_with("Usage:"))
            .filter(|l| !l.is_empty() && !l.starts_with("tip:"))
            .collect::<Vec<_>>()
            .join(" ");
        let message = message.strip_prefix("error: ").unwrap_or(&message);
        let _ = print_stdout(&to_json_line(&ErrorJson::message(message)));
    }
    let _ = e.print();
    ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2))
}
