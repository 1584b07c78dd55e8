//! What the daemon writes after an accepted calibration: the offsets file in the configured
//! format (replaced atomically, the previous one kept as `<path>.bak`) and its history line.
//!
//! The order, so that no calibration is ever on disk without its history line (history.rs):
//! every path is checked (a regular file or none); the new file's text is made (reading the
//! team framework's file being replaced, for what it keeps); the history's pending lines are settled; the new file is
//! staged; its line is appended as pending ([`WriteStep::Pending`]); the old
//! file becomes the backup ([`WriteStep::BackedUp`]); the new file is renamed in
//! ([`WriteStep::Replaced`]); the line is settled as written ([`WriteStep::Settled`]). A
//! failure before the rename leaves the offsets file as it was (after the backup step the
//! backup holds that same file), and the line, if appended, is settled as aborted.

use super::atomic::{backup_path, with_suffix, Staged};
use super::bhuman::BhumanCalibration;
use super::config::{OutputConfig, OutputFormat};
use super::history::{History, HistoryEntry, Settled, MAX_OFFSETS_BYTES};
use super::hulks::{self, HulksParameters};
use super::naoth::NaothOffsets;
use super::target::{read_regular, resolve, resolve_in_directory, NotAFile, Role};
use super::team_file::TeamFileError;
use super::{CalibrationRecord, OffsetsFile, StoreError};
use std::path::{Path, PathBuf};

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

/// The moments of a write, in order. A writer killed after any of them leaves offsets
/// and history consistent (see the module doc); tests/store.rs kills one at each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WriteStep {
    /// The history line is on disk, pending; the offsets are the old ones.
    Pending,
    /// The old offsets file is also the backup (with backups on and an old file).
    BackedUp,
    /// The new offsets file is in place and the directory synced.
    Replaced,
    /// The line is settled as written.
    Settled,
}

/// Refuses, before any work, an `[output]` whose offsets file, backup (when on) or history
/// is something other than a regular file (links followed), without looking at whether the
/// directories exist: what the config's validation checks (the config may be checked on
/// another machine than the robot).
pub fn check_output_kinds(output: &OutputConfig) -> Result<(), NotAFile> {
    let not_a_file = |e| match e {
        StoreError::NotAFile(e) => Err(e),
        // Cannot look (a component is a file, no permission): the write will say why.
        _ => Ok(()),
    };
    let mut paths = vec![(output.path.clone(), Role::Offsets)];
    if output.backup {
        paths.push((backup_path(&output.path), Role::Backup));
    }
    paths.push((history_path(output), Role::History));
    for (path, role) in paths {
        resolve(&path, role).map(|_| ()).or_else(not_a_file)?;
    }
    Ok(())
}

/// [`check_output_kinds`], every directory the files go in exists, and a HULKs file is
/// named `head.<head id>.json`: what `doctor` checks and every write checks first.
pub fn check_output(output: &OutputConfig) -> Result<(), StoreError> {
    if output.format == OutputFormat::Hulks && hulks::head_id_of(&output.path).is_none() {
        return Err(StoreError::Misnamed {
            path: output.path.clone(),
            problem: "HULKs reads only etc/parameters/head.<head id>.json: name the file so".into(),
        });
    }
    resolve_in_directory(&output.path, Role::Offsets)?;
    if output.backup {
        resolve_in_directory(&backup_path(&output.path), Role::Backup)?;
    }
    resolve_in_directory(&history_path(output), Role::History)?;
    Ok(())
}

/// Settles the history's pending lines left by a writer that was killed (history.rs), as the
/// next write does first: for a start-up, so that the history reads right before that.
pub fn settle_history(output: &OutputConfig) -> Result<Settled, StoreError> {
    let path = history_path(output);
    match std::fs::symlink_metadata(&path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Settled::default()),
        _ => History::open(&path)?.settle(false),
    }
}

/// Writes `record` as `output` says: offsets file, backup, history line.
pub fn write_calibration(
    output: &OutputConfig,
    record: &CalibrationRecord,
) -> Result<WrittenFiles, StoreError> {
    write_calibration_observed(output, record, |_| {})
}

/// [`write_calibration`], calling `after` once each step is done. Public for the kill tests
/// (tests/store.rs stops a writer at a chosen step and kills it there); the daemon passes
/// nothing.
pub fn write_calibration_observed(
    output: &OutputConfig,
    record: &CalibrationRecord,
    mut after: impl FnMut(WriteStep),
) -> Result<WrittenFiles, StoreError> {
    let path = output.path.as_path();
    check_output(output)?;
    let text = offsets_text(output.format, path, record)?;
    let history_file = history_path(output);
    let mut history = History::open(&history_file)?;
    history.settle(false)?;
    let staged = Staged::new(path, text.as_bytes())?;
    let entry = HistoryEntry::new(record, path, output.format, text.as_bytes());
    if let Err(e) = history.append(&entry) {
        staged.discard();
        return Err(e);
    }
    after(WriteStep::Pending);
    let backup = output.backup.then(|| backup_path(path));
    let backed_up = match backup.as_deref().map(|b| staged.back_up(b)) {
        Some(Err(e)) => {
            staged.discard();
            // Best effort: the line is then aborted, else the next write settles it.
            let _ = history.settle(false);
            return Err(e);
        }
        Some(Ok(true)) => {
            after(WriteStep::BackedUp);
            true
        }
        _ => false,
    };
    if let Err(e) = staged.commit() {
        // The file may be in place (only the directory's sync failed): settling tells.
        let _ = history.settle(false);
        return Err(e);
    }
    after(WriteStep::Replaced);
    history.settle(true)?;
    after(WriteStep::Settled);
    tracing::debug!(file = %path.display(), history = %history_file.display(), "offsets written");
    Ok(WrittenFiles {
        offsets: path.to_path_buf(),
        backup: backup.filter(|_| backed_up),
        history: history_file,
    })
}

/// The offsets file's new text in `format`, keeping what the format keeps of the file at
/// `path` being replaced.
fn offsets_text(
    format: OutputFormat,
    path: &Path,
    record: &CalibrationRecord,
) -> Result<String, StoreError> {
    let unwritable = |problem: TeamFileError| StoreError::Format(problem.to_string());
    Ok(match format {
        OutputFormat::Toml => OffsetsFile::of_record(record).to_toml()?,
        OutputFormat::Bhuman => {
            let existing = read_existing(path, BhumanCalibration::parse)?;
            BhumanCalibration::of_record(record, existing.as_ref())
                .to_cfg()
                .map_err(unwritable)?
        }
        OutputFormat::Hulks => {
            check_head(path, record)?;
            read_existing(path, HulksParameters::parse)?
                .unwrap_or_default()
                .with_record(record)
                .map_err(unwritable)?
                .to_json()
        }
        OutputFormat::Naoth => read_existing(path, NaothOffsets::parse)?
            .unwrap_or_default()
            .with_record(record)
            .map_err(unwritable)?
            .to_cfg(),
    })
}

/// Refuses to write into the HULKs file of another head than the robot's, when its head id
/// is known: HULKs would load the calibration on the wrong robot.
fn check_head(path: &Path, record: &CalibrationRecord) -> Result<(), StoreError> {
    match (hulks::head_id_of(path), record.head_id.as_deref()) {
        (Some(file), Some(robot)) if file != robot => Err(StoreError::Misnamed {
            path: path.to_path_buf(),
            problem: format!(
                "that file belongs to head {file}, but this robot's head is {robot}: set \
                 [output] path to head.{robot}.json"
            ),
        }),
        _ => Ok(()),
    }
}

/// The file being replaced, read by `parse`, if there is one.
fn read_existing<T>(
    path: &Path,
    parse: impl FnOnce(&str) -> Result<T, TeamFileError>,
) -> Result<Option<T>, StoreError> {
    let bytes = match read_regular(path, MAX_OFFSETS_BYTES) {
        Ok(Some(bytes)) => bytes,
        Ok(None) => return Ok(None),
        Err(cause) => {
            return Err(StoreError::Io {
                path: path.to_path_buf(),
                step: "reading the existing file",
                cause,
            })
        }
    };
    let existing = |problem: String| StoreError::Existing {
        path: path.to_path_buf(),
        problem,
    };
    let text = String::from_utf8(bytes).map_err(|_| existing("it is not UTF-8 text".into()))?;
    parse(&text).map(Some).map_err(|e| existing(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::test_support::{offset, output_in, record_of};
    use std::panic::{catch_unwind, AssertUnwindSafe};

    fn record(yaw_deg: f64) -> CalibrationRecord {
        record_of(offset(yaw_deg, 0.0, 0.0), None)
    }

    /// Each line's state and sha256.
    fn lines(output: &OutputConfig) -> Vec<(String, String)> {
        std::fs::read_to_string(history_path(output))
            .unwrap()
            .lines()
            .map(|l| {
                let v: serde_json::Value = serde_json::from_str(l).unwrap();
                (
                    v["state"].as_str().unwrap().into(),
                    v["sha256"].as_str().unwrap().into(),
                )
            })
            .collect()
    }

    /// The invariant: the offsets file on disk has a line with its sha256 that is not
    /// aborted.
    fn file_has_its_line(output: &OutputConfig) -> Result<(), String> {
        let digest = super::super::sha256_hex(&std::fs::read(&output.path).unwrap());
        let lines = lines(output);
        match lines.iter().find(|(_, d)| *d == digest) {
            Some((state, _)) if state != "aborted" => Ok(()),
            found => Err(format!(
                "no line for the file on disk: {found:?} in {lines:?}"
            )),
        }
    }

    /// A writer stopped after each step (by a panic in the observer: like a kill, nothing
    /// is cleaned up) never leaves a calibration without its line, and the next write
    /// settles the stopped one's line by what is on disk.
    #[test]
    fn a_writer_stopped_after_any_step_leaves_no_calibration_without_its_line() {
        use WriteStep::*;
        for format in [
            OutputFormat::Toml,
            OutputFormat::Bhuman,
            OutputFormat::Hulks,
            OutputFormat::Naoth,
        ] {
            for (stop, then) in [
                (Pending, "aborted"),
                (BackedUp, "aborted"),
                (Replaced, "written"),
                (Settled, "written"),
            ] {
                let dir = tempfile::tempdir().unwrap();
                let out = output_in(dir.path(), "head.H1.json", format);
                write_calibration(&out, &record(0.1)).unwrap();
                let stopped = catch_unwind(AssertUnwindSafe(|| {
                    write_calibration_observed(&out, &record(0.2), |s| {
                        if s == stop {
                            panic!("stopped after {s:?} (a simulated kill)");
                        }
                    })
                }));
                assert!(
                    stopped.is_err(),
                    "{format:?} {stop:?}: the observer was not called"
                );
                file_has_its_line(&out).unwrap_or_else(|e| panic!("{format:?} {stop:?}: {e}"));
                let last = if stop == Settled {
                    "written"
                } else {
                    "pending"
                };
                assert_eq!(lines(&out)[1].0, last, "{format:?} {stop:?}");

                // A start-up settles it (the TOML cases), or else the next write does.
                if format == OutputFormat::Toml {
                    let settled = settle_history(&out).unwrap();
                    let pending = usize::from(stop != Settled);
                    let written = usize::from(then == "written") * pending;
                    assert_eq!(
                        (settled.written, settled.aborted),
                        (written, pending - written)
                    );
                }
                write_calibration(&out, &record(0.3)).unwrap();
                file_has_its_line(&out).unwrap();
                let states: Vec<String> = lines(&out).into_iter().map(|(s, _)| s).collect();
                assert_eq!(states, ["written", then, "written"], "{format:?} {stop:?}");
            }
        }
    }

    #[test]
    fn a_failed_write_leaves_its_line_aborted_and_the_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let out = OutputConfig {
            path: dir.path().join("offsets.toml"),
            format: OutputFormat::Toml,
            backup: false,
            history: None,
        };
        write_calibration(&out, &record(0.1)).unwrap();
        let old = std::fs::read(&out.path).unwrap();
        // A directory swapped in after the checks: the rename fails.
        let e = write_calibration_observed(&out, &record(0.2), |s| {
            if s == WriteStep::Pending {
                std::fs::remove_file(&out.path).unwrap();
                std::fs::create_dir(&out.path).unwrap();
            }
        })
        .unwrap_err();
        assert!(matches!(e, StoreError::NotAFile(_)), "{e}");
        std::fs::remove_dir(&out.path).unwrap();
        std::fs::write(&out.path, &old).unwrap();
        let states: Vec<String> = lines(&out).into_iter().map(|(s, _)| s).collect();
        assert_eq!(states, ["written", "aborted"]);
        file_has_its_line(&out).unwrap();
    }

    #[test]
    fn a_hulks_file_of_another_head_or_no_head_is_refused_and_left_alone() {
        let dir = tempfile::tempdir().unwrap();
        let out = output_in(
            dir.path(),
            "head.P0000074A04S8C700011.json",
            OutputFormat::Hulks,
        );
        let theirs = "{\"player_number\": \"Two\"}\n";
        std::fs::write(&out.path, theirs).unwrap();
        let mut other = record(0.4);
        other.head_id = Some("P0000074A09S31T00003".into());
        let e = write_calibration(&out, &other).unwrap_err();
        assert!(
            e.to_string().ends_with(
                "that file belongs to head P0000074A04S8C700011, but this robot's head is \
                 P0000074A09S31T00003: set [output] path to head.P0000074A09S31T00003.json"
            ),
            "{e}"
        );
        assert_eq!(std::fs::read_to_string(&out.path).unwrap(), theirs);
        assert!(!history_path(&out).exists());

        let mut own = other;
        own.head_id = Some("P0000074A04S8C700011".into());
        write_calibration(&out, &own).unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out.path).unwrap()).unwrap();
        assert_eq!(v["player_number"], "Two");
        assert_eq!(lines(&out).len(), 1);

        let misnamed = OutputConfig {
            path: dir.path().join("offsets.json"),
            ..out
        };
        let e = check_output(&misnamed).unwrap_err();
        assert!(e.to_string().contains("HULKs reads only"), "{e}");
    }

    #[test]
    fn an_unreadable_team_file_is_refused_with_its_line_and_left_alone() {
        for (format, name, text) in [
            (OutputFormat::Hulks, "head.H1.json", "{\n  \"a\": ,\n}\n"),
            (
                OutputFormat::Naoth,
                "CameraMatrixOffset.cfg",
                "[CameraMatrixOffset]\nhead_rot.x=x\n",
            ),
        ] {
            let dir = tempfile::tempdir().unwrap();
            let out = output_in(dir.path(), name, format);
            std::fs::write(&out.path, text).unwrap();
            let e = write_calibration(&out, &record(0.1)).unwrap_err();
            let shown = e.to_string();
            assert!(matches!(e, StoreError::Existing { .. }), "{shown}");
            assert!(shown.contains("(line 2: "), "{shown}");
            assert!(
                shown.contains(name)
                    && shown.ends_with("fix it or move it away to start from zero"),
                "{shown}"
            );
            assert_eq!(std::fs::read_to_string(&out.path).unwrap(), text);
        }
    }
}
