//! Reading the files a user names (scene, config, frames) so that no name can hang or
//! exhaust the process: a FIFO would block `open(2)` and `read(2)` forever, a link to
//! `/dev/zero` never ends, and a 10 GB file would be read whole. Every such file is opened
//! without blocking, must be a regular file, and is read only up to a cap.
//!
//! Echoed values are bounded too: [`echo`] shortens what a user wrote (a key, a path, a
//! value) before it goes into a one-line error.

use std::fmt;
use std::fs::File;
use std::io::Read;
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// Why a named file was not read.
#[derive(Debug, thiserror::Error)]
pub enum ReadProblem {
    /// Nothing at that path.
    #[error("not found (looked in {})", echo_path(looked_in))]
    NotFound {
        /// The absolute path that was tried.
        looked_in: PathBuf,
    },
    /// Something that is not a regular file (a FIFO, a device, a directory, a socket).
    #[error("is a {kind}, not a regular file: name a file")]
    NotRegular {
        /// What it is.
        kind: FileKind,
    },
    /// Larger than anything of its kind can be.
    #[error("is {size} bytes, more than the {max} bytes such a file can be: name the right file")]
    TooLarge {
        /// Its size.
        size: u64,
        /// The cap.
        max: u64,
    },
    /// The operating system refused.
    #[error("cannot be read: {0}")]
    Io(std::io::Error),
}

/// What a path names, in words.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// A directory.
    Directory,
    /// A FIFO (named pipe).
    Fifo,
    /// A character device, like /dev/zero.
    CharDevice,
    /// A block device.
    BlockDevice,
    /// A Unix socket.
    Socket,
    /// Anything else.
    Other,
}

impl fmt::Display for FileKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Directory => "directory",
            Self::Fifo => "FIFO (named pipe)",
            Self::CharDevice => "character device",
            Self::BlockDevice => "block device",
            Self::Socket => "socket",
            Self::Other => "special file",
        })
    }
}

impl FileKind {
    /// The kind of a non-regular file.
    pub fn of(file_type: std::fs::FileType) -> Self {
        if file_type.is_dir() {
            Self::Directory
        } else if file_type.is_fifo() {
            Self::Fifo
        } else if file_type.is_char_device() {
            Self::CharDevice
        } else if file_type.is_block_device() {
            Self::BlockDevice
        } else if file_type.is_socket() {
            Self::Socket
        } else {
            Self::Other
        }
    }
}

/// Reads the regular file at `path` (links followed), at most `max` bytes; anything else is
/// refused before a byte is read, and without blocking.
pub fn read_regular(path: &Path, max: u64) -> Result<Vec<u8>, ReadProblem> {
    let not_found = || ReadProblem::NotFound {
        looked_in: std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf()),
    };
    // Looked at before it is opened: opening a device may act on it (a tape rewinds).
    match std::fs::metadata(path) {
        Ok(meta) if !meta.is_file() => {
            return Err(ReadProblem::NotRegular {
                kind: FileKind::of(meta.file_type()),
            })
        }
        Ok(_) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(not_found()),
        Err(e) => return Err(ReadProblem::Io(e)),
    }
    // O_NONBLOCK: a FIFO swapped in since the look would block the open waiting for a
    // writer. It does not change reads of a regular file.
    let file = File::options()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_CLOEXEC | libc::O_NOCTTY)
        .open(path)
        .map_err(|cause| match cause.kind() {
            std::io::ErrorKind::NotFound => not_found(),
            _ => ReadProblem::Io(cause),
        })?;
    // What was opened may not be what was looked at.
    let meta = file.metadata().map_err(ReadProblem::Io)?;
    if !meta.is_file() {
        return Err(ReadProblem::NotRegular {
            kind: FileKind::of(meta.file_type()),
        });
    }
    if meta.len() > max {
        return Err(ReadProblem::TooLarge {
            size: meta.len(),
            max,
        });
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // The file may grow while it is read: the cap holds whatever its size said.
    file.take(max + 1)
        .read_to_end(&mut bytes)
        .map_err(ReadProblem::Io)?;
    if bytes.len() as u64 > max {
        return Err(ReadProblem::TooLarge {
            size: bytes.len() as u64,
            max,
        });
    }
    Ok(bytes)
}

/// Reads a regular text file of at most `max` bytes (see [`read_regular`]).
pub fn read_text(path: &Path, max: u64) -> Result<String, ReadProblem> {
    let bytes = read_regular(path, max)?;
    String::from_utf8(bytes).map_err(|e| {
        ReadProblem::Io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
        ))
    })
}

/// Longest run of a user's text echoed in an error (characters).
pub const ECHO_CHARS: usize = 60;

/// `text` as an error may echo it: at most [`ECHO_CHARS`] characters, the middle cut out
/// ("abc…xyz (200000 characters)") so that both ends, which tell most, stay.
pub fn echo(text: &str) -> String {
    // A line break or a terminal escape in a name would break the one line (or the
    // terminal): shown escaped, as `\n`.
    let escaped: String;
    let text = if text.chars().any(char::is_control) {
        escaped = text.escape_debug().to_string();
        escaped.as_str()
    } else {
        text
    };
    let count = text.chars().count();
    if count <= ECHO_CHARS {
        return text.to_string();
    }
    let keep = ECHO_CHARS / 2 - 2;
    let head: String = text.chars().take(keep).collect();
    let tail: String = text.chars().skip(count - keep).collect();
    format!("{head}…{tail} ({count} characters)")
}

/// A message with every long word in it (a key, a value, a path a user wrote) echoed as
/// [`echo`] does; the rest of the message is kept.
pub fn echo_words(message: &str) -> String {
    if message.chars().count() <= ECHO_CHARS {
        return message.to_string();
    }
    let shortened = message
        .split(' ')
        .map(|word| {
            if word.chars().count() > ECHO_CHARS {
                echo(word)
            } else {
                word.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join(" ");
    // Many short words (a value of a million spaced letters): keep both ends of it all.
    let count = shortened.chars().count();
    if count <= ECHO_MESSAGE_CHARS {
        return shortened;
    }
    let head: String = shortened.chars().take(ECHO_MESSAGE_CHARS / 2).collect();
    let tail: String = shortened
        .chars()
        .skip(count - ECHO_MESSAGE_CHARS / 2)
        .collect();
    format!("{head} … {tail}")
}

/// Longest message [`echo_words`] lets through (characters): an error line has the file and
/// the key beside it, and must stay under 300.
pub const ECHO_MESSAGE_CHARS: usize = 200;

/// A path as an error may echo it (see [`echo`]).
pub fn echo_path(path: &Path) -> String {
    echo(&path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::CString;
    use std::os::unix::ffi::OsStrExt;

    fn fifo(dir: &Path) -> PathBuf {
        let path = dir.join("pipe");
        let c = CString::new(path.as_os_str().as_bytes()).unwrap();
        // SAFETY: c is a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        path
    }

    #[test]
    fn a_fifo_is_refused_at_once_instead_of_blocking() {
        let dir = tempfile::tempdir().unwrap();
        let e = read_regular(&fifo(dir.path()), 100).unwrap_err();
        assert!(
            matches!(
                e,
                ReadProblem::NotRegular {
                    kind: FileKind::Fifo
                }
            ),
            "{e}"
        );
        assert_eq!(
            e.to_string(),
            "is a FIFO (named pipe), not a regular file: name a file"
        );
    }

    #[test]
    fn a_link_to_dev_zero_is_refused_as_a_device() {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("zero.png");
        std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
        let e = read_regular(&link, 100).unwrap_err();
        assert!(
            matches!(
                e,
                ReadProblem::NotRegular {
                    kind: FileKind::CharDevice
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn a_directory_and_a_large_file_are_refused_and_a_file_at_the_cap_is_read() {
        let dir = tempfile::tempdir().unwrap();
        assert!(matches!(
            read_regular(dir.path(), 100),
            Err(ReadProblem::NotRegular {
                kind: FileKind::Directory
            })
        ));
        let file = dir.path().join("f");
        std::fs::write(&file, [7u8; 101]).unwrap();
        assert!(matches!(
            read_regular(&file, 100),
            Err(ReadProblem::TooLarge {
                size: 101,
                max: 100
            })
        ));
        assert_eq!(read_regular(&file, 101).unwrap().len(), 101);
    }

    #[test]
    fn echo_keeps_short_text_and_both_ends_of_long_text() {
        assert_eq!(echo("frame.png"), "frame.png");
        let long = format!("{}middle{}", "a".repeat(100_000), "z.png");
        let shown = echo(&long);
        assert!(shown.chars().count() < ECHO_CHARS + 30, "{shown}");
        assert!(
            shown.starts_with("aaaa") && shown.contains("z.png"),
            "{shown}"
        );
        assert!(shown.ends_with("(100011 characters)"), "{shown}");
        // Multi-byte characters are cut at character boundaries.
        assert!(echo(&"ü".repeat(500)).starts_with("üü"));
        assert_eq!(echo("a\nb.png"), "a\\nb.png");
        assert_eq!(echo("über.png"), "über.png");
        let message = format!("unknown key `{}`, expected `a` or `b`", "k".repeat(5000));
        let shown = echo_words(&message);
        assert!(shown.starts_with("unknown key `kkk"), "{shown}");
        assert!(shown.ends_with(" expected `a` or `b`"), "{shown}");
        assert!(shown.len() < 150, "{shown}");
        let spaced = "a ".repeat(100_000) + "end";
        let shown = echo_words(&spaced);
        assert!(shown.chars().count() <= ECHO_MESSAGE_CHARS + 3, "{shown}");
        assert!(
            shown.starts_with("a a") && shown.ends_with("end"),
            "{shown}"
        );
    }
}
