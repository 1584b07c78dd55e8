//! Atomic replacement of a file, with the previous one kept as a backup.
//!
//! [`Staged::new`] writes the new content to a temporary file in the target's directory
//! (same file system, so the rename is atomic), with the mode and (where the process may)
//! the owner of the file it will replace, and fsyncs it. [`Staged::back_up`] hard-links the
//! old file (or, where links fail, copies it with its mode and fsyncs the copy) to a second
//! temporary that is renamed over `<path>.bak`. [`Staged::commit`] renames the new file over
//! the target and fsyncs the directory so both renames survive a power cut. Whoever reads
//! the target, or the backup, at any moment sees a whole file: the old one or the new one.
//! On any error the temporaries are removed and the target is untouched.
//!
//! Which file is replaced, and that it may be (a regular file or none; links are followed
//! and kept): see the `target` module.
//!
//! A writer killed mid-way leaves only a temporary behind; the next write removes temporaries
//! whose process is gone.
//!
//! Why the temporaries are not `tempfile`'s: a killed writer never runs a `NamedTempFile`'s
//! removal on drop, so what cleans up is the next write, by the writer's pid in each name
//! (a dead writer's leftover, not a live writer's file in progress). The backup's temporary
//! is a hard link to the old file, which `tempfile` cannot make (it only creates new files),
//! so this module needs its own pid-carrying names anyway; `tempfile` could make only the new
//! file's (with the pid in a prefix, the mode set and removal on drop turned off, since a
//! staged file stays on disk between the steps of `record::WriteStep`), which is what the
//! dozen lines of `Staged::new` do now. One naming scheme keeps the cleanup one rule.

use super::target::{directory_of, resolve, resolve_in_directory, Role, Target};
use super::StoreError;
use std::ffi::OsString;
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::os::unix::fs::{MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};

/// Fails early when `path` cannot be an offsets file to write: its directory is missing, or
/// it (or what its links name) is not a regular file.
pub fn check_target(path: &Path) -> Result<(), StoreError> {
    resolve_in_directory(path, Role::Offsets).map(|_| ())
}

/// Replaces `path` with `contents` atomically; on error `path` is untouched and no
/// temporary file remains.
pub fn write_atomically(path: &Path, contents: &[u8]) -> Result<(), StoreError> {
    Staged::new(path, contents)?.commit()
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

/// A new file written beside the one it will replace, not yet in place.
///
/// Nothing is cleaned up on drop: a writer that stops between two steps leaves what a
/// killed one would, and the callers remove the temporary with [`Staged::discard`] on errors.
#[derive(Debug)]
pub(super) struct Staged {
    /// The configured path, for errors.
    path: PathBuf,
    /// The file replaced (links followed), and what it was.
    target: Target,
    temp: PathBuf,
}

impl Staged {
    /// Writes `contents` to a temporary beside the file `path` names, fsynced.
    pub(super) fn new(path: &Path, contents: &[u8]) -> Result<Self, StoreError> {
        let target = resolve_in_directory(path, Role::Offsets)?;
        remove_stale_temporaries(&target.path);
        let temp = temp_path(&target.path);
        let mode = target.existing.as_ref().map(|m| m.mode() & 0o7777);
        let mut file = OpenOptions::new()
            .write(true)
            .create_new(true)
            // Never more open than the old file, not even for a moment.
            .mode(mode.map_or(0o666, |m| m & 0o777))
            .open(&temp)
            .map_err(io(path, "creating the temporary file"))?;
        let written = keep_owner_and_mode(&file, target.existing.as_ref())
            .map_err(io(path, "giving the temporary file the old file's mode"))
            .and_then(|()| {
                file.write_all(contents)
                    .map_err(io(path, "writing the temporary file"))
            })
            .and_then(|()| {
                file.sync_all()
                    .map_err(io(path, "syncing the temporary file"))
            });
        match written {
            Ok(()) => Ok(Self {
                path: path.to_path_buf(),
                target,
                temp,
            }),
            Err(e) => {
                // Best effort: the error that matters is the one above.
                let _ = fs::remove_file(&temp);
                Err(e)
            }
        }
    }

    /// Makes the file to be replaced, if there is one, the new `backup` (links followed),
    /// atomically. Returns whether there was one.
    pub(super) fn back_up(&self, backup: &Path) -> Result<bool, StoreError> {
        let Some(old) = &self.target.existing else {
            return Ok(false);
        };
        let backup = resolve_in_directory(backup, Role::Backup)?;
        remove_stale_temporaries(&backup.path);
        let path = self.path.as_path();
        let temp = temp_path(&backup.path);
        let linked = fs::hard_link(&self.target.path, &temp)
            .or_else(|_| copy_synced(&self.target.path, &temp, old));
        let renamed = linked
            .map_err(io(path, "copying the old file to the backup"))
            .and_then(|()| {
                fs::rename(&temp, &backup.path).map_err(io(path, "renaming the backup into place"))
            });
        if let Err(e) = renamed {
            let _ = fs::remove_file(&temp);
            return Err(e);
        }
        // When a writer was killed between making the backup and renaming its new file in,
        // the backup and the file are one inode; rename(2) then succeeds doing nothing and
        // leaves our link behind.
        if fs::symlink_metadata(&temp).is_ok() {
            let _ = fs::remove_file(&temp);
        }
        Ok(true)
    }

    /// Puts the new file in place and makes the renames durable. When only the directory's
    /// fsync fails, the new file is in place (and the error says "syncing the directory").
    pub(super) fn commit(self) -> Result<(), StoreError> {
        let path = self.path.as_path();
        // The target may have changed kind since it was staged: look again just before.
        let renamed = resolve(path, Role::Offsets).and_then(|_| {
            fs::rename(&self.temp, &self.target.path)
                .map_err(io(path, "renaming the temporary file over it"))
        });
        if let Err(e) = renamed {
            let _ = fs::remove_file(&self.temp);
            return Err(e);
        }
        File::open(directory_of(&self.target.path))
            .and_then(|d| d.sync_all())
            .map_err(io(path, "syncing the directory"))
    }

    /// Removes the temporary: the write is given up.
    pub(super) fn discard(self) {
        let _ = fs::remove_file(&self.temp);
    }
}

/// The error of a failed `step` in writing `path`.
fn io<'p>(path: &'p Path, step: &'static str) -> impl FnOnce(std::io::Error) -> StoreError + 'p {
    move |cause| StoreError::Io {
        path: path.to_path_buf(),
        step,
        cause,
    }
}

/// Gives `file` the owner (where the process may change it) and the mode of `old`.
fn keep_owner_and_mode(file: &File, old: Option<&fs::Metadata>) -> std::io::Result<()> {
    let Some(old) = old else {
        return Ok(());
    };
    // Owner first: changing it may clear set-id bits. Without the right to give a file away
    // (not root, another owner) the new file stays ours, as any editor's would.
    match std::os::unix::fs::fchown(file, Some(old.uid()), Some(old.gid())) {
        Ok(()) => {}
        Err(e) if e.raw_os_error() == Some(libc::EPERM) => {}
        Err(e) => return Err(e),
    }
    file.set_permissions(fs::Permissions::from_mode(old.mode() & 0o7777))
}

/// For file systems without hard links: a copy with the old file's owner and mode, on disk
/// before it is renamed.
fn copy_synced(from: &Path, to: &Path, old: &fs::Metadata) -> std::io::Result<()> {
    let mut source = File::open(from)?;
    let mut target = OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(old.mode() & 0o777)
        .open(to)?;
    keep_owner_and_mode(&target, Some(old))?;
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
    use std::os::unix::fs::symlink;

    /// Stages `contents` for `path`, backs the old file up to `backup`, commits.
    fn replace(path: &Path, backup: &Path, contents: &str) -> Result<bool, StoreError> {
        let staged = Staged::new(path, contents.as_bytes())?;
        match staged.back_up(backup) {
            Ok(backed_up) => staged.commit().map(|()| backed_up),
            Err(e) => {
                staged.discard();
                Err(e)
            }
        }
    }

    /// A killed writer can leave the backup and the file as one inode; the next backup must
    /// not leave its temporary link behind (rename of two links to one file does nothing).
    #[test]
    fn a_backup_that_is_the_file_itself_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("offsets.toml");
        let backup = dir.path().join("offsets.toml.bak");
        fs::write(&path, "old\n").unwrap();
        fs::hard_link(&path, &backup).unwrap();
        let staged = Staged::new(&path, b"new").unwrap();
        assert!(staged.back_up(&backup).unwrap());
        staged.discard();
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
    fn a_failed_backup_leaves_the_old_file_and_its_backup_intact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("offsets.toml");
        fs::write(&path, "old = true\n").unwrap();
        // A backup in a folder that does not exist cannot be made.
        let backup = dir.path().join("gone").join("offsets.toml.bak");
        let e = replace(&path, &backup, "new").unwrap_err();
        assert!(matches!(e, StoreError::NoDirectory { .. }), "{e}");
        assert_eq!(fs::read_to_string(&path).unwrap(), "old = true\n");
        assert!(leftovers(dir.path()).is_empty());
    }

    #[test]
    fn the_replaced_file_becomes_the_backup() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("offsets.toml");
        let backup = backup_path(&path);
        assert!(!replace(&path, &backup, "1").unwrap());
        assert!(!backup.exists(), "nothing to back up on the first write");
        assert!(replace(&path, &backup, "2").unwrap());
        assert!(replace(&path, &backup, "3").unwrap());
        assert_eq!(fs::read_to_string(&path).unwrap(), "3");
        assert_eq!(fs::read_to_string(&backup).unwrap(), "2");
        assert!(leftovers(dir.path()).is_empty());
    }

    #[test]
    fn the_new_file_and_a_copied_backup_keep_the_old_mode() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("offsets.toml");
        fs::write(&path, "old").unwrap();
        fs::set_permissions(&path, fs::Permissions::from_mode(0o600)).unwrap();
        let old = fs::metadata(&path).unwrap();
        write_atomically(&path, b"new").unwrap();
        let mode = |p: &Path| fs::metadata(p).unwrap().mode() & 0o7777;
        assert_eq!(mode(&path), 0o600);
        assert_eq!(fs::metadata(&path).unwrap().uid(), old.uid());
        let copy = dir.path().join("copy");
        copy_synced(&path, &copy, &fs::metadata(&path).unwrap()).unwrap();
        assert_eq!(mode(&copy), 0o600);
        assert_eq!(fs::read_to_string(&copy).unwrap(), "new");
    }

    #[test]
    fn a_link_is_kept_and_the_file_it_names_replaced_in_its_own_directory() {
        let dir = tempfile::tempdir().unwrap();
        fs::create_dir(dir.path().join("framework")).unwrap();
        let real = dir.path().join("framework/cameraCalibration.cfg");
        fs::write(&real, "old").unwrap();
        let link = dir.path().join("offsets.cfg");
        symlink("framework/cameraCalibration.cfg", &link).unwrap();
        let backup = backup_path(&link);
        assert!(replace(&link, &backup, "new").unwrap());
        assert!(fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(fs::read_to_string(&real).unwrap(), "new");
        assert_eq!(fs::read_to_string(&backup).unwrap(), "old");
        assert!(leftovers(&dir.path().join("framework")).is_empty());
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
