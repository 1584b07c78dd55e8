//! The offsets file: a calibration written as TOML, atomically, so that a robot or a team's
//! tooling reading it sees either the old file or the new one, never a torn one, and a failed
//! write leaves the old calibration untouched.
//!
//! Atomic replacement: a temporary file in the same directory (same file system, so the
//! rename is atomic), written, fsynced, renamed over the target, then the directory fsynced so
//! the rename survives a power cut. On any error the temporary file is removed.
//!
//! The format, in the units of CONVENTIONS:
//! ```toml
//! calibrated_at = "2025-07-14T09:30:12Z"   # RFC 3339, UTC
//! source = "samples/penalty-area/scene.toml"
//! [offsets]        # T_world_camera_true = T_world_camera_nominal · T_offset
//! yaw_deg = 0.9
//! pitch_deg = -1.2
//! roll_deg = 0.3
//! translation_mm = [0.0, 0.0, 0.0]
//! [sigma]          # 1σ of each value above, same keys
//! yaw_deg = 0.02
//! pitch_deg = 0.01
//! roll_deg = 0.02
//! translation_mm = [0.0, 0.0, 0.0]
//! [quality]
//! reprojection_rms_px = 0.31
//! points = 48
//! views_used = 1
//! [placement]      # only with [fit] placement = "free"
//! correction_mm = [12.0, -3.0]
//! sigma_mm = [2.0, 2.0]
//! ```

use crate::calibration::Calibration;
use crate::report::{OffsetJson, QualityJson};
use serde::Serialize;
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

/// Why the offsets file was not written. The old file, if any, is untouched.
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
    /// The record could not be formatted as TOML.
    #[error("cannot format offsets as TOML: {0}")]
    Format(String),
}

/// The offsets file's content.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OffsetsFile {
    /// When it was measured (RFC 3339, UTC).
    pub calibrated_at: String,
    /// The scene file it was measured from.
    pub source: String,
    /// The offset.
    pub offsets: OffsetJson,
    /// 1σ of each offset value.
    pub sigma: OffsetJson,
    /// Fit quality.
    pub quality: QualityJson,
    /// Placement correction, with placement free.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementRecord>,
}

/// The fitted shift of the robot on the ground.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlacementRecord {
    /// (dx, dy) in the world (mm).
    pub correction_mm: [f64; 2],
    /// Their 1σ (mm).
    pub sigma_mm: [f64; 2],
}

impl OffsetsFile {
    /// The record of a calibration measured from `source` at `at`.
    pub fn new(calibration: &Calibration, source: &Path, at: SystemTime) -> Self {
        Self {
            calibrated_at: rfc3339_utc(at),
            source: source.display().to_string(),
            offsets: OffsetJson::of_offset(&calibration.offset),
            sigma: OffsetJson::of_sigma(&calibration.sigma),
            quality: QualityJson::of(&calibration.quality),
            placement: calibration
                .placement_mm
                .map(|correction_mm| PlacementRecord {
                    correction_mm,
                    sigma_mm: calibration.placement_sigma_mm.unwrap_or([0.0; 2]),
                }),
        }
    }

    /// The file's text.
    pub fn to_toml(&self) -> Result<String, StoreError> {
        let body = toml::to_string(self).map_err(|e| StoreError::Format(e.to_string()))?;
        Ok(format!(
            "# nao-camcal camera offsets: T_world_camera_true = T_world_camera_nominal · T_offset\n{body}"
        ))
    }
}

/// Fails early when `path` cannot be a file to write: its directory is missing.
pub fn check_target(path: &Path) -> Result<(), StoreError> {
    let dir = directory_of(path);
    if dir.is_dir() {
        Ok(())
    } else {
        Err(StoreError::NoDirectory {
            path: path.to_path_buf(),
            dir: dir.to_path_buf(),
        })
    }
}

/// Writes the calibration to `path` atomically.
pub fn write_offsets(
    path: &Path,
    calibration: &Calibration,
    source: &Path,
    at: SystemTime,
) -> Result<(), StoreError> {
    let text = OffsetsFile::new(calibration, source, at).to_toml()?;
    write_atomically(path, text.as_bytes())
}

fn directory_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Replaces `path` with `contents` atomically; on error `path` is untouched and no
/// temporary file remains.
pub fn write_atomically(path: &Path, contents: &[u8]) -> Result<(), StoreError> {
    replace_with(path, |file| file.write_all(contents))
}

/// [`write_atomically`] with the writing step given, so tests can make it fail.
fn replace_with(
    path: &Path,
    write: impl FnOnce(&mut File) -> std::io::Result<()>,
) -> Result<(), StoreError> {
    check_target(path)?;
    let dir = directory_of(path);
    let io = |step: &'static str| {
        move |cause| StoreError::Io {
            path: path.to_path_buf(),
            step,
            cause,
        }
    };
    let temp = temp_path(path, dir);
    let mut file = OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&temp)
        .map_err(io("creating the temporary file"))?;
    let written = write(&mut file)
        .map_err(io("writing the temporary file"))
        .and_then(|()| file.sync_all().map_err(io("syncing the temporary file")))
        .and_then(|()| {
            drop(file);
            fs::rename(&temp, path).map_err(io("renaming the temporary file over it"))
        });
    if let Err(e) = written {
        // Best effort: the error that matters is the one above.
        let _ = fs::remove_file(&temp);
        return Err(e);
    }
    // The new file is in place; make the rename durable.
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(io("syncing the directory"))
}

fn temp_path(path: &Path, dir: &Path) -> PathBuf {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "offsets".to_string());
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    dir.join(format!(".{name}.tmp-{}-{n}", std::process::id()))
}

/// A time as RFC 3339 in UTC, to the second: `2025-07-14T09:30:12Z`. Times before 1970
/// print as the epoch.
pub fn rfc3339_utc(t: SystemTime) -> String {
    let secs = t
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Days since 1970-01-01 to (year, month, day) in the proleptic Gregorian calendar
/// (H. Hinnant, "chrono-Compatible Low-Level Date Algorithms", `civil_from_days`).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::{OffsetSigma, Quality};
    use crate::geometry::Offset;
    use std::time::Duration;

    fn calibration(yaw_deg: f64) -> Calibration {
        Calibration {
            offset: Offset {
                yaw_deg,
                ..Offset::ZERO
            },
            sigma: OffsetSigma {
                yaw_deg: 0.02,
                pitch_deg: 0.01,
                roll_deg: 0.02,
                translation_mm: [0.0; 3],
            },
            placement_mm: None,
            placement_sigma_mm: None,
            quality: Quality {
                reprojection_rms_px: 0.31,
                points: 48,
                views_used: 1,
            },
            views: Vec::new(),
        }
    }

    fn leftovers(dir: &Path) -> Vec<String> {
        fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".tmp-"))
            .collect()
    }

    #[test]
    fn timestamps_are_rfc3339_utc() {
        assert_eq!(rfc3339_utc(UNIX_EPOCH), "1970-01-01T00:00:00Z");
        let t = UNIX_EPOCH + Duration::from_secs(951_827_696); // leap day 2000
        assert_eq!(rfc3339_utc(t), "2000-02-29T12:34:56Z");
        let t = UNIX_EPOCH + Duration::from_secs(1_767_225_599);
        assert_eq!(rfc3339_utc(t), "2025-12-31T23:59:59Z");
    }

    #[test]
    fn write_then_overwrite_replaces_the_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("offsets.toml");
        let source = Path::new("scene.toml");
        write_offsets(&path, &calibration(0.9), source, UNIX_EPOCH).unwrap();
        let first = fs::read_to_string(&path).unwrap();
        let parsed: toml::Table = toml::from_str(&first).unwrap();
        assert_eq!(parsed["offsets"]["yaw_deg"].as_float(), Some(0.9));
        assert_eq!(parsed["sigma"]["pitch_deg"].as_float(), Some(0.01));
        assert_eq!(parsed["quality"]["points"].as_integer(), Some(48));
        assert_eq!(parsed["source"].as_str(), Some("scene.toml"));
        assert_eq!(
            parsed["calibrated_at"].as_str(),
            Some("1970-01-01T00:00:00Z")
        );
        assert!(parsed.get("placement").is_none());
        write_offsets(&path, &calibration(-0.4), source, UNIX_EPOCH).unwrap();
        let parsed: toml::Table = toml::from_str(&fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(parsed["offsets"]["yaw_deg"].as_float(), Some(-0.4));
        assert!(leftovers(dir.path()).is_empty());
    }

    #[test]
    fn a_missing_directory_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("nope").join("offsets.toml");
        let e = write_atomically(&path, b"x").unwrap_err();
        assert!(matches!(e, StoreError::NoDirectory { .. }), "{e}");
        assert!(e.to_string().contains("does not exist"), "{e}");
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_intact() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("offsets.toml");
        fs::write(&path, "old = true\n").unwrap();
        fs::set_permissions(dir.path(), fs::Permissions::from_mode(0o555)).unwrap();
        // Root (as in CI containers) ignores directory permissions: then only the injected
        // failure below shows the clean-up.
        let privileged = fs::write(dir.path().join("probe"), "").is_ok();
        let result = write_offsets(&path, &calibration(0.9), Path::new("s.toml"), UNIX_EPOCH);
        fs::set_permissions(dir.path(), fs::Permissions::from_mode(0o755)).unwrap();
        if privileged {
            fs::remove_file(dir.path().join("probe")).unwrap();
            fs::write(&path, "old = true\n").unwrap();
        } else {
            let e = result.unwrap_err();
            assert!(e.to_string().contains("creating the temporary file"), "{e}");
            assert_eq!(fs::read_to_string(&path).unwrap(), "old = true\n");
        }
        let e = replace_with(&path, |f| {
            f.write_all(b"half")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "cannot write offsets to {}: writing the temporary file failed: disk full",
                path.display()
            )
        );
        assert_eq!(fs::read_to_string(&path).unwrap(), "old = true\n");
        assert!(leftovers(dir.path()).is_empty());
    }
}
