//! The calibration history: one JSON line per calibration, so a team can see how a robot's
//! camera drifted and undo a bad calibration by hand; and the guarantee that no offsets file
//! on disk lacks its line.
//!
//! Each line starts with its `state` and the `sha256` of the offsets file it describes. A
//! write goes (record.rs):
//!
//! 1. append the line as `"state":"pending"`, fsynced: from now on the new file has its line;
//! 2. replace the offsets file (atomically, see atomic.rs);
//! 3. [`History::settle`]: every pending line whose file holds exactly the bytes of its
//!    `sha256` becomes `"written"`, every other one `"aborted"` (the three words have the
//!    same length, so the state is overwritten in place and no other byte moves).
//!
//! A writer killed anywhere leaves at most one pending line, and the offsets file is then
//! the old one (which has its line) or the new one (which has the pending line). The next
//! write settles it first (as does [`super::settle_history`], for a start-up): a pending
//! line is settled by looking at the file, not by trusting the writer that died.
//!
//! A line torn by a crash is left as it is; the next line starts on a fresh line, so every
//! other line stays readable. One writer per history at a time (the daemon's lock): a
//! second writer would settle the first one's pending line as aborted.

use super::config::OutputFormat;
use super::sha256::sha256_hex;
use super::target::{read_regular, resolve, Role};
use super::{rfc3339_utc, CalibrationRecord, PlacementRecord, StoreError};
use crate::calibration::BodyCorrection;
use crate::report::{OffsetJson, QualityJson};
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::os::unix::fs::{FileExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// Largest offsets file settled by its digest; ours are under 1 KiB.
pub(super) const MAX_OFFSETS_BYTES: u64 = 1 << 20;

/// Where a line's calibration stands. Every state is seven letters, so that one is
/// overwritten by another in place.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LineState {
    /// Appended before its offsets file was put in place; settled by the next write.
    Pending,
    /// Its offsets file was put in place.
    Written,
    /// Its offsets file was never put in place (the write failed or was killed first).
    Aborted,
}

impl LineState {
    fn word(self) -> &'static str {
        match self {
            LineState::Pending => "pending",
            LineState::Written => "written",
            LineState::Aborted => "aborted",
        }
    }
}

/// How every line starts; the state's word follows at once.
const STATE_KEY: &[u8] = b"{\"state\":\"";

/// One line of the history.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HistoryEntry {
    /// Whether its offsets file was put in place. Must stay the first field.
    pub state: LineState,
    /// SHA-256 of the offsets file's bytes (what `sha256sum` prints).
    pub sha256: String,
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
    /// Its format: `"toml"`, `"bhuman"`, `"hulks"` or `"naoth"`.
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
    /// The pending line for `record` about to be written to `file` as `format`, `contents`.
    pub fn new(
        record: &CalibrationRecord,
        file: &Path,
        format: OutputFormat,
        contents: &[u8],
    ) -> Self {
        let c = &record.calibration;
        Self {
            state: LineState::Pending,
            sha256: sha256_hex(contents),
            time: rfc3339_utc(record.at),
            head_id: record.head_id.clone(),
            body_id: record.body_id.clone(),
            source: record.source.clone(),
            file: file.to_path_buf(),
            format: format.name(),
            offsets: OffsetJson::of_offset(&c.offset),
            sigma: OffsetJson::of_sigma(&c.sigma),
            quality: QualityJson::of(&c.quality),
            placement: PlacementRecord::of(c),
            body: record.calibration.body,
        }
    }
}

/// What [`History::settle`] decided.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Settled {
    /// Pending lines whose file was in place: now `written`.
    pub written: usize,
    /// Pending lines whose file was not: now `aborted`.
    pub aborted: usize,
}

/// What settling needs of a pending line.
#[derive(Deserialize)]
struct PendingLine {
    sha256: String,
    file: PathBuf,
}

/// The history file, open for appending.
pub(super) struct History {
    /// The file itself (links followed), for errors and for settling.
    path: PathBuf,
    file: File,
}

impl History {
    /// Opens (creating, mode 0644) the history at `path`, which must be a regular file or
    /// none (links followed): a FIFO would block the open, a device swallow the lines.
    pub(super) fn open(path: &Path) -> Result<Self, StoreError> {
        let failed = |cause| history_error(path, "opening", false, cause);
        let target = resolve(path, Role::History)?;
        let file = OpenOptions::new()
            .read(true)
            .append(true)
            .create(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(&target.path)
            .map_err(failed)?;
        // What was looked at may have been swapped since: check what was opened.
        if !file.metadata().map_err(failed)?.is_file() {
            return Err(failed(std::io::Error::other("not a regular file")));
        }
        Ok(Self {
            path: target.path,
            file,
        })
    }

    /// Appends `entry` as one line with a single write, then fsyncs.
    pub(super) fn append(&mut self, entry: &HistoryEntry) -> Result<(), StoreError> {
        let json = serde_json::to_string(entry).map_err(|e| StoreError::Format(e.to_string()))?;
        debug_assert!(json.as_bytes().starts_with(STATE_KEY));
        let failed = |cause| history_error(&self.path, "appending to", false, cause);
        let fresh_line = self.ends_with_newline().map_err(failed)?;
        let line = if fresh_line {
            format!("{json}\n")
        } else {
            format!("\n{json}\n")
        };
        self.file.write_all(line.as_bytes()).map_err(failed)?;
        self.file.sync_data().map_err(failed)
    }

    /// Settles every pending line by its file: `written` when the file holds the bytes of
    /// the line's `sha256`, else `aborted`. `offsets_written` says, for an error, whether
    /// this write already replaced the offsets.
    pub(super) fn settle(&self, offsets_written: bool) -> Result<Settled, StoreError> {
        let failed = |cause| history_error(&self.path, "settling", offsets_written, cause);
        let pending = self.pending_lines().map_err(failed)?;
        let mut settled = Settled::default();
        if pending.is_empty() {
            return Ok(settled);
        }
        // pwrite(2) on an O_APPEND file appends on Linux: overwrite through another handle.
        let file = OpenOptions::new()
            .write(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(&self.path)
            .map_err(failed)?;
        for (at, line) in pending {
            let in_place = matches!(
                read_regular(&line.file, MAX_OFFSETS_BYTES),
                Ok(Some(bytes)) if sha256_hex(&bytes) == line.sha256
            );
            let state = if in_place {
                settled.written += 1;
                LineState::Written
            } else {
                settled.aborted += 1;
                LineState::Aborted
            };
            file.write_all_at(state.word().as_bytes(), at + STATE_KEY.len() as u64)
                .map_err(failed)?;
        }
        file.sync_data().map_err(failed)?;
        Ok(settled)
    }

    /// The offset and content of every whole pending line.
    fn pending_lines(&self) -> std::io::Result<Vec<(u64, PendingLine)>> {
        let prefix = [STATE_KEY, LineState::Pending.word().as_bytes()].concat();
        let mut reader = BufReader::new(File::open(&self.path)?);
        let (mut at, mut line, mut found) = (0u64, Vec::new(), Vec::new());
        loop {
            line.clear();
            let n = reader.read_until(b'\n', &mut line)?;
            if n == 0 {
                return Ok(found);
            }
            // A line torn by a crash does not parse and stays as it is.
            if line.starts_with(&prefix) {
                if let Ok(pending) = serde_json::from_slice::<PendingLine>(&line) {
                    found.push((at, pending));
                }
            }
            at += n as u64;
        }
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

fn history_error(
    path: &Path,
    step: &'static str,
    offsets_written: bool,
    cause: std::io::Error,
) -> StoreError {
    StoreError::History {
        history: path.to_path_buf(),
        step,
        offsets_written,
        cause,
    }
}
