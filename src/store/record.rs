//! What the daemon writes after an accepted calibration: the offsets file in the configured
//! format (replaced atomically, the previous one kept as `<path>.bak`) and one line of
//! history. A failure before the offsets are replaced changes nothing and adds no history.

use super::atomic::{backup_path, replace_with, with_suffix};
use super::bhuman::BhumanCalibration;
use super::history::{History, HistoryEntry};
use super::{OffsetsFile, StoreError};
use crate::calibration::Calibration;
use crate::daemon::config::{OutputConfig, OutputFormat};
use std::io::Write;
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

/// The files a successful [`write_calibration`] touched.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WrittenFiles {
    /// The offsets file.
    pub offsets: PathBuf,
    /// The previous offsets file, when there was one and backups are on.
    pub backup: Option<PathBuf>,
    /// The history the record was appended to.
    pub history: PathBuf,
}

/// The history file of `output`: `history`, else `<path>.history`.
pub fn history_path(output: &OutputConfig) -> PathBuf {
    output
        .history
        .clone()
        .unwrap_or_else(|| with_suffix(&output.path, ".history"))
}

/// Writes `record` as `output` says: offsets file, backup, history line.
pub fn write_calibration(
    output: &OutputConfig,
    record: &CalibrationRecord,
) -> Result<WrittenFiles, StoreError> {
    let path = output.path.as_path();
    super::check_target(path)?;
    let text = match output.format {
        OutputFormat::Toml => OffsetsFile::of_record(record).to_toml()?,
        OutputFormat::Bhuman => {
            BhumanCalibration::of_record(record, read_bhuman(path)?.as_ref()).to_cfg()
        }
    };
    let history_file = history_path(output);
    let history = History::open(&history_file)?;
    let backup = output.backup.then(|| backup_path(path));
    let backed_up = replace_with(path, backup.as_deref(), |f| f.write_all(text.as_bytes()))?;
    history.append(&HistoryEntry::new(record, path, output.format))?;
    tracing::debug!(file = %path.display(), history = %history_file.display(), "offsets written");
    Ok(WrittenFiles {
        offsets: path.to_path_buf(),
        backup: backup.filter(|_| backed_up),
        history: history_file,
    })
}

/// The B-Human file being replaced, if there is one.
fn read_bhuman(path: &Path) -> Result<Option<BhumanCalibration>, StoreError> {
    let text = match std::fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(cause) => {
            return Err(StoreError::Io {
                path: path.to_path_buf(),
                step: "reading the existing file",
                cause,
            })
        }
    };
    BhumanCalibration::parse(&text)
        .map(Some)
        .map_err(|problem| StoreError::Existing {
            path: path.to_path_buf(),
            problem,
        })
}
