//! The calibration history: one JSON line per written calibration, appended and fsynced, so
//! a team can see how a robot's camera drifted and undo a bad calibration by hand.
//!
//! The file is opened before the offsets are replaced (a history that cannot be opened stops
//! the write while nothing has changed) and appended to after. A line torn by a crash is left
//! as it is; the next line starts on a fresh line, so every other line stays readable.

use super::record::CalibrationRecord;
use super::{rfc3339_utc, PlacementRecord, StoreError};
use crate::calibration::BodyCorrection;
use crate::daemon::config::OutputFormat;
use crate::report::{OffsetJson, QualityJson};
use serde::Serialize;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

/// One line of the history.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HistoryEntry {
    /// When it was measured (RFC 3339, UTC).
    pub time: String,
    /// The robot's head id, when known.
    pub head_id: Option<String>,
    /// The robot's body id, when known.
    pub body_id: Option<String>,
    /// What it was measured from.
    pub source: String,
    /// The offsets file written.
    pub file: PathBuf,
    /// Its format: `"toml"` or `"bhuman"`.
    pub format: &'static str,
    /// The offset (all of it, also what the format cannot hold).
    pub offsets: OffsetJson,
    /// 1σ of each offset value.
    pub sigma: OffsetJson,
    /// Fit quality.
    pub quality: QualityJson,
    /// Placement correction, with placement free.
    pub placement: Option<PlacementRecord>,
    /// Body roll and pitch correction, when fitted.
    pub body: Option<BodyCorrection>,
}

impl HistoryEntry {
    /// The line for `record` written to `file` as `format`.
    pub fn new(record: &CalibrationRecord, file: &Path, format: OutputFormat) -> Self {
        let c = &record.calibration;
        Self {
            time: rfc3339_utc(record.at),
            head_id: record.head_id.clone(),
            body_id: record.body_id.clone(),
            source: record.source.clone(),
            file: file.to_path_buf(),
            format: match format {
                OutputFormat::Toml => "toml",
                OutputFormat::Bhuman => "bhuman",
            },
            offsets: OffsetJson::of_offset(&c.offset),
            sigma: OffsetJson::of_sigma(&c.sigma),
            quality: QualityJson::of(&c.quality),
            placement: PlacementRecord::of(c),
            body: record.calibration.body,
        }
    }
}

/// The history file, open for appending.
pub(super) struct History {
    path: PathBuf,
    file: File,
}

impl History {
    /// Opens (creating, mode 0644) the history at `path`.
    pub(super) fn open(path: &Path) -> Result<Self, StoreError> {
        let file = OpenOptions::new()
            .read(true)
            .append(true)
            .create(true)
            .open(path)
            .map_err(|cause| StoreError::History {
                history: path.to_path_buf(),
                offsets_written: false,
                cause,
            })?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
        })
    }

    /// Appends `entry` as one line with a single write, then fsyncs.
    pub(super) fn append(mut self, entry: &HistoryEntry) -> Result<(), StoreError> {
        let json = serde_json::to_string(entry).map_err(|e| StoreError::Format(e.to_string()))?;
        let path = self.path.clone();
        let failed = |cause| StoreError::History {
            history: path.clone(),
            offsets_written: true,
            cause,
        };
        let fresh_line = self.ends_with_newline().map_err(failed)?;
        let line = if fresh_line {
            format!("{json}\n")
        } else {
            format!("\n{json}\n")
        };
        self.file.write_all(line.as_bytes()).map_err(failed)?;
        self.file.sync_data().map_err(failed)
    }

    fn ends_with_newline(&self) -> std::io::Result<bool> {
        let len = self.file.metadata()?.len();
        if len == 0 {
            return Ok(true);
        }
        let mut last = [0u8];
        self.file.read_exact_at(&mut last, len - 1)?;
        Ok(last[0] == b'\n')
    }
}
