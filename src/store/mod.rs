//! Where calibrations go: the offsets file, written atomically so that a robot or a team's
//! tooling reading it sees either the old file or the new one, never a torn one, and a failed
//! write leaves the old calibration untouched; its backup; and an append-only history.
//!
//! - [`write_offsets`]: the CLI's `--out`, our TOML only.
//! - [`write_calibration`]: the daemon's, as `[output]` says: our TOML or B-Human's
//!   `cameraCalibration.cfg`, the previous file kept as `<path>.bak`, one history line.
//!
//! Formats and their mapping: docs/output-formats.md.

mod atomic;
pub mod bhuman;
mod history;
mod offsets_toml;
mod record;
mod time;

pub use atomic::{backup_path, check_target, write_atomically};
pub use bhuman::BhumanCalibration;
pub use history::HistoryEntry;
pub use offsets_toml::{OffsetsFile, PlacementRecord};
pub use record::{history_path, write_calibration, CalibrationRecord, WrittenFiles};
pub use time::rfc3339_utc;

use crate::calibration::Calibration;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

/// Why the offsets file was not written. The old file, if any, is untouched, except where
/// [`StoreError::History`] says the offsets were written.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The target's directory does not exist.
    #[error("cannot write offsets to {path}: directory {dir} does not exist")]
    NoDirectory {
        /// The offsets file.
        path: PathBuf,
        /// Its directory.
        dir: PathBuf,
    },
    /// A file system step failed.
    #[error("cannot write offsets to {path}: {step} failed: {cause}")]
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
    /// The file to replace is in B-Human's format but unreadable; its lower-camera entry
    /// would be lost.
    #[error(
        "cannot write offsets to {path}: the existing file's entries cannot be read ({problem}); \
         fix it or move it away to start from zero"
    )]
    Existing {
        /// The offsets file.
        path: PathBuf,
        /// What is wrong with it.
        problem: String,
    },
    /// The history could not be opened (nothing was written) or appended to (the offsets
    /// were).
    #[error("{}", history_message(history, *offsets_written, cause))]
    History {
        /// The history file.
        history: PathBuf,
        /// Whether the offsets file had already been replaced.
        offsets_written: bool,
        /// The operating system's reason.
        cause: std::io::Error,
    },
}

fn history_message(history: &Path, offsets_written: bool, cause: &std::io::Error) -> String {
    if offsets_written {
        format!(
            "offsets written, but appending to the history {} failed: {cause}",
            history.display()
        )
    } else {
        format!(
            "cannot write offsets: the history {} cannot be opened: {cause}",
            history.display()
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
