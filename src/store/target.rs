//! Which file a write replaces, and whether it may: only a regular file (or none) is ever
//! replaced or appended to.
//!
//! Each file we write (the offsets file, its backup, the history) is found by following
//! symbolic links, up to [`MAX_LINKS`]: a link is kept, and the file it names is replaced in
//! its own directory, or created there. A team that links `path` into its framework's config
//! folder thus keeps the link, and the framework reads the new calibration. Anything else in
//! the way (a directory, a device node such as `/dev/null`, a FIFO, a socket, a link loop) is
//! refused with [`StoreError::NotAFile`], before any work. Looking never opens the file, so a
//! FIFO cannot block the look.

use super::StoreError;
use std::fmt;
use std::fs::{self, Metadata};
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};

/// The directory `path` is in: its parent, `.` for a bare name.
pub(super) fn directory_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Most links followed from one path (Linux's own limit for a path lookup).
pub const MAX_LINKS: usize = 40;

/// Which of our files a path is, for errors that say what to change.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The offsets file (`--out`, `[output] path`).
    Offsets,
    /// `<path>.bak`.
    Backup,
    /// The history (`[output] history`, default `<path>.history`).
    History,
}

impl Role {
    /// The `[output]` key that sets this file.
    pub fn key(self) -> &'static str {
        match self {
            Role::Offsets => "path",
            Role::Backup => "backup",
            Role::History => "history",
        }
    }

    /// What to change, said after the refusal.
    pub fn fix(self) -> &'static str {
        match self {
            Role::Offsets => "name a regular file (or a new one), or move it away",
            Role::Backup => "move it away, or set [output] backup = false",
            Role::History => "move it away, or set [output] history to a file",
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Role::Offsets => "offsets file",
            Role::Backup => "backup",
            Role::History => "history",
        })
    }
}

/// A path of ours that names something other than a regular file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the {role} {} is {}, not a regular file: {}", crate::files::echo_path(path), self.found(), role.fix())]
pub struct NotAFile {
    /// Which of our files it is.
    pub role: Role,
    /// The path as configured.
    pub path: PathBuf,
    /// Where its links lead, when it is a link.
    pub target: Option<PathBuf>,
    /// What is there, like "a directory".
    pub kind: &'static str,
}

impl NotAFile {
    /// What is there: "a FIFO", "a link to /dev/null, which is a character device".
    pub fn found(&self) -> String {
        match &self.target {
            Some(t) => format!(
                "a link to {}, which is {}",
                crate::files::echo_path(t),
                self.kind
            ),
            None => self.kind.to_string(),
        }
    }
}

/// A file we may write: links followed, a regular file or none.
#[derive(Debug)]
pub(super) struct Target {
    /// The file to replace or create: the path itself, or what its links lead to.
    pub path: PathBuf,
    /// Its metadata, when it exists.
    pub existing: Option<Metadata>,
}

/// Follows `path`'s links to the file they name, which must be a regular file or absent.
pub(super) fn resolve(path: &Path, role: Role) -> Result<Target, StoreError> {
    let refuse = |at: &Path, kind| {
        StoreError::NotAFile(NotAFile {
            role,
            path: path.to_path_buf(),
            target: (at != path).then(|| at.to_path_buf()),
            kind,
        })
    };
    let io = |cause| StoreError::Io {
        path: path.to_path_buf(),
        step: "looking at the file",
        cause,
    };
    let mut at = path.to_path_buf();
    for _ in 0..=MAX_LINKS {
        let meta = match fs::symlink_metadata(&at) {
            Ok(meta) => meta,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Ok(Target {
                    path: at,
                    existing: None,
                })
            }
            Err(e) => return Err(io(e)),
        };
        let kind = meta.file_type();
        if kind.is_file() {
            return Ok(Target {
                path: at,
                existing: Some(meta),
            });
        }
        if !kind.is_symlink() {
            return Err(refuse(&at, kind_name(&meta)));
        }
        // A relative link is relative to the directory the link is in.
        at = directory_of(&at).join(fs::read_link(&at).map_err(io)?);
    }
    Err(refuse(&at, "a chain of more than 40 links (a loop?)"))
}

/// Like [`resolve`], and the directory the file is (to be) in exists.
pub(super) fn resolve_in_directory(path: &Path, role: Role) -> Result<Target, StoreError> {
    let target = resolve(path, role)?;
    let dir = directory_of(&target.path);
    if dir.is_dir() {
        Ok(target)
    } else {
        Err(StoreError::NoDirectory {
            role,
            path: path.to_path_buf(),
            dir: dir.to_path_buf(),
        })
    }
}

/// Reads `path` (links followed) when it is a regular file of at most `max_bytes`; `None`
/// when there is none. Anything else is an error, and is not even opened
/// ([`crate::files::read_regular`]).
pub(super) fn read_regular(path: &Path, max_bytes: u64) -> std::io::Result<Option<Vec<u8>>> {
    use crate::files::ReadProblem;
    match crate::files::read_regular(path, max_bytes) {
        Ok(bytes) => Ok(Some(bytes)),
        Err(ReadProblem::NotFound { .. }) => Ok(None),
        Err(ReadProblem::Io(e)) => Err(e),
        Err(ReadProblem::NotRegular { .. }) => Err(std::io::Error::other("not a regular file")),
        Err(ReadProblem::TooLarge { .. }) => Err(std::io::Error::other(format!(
            "larger than {max_bytes} bytes, so not an offsets file"
        ))),
    }
}

fn kind_name(meta: &Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        "a directory"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::symlink;

    fn refused(path: &Path) -> NotAFile {
        match resolve(path, Role::Offsets) {
            Err(StoreError::NotAFile(e)) => e,
            other => panic!("{path:?}: expected a refusal, got {other:?}"),
        }
    }

    #[test]
    fn regular_files_and_new_names_pass_and_links_lead_to_their_file() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("real.toml");
        let new = resolve(&file, Role::Offsets).unwrap();
        assert!(new.existing.is_none() && new.path == file);
        fs::write(&file, "x").unwrap();
        assert!(resolve(&file, Role::Offsets).unwrap().existing.is_some());
        fs::create_dir(dir.path().join("sub")).unwrap();
        // sub/link -> ../real.toml, relative to the link's own directory.
        symlink("../real.toml", dir.path().join("sub/link")).unwrap();
        symlink("sub/link", dir.path().join("link2")).unwrap();
        let t = resolve(&dir.path().join("link2"), Role::Offsets).unwrap();
        assert_eq!(
            fs::canonicalize(&t.path).unwrap(),
            fs::canonicalize(&file).unwrap()
        );
        // A dangling link: the file it names is created.
        symlink("later.toml", dir.path().join("dangling")).unwrap();
        let t = resolve(&dir.path().join("dangling"), Role::Offsets).unwrap();
        assert!(t.existing.is_none() && t.path.ends_with("later.toml"));
    }

    #[test]
    fn directories_devices_fifos_and_loops_are_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let e = refused(dir.path());
        assert_eq!(e.kind, "a directory");
        assert_eq!(refused(Path::new("/dev/null")).kind, "a character device");
        let fifo = dir.path().join("fifo");
        let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
        // SAFETY: a valid C string; mkfifo only creates the node.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
        assert_eq!(refused(&fifo).kind, "a FIFO");
        symlink("/dev/null", dir.path().join("null")).unwrap();
        let e = refused(&dir.path().join("null"));
        assert_eq!(e.target.as_deref(), Some(Path::new("/dev/null")));
        assert!(
            e.to_string()
                .contains("is a link to /dev/null, which is a character device"),
            "{e}"
        );
        symlink("b", dir.path().join("a")).unwrap();
        symlink("a", dir.path().join("b")).unwrap();
        assert!(refused(&dir.path().join("a")).kind.contains("loop"));
    }
}
