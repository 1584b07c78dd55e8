//! Where calibrations go: the offsets file, written atomically so that a robot or a team's
//! tooling reading it sees either the old file or the new one, never a torn one, and a failed
//! write leaves the old calibration untouched; its backup; and a history with a line for
//! every calibration that ever reached the disk.
//!
//! - [`write_offsets`]: the CLI's `--out`, our TOML only.
//! - [`write_calibration`]: the daemon's, as `[output]` says: our TOML, B-Human's
//!   `cameraCalibration.cfg`, HULKs' `head.<head id>.json` or NaoTH's
//!   `CameraMatrixOffset.cfg`, the previous file kept as `<path>.bak`, one history line.
//! - [`check_target`], [`check_output`], [`check_output_kinds`]: the refusals a write would
//!   make, made before any work (by `calibrate`, `doctor` and the config's validation).
//! - [`settle_history`]: what the next write does first, for a start-up.
//!
//! What is replaced: only a regular file, or nothing. Links are followed (at most 40) and
//! kept: the file a link names is replaced in its own directory. A directory, device node,
//! FIFO or socket in the way of the offsets file, its backup or its history is refused
//! ([`StoreError::NotAFile`]). The new file and a copied backup keep the replaced file's
//! mode and, where the process may set it, its owner.
//!
//! No calibration on disk without its history line: the line is appended (pending) before
//! the offsets file is replaced and settled after (history.rs, record.rs).
//!
//! Formats and their mapping: docs/output-formats.md.

mod atomic;
pub mod bhuman;
mod config;
mod history;
pub mod hulks;
pub mod naoth;
mod offsets_toml;
mod record;
mod sha256;
mod target;
mod team_file;
#[cfg(test)]
mod test_support;
mod time;

pub use atomic::{backup_path, check_target, write_atomically};
pub use bhuman::{BhumanCalibration, BhumanError};
pub use config::{OutputConfig, OutputFormat};
pub use history::{HistoryEntry, LineState, Settled};
pub use hulks::HulksParameters;
pub use naoth::NaothOffsets;
pub use offsets_toml::{OffsetsFile, PlacementRecord};
pub use record::{
    check_output, check_output_kinds, history_path, settle_history, write_calibration,
    write_calibration_observed, WriteStep, WrittenFiles,
};
pub use sha256::sha256_hex;
pub use target::{NotAFile, Role, MAX_LINKS};
pub use team_file::TeamFileError;
pub use time::rfc3339_utc;

use crate::calibration::Calibration;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

/// One accepted calibration and what is known about it.
#[derive(Debug, Clone)]
pub struct CalibrationRecord {
    /// The result of the core.
    pub calibration: Calibration,
    /// The robot's head id (from the joint memory), when known.
    pub head_id: Option<String>,
    /// The robot's body id, when known.
    pub body_id: Option<String>,
    /// When the views were taken.
    pub at: SystemTime,
    /// What the views came from, like `"/dev/video-top"`.
    pub source: String,
}

/// Why the offsets file was not written. The old file, if any, is untouched, except where
/// [`StoreError::History`] says the offsets were written.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The offsets file, its backup or its history is not a regular file.
    #[error("cannot write offsets: {0}")]
    NotAFile(NotAFile),
    /// The directory of the offsets file, its backup or its history does not exist.
    #[error("{}", no_directory_message(*role, path, dir))]
    NoDirectory {
        /// Which of our files it is.
        role: Role,
        /// The file.
        path: PathBuf,
        /// Its directory.
        dir: PathBuf,
    },
    /// A file system step failed.
    #[error(
        "cannot write offsets to {}: {step} failed: {cause}",
        crate::files::echo_path(path)
    )]
    Io {
        /// The offsets file.
        path: PathBuf,
        /// What was being done, like "creating the temporary file".
        step: &'static str,
        /// The operating system's reason.
        cause: std::io::Error,
    },
    /// The record could not be formatted.
    #[error("cannot format offsets: {0}")]
    Format(String),
    /// The file to replace is unreadable in its team's format; what we keep of it (the
    /// lower camera, the other keys) would be lost.
    #[error(
        "cannot write offsets to {}: the existing file's entries cannot be read ({problem}); \
         fix it or move it away to start from zero",
        crate::files::echo_path(path)
    )]
    Existing {
        /// The offsets file.
        path: PathBuf,
        /// What is wrong with it.
        problem: String,
    },
    /// The offsets file's name does not fit the format or the robot: HULKs reads only
    /// `head.<head id>.json`, and that of its own head.
    #[error("cannot write offsets to {}: {problem}", crate::files::echo_path(path))]
    Misnamed {
        /// The offsets file.
        path: PathBuf,
        /// What is wrong and the fix.
        problem: String,
    },
    /// The history could not be opened or appended to (nothing was written), or its line
    /// not settled (the offsets were written; the next write settles it).
    #[error("{}", history_message(history, step, *offsets_written, cause))]
    History {
        /// The history file.
        history: PathBuf,
        /// What was being done: "opening", "appending to", "settling".
        step: &'static str,
        /// Whether the offsets file had already been replaced.
        offsets_written: bool,
        /// The operating system's reason.
        cause: std::io::Error,
    },
}

fn no_directory_message(role: Role, path: &Path, dir: &Path) -> String {
    let (path, dir) = (crate::files::echo_path(path), crate::files::echo_path(dir));
    match role {
        Role::Offsets => format!(
            "cannot write offsets to {path}: directory {dir} does not exist: create it, or \
             name a file in another one"
        ),
        Role::Backup => format!(
            "cannot write offsets: the backup {path} cannot be made: directory {dir} does not \
             exist: create it"
        ),
        Role::History => format!(
            "cannot write offsets: the history {path} cannot be made: directory {dir} does \
             not exist: create it, or set [output] history"
        ),
    }
}

fn history_message(
    history: &Path,
    step: &str,
    offsets_written: bool,
    cause: &std::io::Error,
) -> String {
    if offsets_written {
        format!(
            "offsets written, but {step} the history {} failed: {cause}; its line stays \
             pending until the next write settles it",
            crate::files::echo_path(history)
        )
    } else {
        format!(
            "cannot write offsets: {step} the history {} failed: {cause}",
            crate::files::echo_path(history)
        )
    }
}

/// Writes the calibration to `path` atomically (our TOML, no backup, no history).
pub fn write_offsets(
    path: &Path,
    calibration: &Calibration,
    source: &Path,
    at: SystemTime,
) -> Result<(), StoreError> {
    let text = OffsetsFile::new(calibration, source, at).to_toml()?;
    write_atomically(path, text.as_bytes())
}
