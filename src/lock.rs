//! One process per resource: a lock file held with `flock(2)` for the process's life, beside
//! the thing it guards (the daemon's trigger socket, the simulated robot's frame socket and
//! joint memory). A lock, unlike a pid file, dies with its process: after a crash or a
//! SIGKILL the next start takes it at once. The file holds the holder's pid, for the error
//! line of the one refused, and is removed on a clean exit.
//!
//! Removing a lock file is safe only with a check after locking: a process that opened the
//! old file before it was removed would otherwise hold a lock on a file nobody else sees.
//! [`InstanceLock::acquire`] therefore compares the locked file with what the path names now,
//! and starts over when they differ.

use std::fs::{File, OpenOptions};
use std::io::{ErrorKind, Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// Attempts when the lock file is replaced between opening and locking it.
const ATTEMPTS: usize = 5;

/// Why a lock could not be taken.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another live process holds it.
    #[error(
        "{what} is in use by another nao-camcal{}, which holds {}: {fix}",
        pid.map(|p| format!(" (pid {p})")).unwrap_or_default(),
        crate::files::echo_path(path)
    )]
    Held {
        /// The lock file.
        path: PathBuf,
        /// What it guards, e.g. `the trigger socket /run/nao-camcal/trigger.sock`.
        what: String,
        /// The holder, when its file says.
        pid: Option<u32>,
        /// What to do, e.g. `stop it first (systemctl stop nao-camcal)`.
        fix: String,
    },
    /// Something other than a regular file sits at the lock's path.
    #[error(
        "the lock file {} is not a regular file: remove it",
        crate::files::echo_path(path)
    )]
    NotAFile {
        /// The lock file.
        path: PathBuf,
    },
    /// The file could not be opened, locked or written.
    #[error("cannot take the lock {}: {source}", crate::files::echo_path(path))]
    Io {
        /// The lock file.
        path: PathBuf,
        /// The system's reason.
        source: std::io::Error,
    },
}

/// A held lock; dropping it removes the file (if it is still ours) and releases the lock.
#[derive(Debug)]
pub struct InstanceLock {
    path: PathBuf,
    file: File,
}

impl InstanceLock {
    /// Takes the lock at `path` without waiting. `what` and `fix` make the refusal's line.
    pub fn acquire(path: &Path, what: &str, fix: &str) -> Result<Self, LockError> {
        let io = |source| LockError::Io {
            path: path.to_path_buf(),
            source,
        };
        for _ in 0..ATTEMPTS {
            // No symlink followed, no FIFO waited on: the file must be a plain one we open.
            let mut file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .mode(0o600)
                .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK | libc::O_CLOEXEC)
                .open(path)
                .map_err(io)?;
            let meta = file.metadata().map_err(io)?;
            if !meta.file_type().is_file() {
                return Err(LockError::NotAFile {
                    path: path.to_path_buf(),
                });
            }
            // SAFETY: flock on a descriptor we own; it cannot touch memory.
            if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
                let e = std::io::Error::last_os_error();
                if e.kind() != ErrorKind::WouldBlock {
                    return Err(io(e));
                }
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                return Err(LockError::Held {
                    path: path.to_path_buf(),
                    what: what.to_string(),
                    pid: text.trim().parse().ok(),
                    fix: fix.to_string(),
                });
            }
            // Locked: but is it still the file the path names (not removed by its last holder)?
            let current = std::fs::symlink_metadata(path);
            if !current.is_ok_and(|c| (c.dev(), c.ino()) == (meta.dev(), meta.ino())) {
                continue;
            }
            file.set_len(0).map_err(io)?;
            file.rewind().map_err(io)?;
            writeln!(file, "{}", std::process::id()).map_err(io)?;
            return Ok(Self {
                path: path.to_path_buf(),
                file,
            });
        }
        Err(io(std::io::Error::other(
            "the file kept being replaced while it was being locked",
        )))
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for InstanceLock {
    fn drop(&mut self) {
        // Removed while still locked, and only if the path still names our file.
        let ours = match (std::fs::symlink_metadata(&self.path), self.file.metadata()) {
            (Ok(now), Ok(held)) => (now.dev(), now.ino()) == (held.dev(), held.ino()),
            _ => false,
        };
        if ours {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// The lock file beside `guarded`: its name with `.lock` added.
pub fn lock_path_beside(guarded: &Path) -> PathBuf {
    let mut name = guarded.as_os_str().to_os_string();
    name.push(".lock");
    PathBuf::from(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_holder_is_refused_with_the_first_ones_pid_until_it_lets_go() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.sock.lock");
        let first = InstanceLock::acquire(&path, "the socket x.sock", "stop it first").unwrap();
        let err = InstanceLock::acquire(&path, "the socket x.sock", "stop it first").unwrap_err();
        assert_eq!(
            err.to_string(),
            format!(
                "the socket x.sock is in use by another nao-camcal (pid {}), which holds {}: stop it first",
                std::process::id(),
                path.display()
            )
        );
        drop(first);
        assert!(!path.exists(), "a clean exit removes the file");
        InstanceLock::acquire(&path, "the socket x.sock", "stop it first").unwrap();
    }

    #[test]
    fn a_file_left_by_a_dead_holder_is_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.lock");
        std::fs::write(&path, "99999999\n").unwrap();
        let lock = InstanceLock::acquire(&path, "x", "y").unwrap();
        assert_eq!(
            std::fs::read_to_string(lock.path()).unwrap(),
            format!("{}\n", std::process::id())
        );
    }

    #[test]
    fn a_fifo_or_a_symlink_at_the_path_is_refused_and_kept() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("fifo.lock");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: mkfifo with a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let err = InstanceLock::acquire(&fifo, "x", "y").unwrap_err();
        assert!(matches!(err, LockError::NotAFile { .. }), "{err}");
        let target = dir.path().join("target");
        std::fs::write(&target, "keep").unwrap();
        let link = dir.path().join("link.lock");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let err = InstanceLock::acquire(&link, "x", "y").unwrap_err();
        assert!(matches!(err, LockError::Io { .. }), "{err}");
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep");
    }

    #[test]
    fn the_lock_sits_beside_what_it_guards() {
        assert_eq!(
            lock_path_beside(Path::new("/run/nao-camcal/trigger.sock")),
            Path::new("/run/nao-camcal/trigger.sock.lock")
        );
    }
}
