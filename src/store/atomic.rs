//! Atomic replacement of a file, with the previous one kept as a backup.
//!
//! A temporary file in the target's directory (same file system, so the rename is atomic) is
//! written and fsynced; the old file is hard-linked (or, where links fail, copied and fsynced)
//! to a second temporary name that is renamed over `<path>.bak`; then the new file is renamed
//! over the target and the directory fsynced so both renames survive a power cut. Whoever
//! reads the target, or the backup, at any moment sees a whole file: the old one or the new
//! one. On any error the temporaries are removed and the target is untouched.
//!
//! A writer killed mid-way leaves only a temporary behind; the next write removes temporaries
//! whose process is gone.

use super::StoreError;
use std::ffi::OsString;
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};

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

/// Replaces `path` with `contents` atomically; on error `path` is untouched and no
/// temporary file remains.
pub fn write_atomically(path: &Path, contents: &[u8]) -> Result<(), StoreError> {
    replace_with(path, None, |file| file.write_all(contents)).map(|_| ())
}

/// The backup of `path`: `<path>.bak`.
pub fn backup_path(path: &Path) -> PathBuf {
    with_suffix(path, ".bak")
}

/// `path` with `suffix` appended to its file name.
pub(super) fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let mut name: OsString = path.file_name().unwrap_or_default().to_os_string();
    name.push(suffix);
    path.with_file_name(name)
}

pub(super) fn directory_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Replaces `path` with what `write` puts in a new file; with `backup`, the file it replaces
/// (if any) becomes that backup first. Returns whether a backup was made.
pub(super) fn replace_with(
    path: &Path,
    backup: Option<&Path>,
    write: impl FnOnce(&mut File) -> std::io::Result<()>,
) -> Result<bool, StoreError> {
    check_target(path)?;
    let dir = directory_of(path);
    remove_stale_temporaries(path);
    let io = |step: &'static str| {
        move |cause| StoreError::Io {
            path: path.to_path_buf(),
            step,
            cause,
        }
    };
    let temp = temp_path(path);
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
            match backup {
                Some(backup) => keep_backup(path, backup),
                None => Ok(false),
            }
        })
        .and_then(|backed_up| {
            fs::rename(&temp, path).map_err(io("renaming the temporary file over it"))?;
            Ok(backed_up)
        });
    let backed_up = match written {
        Ok(b) => b,
        Err(e) => {
            // Best effort: the error that matters is the one above.
            let _ = fs::remove_file(&temp);
            return Err(e);
        }
    };
    // The new file is in place; make the renames durable.
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(io("syncing the directory"))?;
    Ok(backed_up)
}

/// Makes the current `path`, if there is one, the new `backup`, atomically.
fn keep_backup(path: &Path, backup: &Path) -> Result<bool, StoreError> {
    let io = |step: &'static str| {
        move |cause| StoreError::Io {
            path: path.to_path_buf(),
            step,
            cause,
        }
    };
    match fs::symlink_metadata(path) {
        Ok(_) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return Err(io("reading the old file")(e)),
    }
    let temp = temp_path(backup);
    let linked = fs::hard_link(path, &temp).or_else(|_| copy_synced(path, &temp));
    let renamed = linked
        .map_err(io("copying the old file to the backup"))
        .and_then(|()| fs::rename(&temp, backup).map_err(io("renaming the backup into place")));
    if let Err(e) = renamed {
        let _ = fs::remove_file(&temp);
        return Err(e);
    }
    // When a writer was killed between making the backup and renaming its new file in, the
    // backup and the file are one inode; rename(2) then succeeds doing nothing and leaves
    // our link behind.
    if fs::symlink_metadata(&temp).is_ok() {
        let _ = fs::remove_file(&temp);
    }
    Ok(true)
}

/// For file systems without hard links: a copy, on disk before it is renamed.
fn copy_synced(from: &Path, to: &Path) -> std::io::Result<()> {
    let mut source = File::open(from)?;
    let mut target = OpenOptions::new().write(true).create_new(true).open(to)?;
    std::io::copy(&mut source, &mut target)?;
    target.sync_all()
}

const TEMP_MARK: &str = ".tmp-";

/// `.<name>.tmp-<pid>-<n>` beside `path`: hidden, unique in this process, and naming the
/// process so that a later write can tell a dead writer's leftovers.
fn temp_path(path: &Path) -> PathBuf {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    directory_of(path).join(format!(".{name}{TEMP_MARK}{}-{n}", std::process::id()))
}

/// Removes temporaries of `path` and of its backup left by writers that no longer run.
fn remove_stale_temporaries(path: &Path) {
    let Some(name) = path.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return;
    };
    let Ok(entries) = fs::read_dir(directory_of(path)) else {
        return;
    };
    let prefixes = [
        format!(".{name}{TEMP_MARK}"),
        format!(".{name}.bak{TEMP_MARK}"),
    ];
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let file_name = file_name.to_string_lossy();
        let pid = prefixes
            .iter()
            .find_map(|p| file_name.strip_prefix(p.as_str()))
            .and_then(|rest| rest.split('-').next())
            .and_then(|pid| pid.parse::<libc::pid_t>().ok());
        if let Some(pid) = pid {
            if pid > 0 && !process_runs(pid) {
                tracing::debug!(file = %file_name, "removing a dead writer's temporary file");
                let _ = fs::remove_file(entry.path());
            }
        }
    }
}

fn process_runs(pid: libc::pid_t) -> bool {
    // SAFETY: kill with signal 0 only checks whether the process exists; it sends nothing.
    let status = unsafe { libc::kill(pid, 0) };
    status == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A killed writer can leave the backup and the file as one inode; the next backup must
    /// not leave its temporary link behind (rename of two links to one file does nothing).
    #[test]
    fn a_backup_that_is_the_file_itself_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("offsets.toml");
        let backup = dir.path().join("offsets.toml.bak");
        fs::write(&path, "old\n").unwrap();
        fs::hard_link(&path, &backup).unwrap();
        assert!(keep_backup(&path, &backup).unwrap());
        assert!(
            leftovers(dir.path()).is_empty(),
            "{:?}",
            leftovers(dir.path())
        );
        assert_eq!(fs::read_to_string(&backup).unwrap(), "old\n");
    }

    pub(crate) fn leftovers(dir: &Path) -> Vec<String> {
        fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(TEMP_MARK))
            .collect()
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
    fn a_failed_write_leaves_the_old_file_and_its_backup_intact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("offsets.toml");
        let backup = backup_path(&path);
        fs::write(&path, "old = true\n").unwrap();
        fs::write(&backup, "older = true\n").unwrap();
        let e = replace_with(&path, Some(&backup), |f| {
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
        assert_eq!(fs::read_to_string(&backup).unwrap(), "older = true\n");
        assert!(leftovers(dir.path()).is_empty());
    }

    #[test]
    fn the_replaced_file_becomes_the_backup() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("offsets.toml");
        let backup = backup_path(&path);
        assert!(!replace_with(&path, Some(&backup), |f| f.write_all(b"1")).unwrap());
        assert!(!backup.exists(), "nothing to back up on the first write");
        assert!(replace_with(&path, Some(&backup), |f| f.write_all(b"2")).unwrap());
        assert!(replace_with(&path, Some(&backup), |f| f.write_all(b"3")).unwrap());
        assert_eq!(fs::read_to_string(&path).unwrap(), "3");
        assert_eq!(fs::read_to_string(&backup).unwrap(), "2");
        assert!(leftovers(dir.path()).is_empty());
    }

    #[test]
    fn temporaries_of_dead_writers_are_removed_and_live_ones_kept() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("offsets.toml");
        // pid_max is at most 2^22: this pid never runs.
        let dead = dir.path().join(".offsets.toml.tmp-99999999-0");
        let dead_backup = dir.path().join(".offsets.toml.bak.tmp-99999999-3");
        let live = dir
            .path()
            .join(format!(".offsets.toml.tmp-{}-77", std::process::id()));
        let other = dir.path().join(".other.toml.tmp-99999999-0");
        for p in [&dead, &dead_backup, &live, &other] {
            fs::write(p, "torn").unwrap();
        }
        write_atomically(&path, b"new").unwrap();
        assert!(!dead.exists() && !dead_backup.exists());
        assert!(live.exists(), "a running writer's temporary stays");
        assert!(other.exists(), "another file's temporaries are not ours");
    }
}
