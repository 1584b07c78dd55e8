//! The trigger socket: a Unix stream socket, mode 0600, speaking one line each way. The client
//! sends `calibrate\n`; the daemon answers `accepted\n` or `refused: <reason>\n` (e.g.
//! `refused: a calibration is running (view 3/10)`), then closes. Anything else, a request
//! that is not UTF-8 included, gets an `error: ...` line. An accepted request counts only
//! once `accepted` reached its client: one whose client gave up (the client waits 10 s) and
//! closed its end is withdrawn, with a log line, and starts nothing.
//!
//! Where it lives: `[trigger] socket_path`, else `$RUNTIME_DIRECTORY/trigger.sock` (systemd's
//! `RuntimeDirectory=nao-camcal`: `/run/nao-camcal` for a system unit,
//! `$XDG_RUNTIME_DIR/nao-camcal` for a user unit), else
//! `$XDG_RUNTIME_DIR/nao-camcal/trigger.sock` (the same place for a user unit, seen from a
//! login shell), else `/tmp/nao-camcal-<uid>/trigger.sock`. Directories we make are 0700; the
//! one in `/tmp` must be ours and not a symlink, because anyone can create it first.

use super::{TriggerError, TriggerSender, TriggerSource};
use crate::daemon::config::TriggerConfig;
use crate::lock::{lock_path_beside, InstanceLock};
use std::ffi::OsStr;
use std::io::{self, BufRead, BufReader, ErrorKind, Read};
use std::os::unix::fs::{DirBuilderExt, FileTypeExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::time::Duration;
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt};
use tokio::net::{UnixListener, UnixStream};

/// The one command.
const CALIBRATE: &str = "calibrate";
/// Longest request or reply line read (bytes); a longer one is cut there.
const MAX_LINE: u64 = 256;
/// How long either side waits for the other's line.
const LINE_TIMEOUT: Duration = Duration::from_secs(10);
/// The system unit's socket, tried by the client when its own default does not exist.
const SYSTEM_SOCKET: &str = "/run/nao-camcal/trigger.sock";
/// The socket's name inside its directory.
const SOCKET_NAME: &str = "trigger.sock";

/// The socket the daemon listens on (see the module doc for the search order).
pub fn socket_path(config: &TriggerConfig) -> PathBuf {
    match &config.socket_path {
        Some(path) => path.clone(),
        None => default_socket_path(
            std::env::var_os("RUNTIME_DIRECTORY").as_deref(),
            std::env::var_os("XDG_RUNTIME_DIR").as_deref(),
            effective_uid(),
        ),
    }
}

/// The socket `nao-camcal trigger` talks to: [`socket_path`], or the system unit's
/// `/run/nao-camcal/trigger.sock` when only that one exists (a root shell has neither
/// `RUNTIME_DIRECTORY` nor, often, `XDG_RUNTIME_DIR`).
pub fn client_socket_path(config: &TriggerConfig) -> PathBuf {
    let own = socket_path(config);
    let system = Path::new(SYSTEM_SOCKET);
    if config.socket_path.is_none() && !own.exists() && system.exists() {
        return system.to_path_buf();
    }
    own
}

/// Asks the daemon on `path` to calibrate; returns its reply line (`accepted` or
/// `refused: ...`) without the newline.
pub fn send_trigger(path: &Path) -> Result<String, TriggerError> {
    let io_error = |source: io::Error| match source.kind() {
        ErrorKind::NotFound | ErrorKind::ConnectionRefused => TriggerError::NoDaemon {
            path: path.to_path_buf(),
        },
        ErrorKind::PermissionDenied => TriggerError::PermissionDenied {
            path: path.to_path_buf(),
        },
        ErrorKind::WouldBlock | ErrorKind::TimedOut => TriggerError::Timeout {
            path: path.to_path_buf(),
            seconds: LINE_TIMEOUT.as_secs(),
        },
        _ => TriggerError::Io {
            path: path.to_path_buf(),
            source,
        },
    };
    let stream = std::os::unix::net::UnixStream::connect(path).map_err(io_error)?;
    stream
        .set_read_timeout(Some(LINE_TIMEOUT))
        .and_then(|()| stream.set_write_timeout(Some(LINE_TIMEOUT)))
        .map_err(io_error)?;
    send_all(&stream, format!("{CALIBRATE}\n").as_bytes()).map_err(io_error)?;
    let mut reply = String::new();
    BufReader::new(&stream)
        .take(MAX_LINE)
        .read_line(&mut reply)
        .map_err(io_error)?;
    let reply = reply.trim_end_matches(['\n', '\r']);
    if reply.is_empty() {
        return Err(TriggerError::NoReply {
            path: path.to_path_buf(),
        });
    }
    Ok(reply.to_string())
}

/// Writes `bytes` with MSG_NOSIGNAL: a daemon that closed the connection is an EPIPE error
/// here, even in the commands that give SIGPIPE its default action (see `main.rs`).
fn send_all(stream: &std::os::unix::net::UnixStream, mut bytes: &[u8]) -> io::Result<()> {
    use std::os::fd::AsRawFd;
    while !bytes.is_empty() {
        // SAFETY: send reads at most `bytes.len()` bytes from a live slice, on a descriptor
        // the stream owns.
        let sent = unsafe {
            libc::send(
                stream.as_raw_fd(),
                bytes.as_ptr().cast(),
                bytes.len(),
                libc::MSG_NOSIGNAL,
            )
        };
        match sent {
            n if n > 0 => bytes = &bytes[n as usize..],
            0 => return Err(ErrorKind::WriteZero.into()),
            _ => {
                let e = io::Error::last_os_error();
                if e.kind() != ErrorKind::Interrupted {
                    return Err(e);
                }
            }
        }
    }
    Ok(())
}

/// The bound socket's file, removed when the listeners stop (unless another daemon has
/// replaced it since).
#[derive(Debug)]
pub(super) struct SocketFile {
    path: PathBuf,
    /// Device and inode of the socket we bound.
    identity: (u64, u64),
}

impl SocketFile {
    pub(super) fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for SocketFile {
    fn drop(&mut self) {
        let ours = std::fs::symlink_metadata(&self.path)
            .is_ok_and(|m| (m.dev(), m.ino()) == self.identity);
        if ours {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Makes the socket's directory and takes the daemon's lock beside the socket.
pub(super) fn lock(path: &Path) -> Result<InstanceLock, TriggerError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        make_directory(dir)?;
    }
    let what = format!("the trigger socket {}", crate::files::echo_path(path));
    let fix =
        "stop it first (systemctl stop nao-camcal) or give this one another [trigger] socket_path";
    Ok(InstanceLock::acquire(&lock_path_beside(path), &what, fix)?)
}

/// Makes the directory, clears a stale socket, binds and restricts the socket to its owner.
pub(super) fn bind(path: &Path) -> Result<(SocketFile, UnixListener), TriggerError> {
    let bind_error = |source| TriggerError::Bind {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        make_directory(dir)?;
    }
    remove_stale(path)?;
    let listener = UnixListener::bind(path).map_err(bind_error)?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600)).map_err(bind_error)?;
    let meta = std::fs::symlink_metadata(path).map_err(bind_error)?;
    let file = SocketFile {
        path: path.to_path_buf(),
        identity: (meta.dev(), meta.ino()),
    };
    Ok((file, listener))
}

/// Accepts connections until the task is aborted, one task per client.
pub(super) async fn serve(listener: UnixListener, sender: TriggerSender) {
    loop {
        match listener.accept().await {
            Ok((stream, _)) => {
                let sender = sender.clone();
                tokio::spawn(async move {
                    if let Err(cause) = answer(stream, &sender).await {
                        tracing::debug!(%cause, "trigger client dropped");
                    }
                });
            }
            Err(cause) => {
                // EMFILE and friends: back off instead of spinning.
                tracing::info!(%cause, "trigger socket accept failed");
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        }
    }
}

/// Reads one request line and writes its reply. An accepted `calibrate` is sent to the service
/// only after `accepted` reached the client: a client that gave up waiting (its process
/// ended, e.g. `nao-camcal trigger` after its 10 s, while this daemon was stopped or starved)
/// has closed its end, the write fails with EPIPE, and the request starts nothing.
async fn answer(mut stream: UnixStream, sender: &TriggerSender) -> io::Result<()> {
    let mut request = Vec::new();
    let mut reader = tokio::io::BufReader::new(&mut stream).take(MAX_LINE);
    tokio::time::timeout(LINE_TIMEOUT, reader.read_until(b'\n', &mut request))
        .await
        .map_err(|_| io::Error::new(ErrorKind::TimedOut, "no request line"))??;
    drop(reader);
    let reply = match parse_request(&request) {
        Ok(()) => match sender.reserve(TriggerSource::Socket) {
            Ok(reserved) => {
                match write_reply(&mut stream, "accepted\n").await {
                    Ok(()) => reserved.send(),
                    Err(e) => {
                        reserved.withdraw(&format!("the client left before the answer ({e})"));
                        return Err(e);
                    }
                }
                return Ok(());
            }
            Err(refusal) => format!("refused: {refusal}\n"),
        },
        Err(error_line) => error_line,
    };
    write_reply(&mut stream, &reply).await
}

async fn write_reply(stream: &mut UnixStream, reply: &str) -> io::Result<()> {
    stream.write_all(reply.as_bytes()).await?;
    stream.shutdown().await
}

/// Longest part of an unknown request echoed in the error line (characters).
const MAX_ECHO: usize = 40;

/// `Ok` for the one command; the error line to send back otherwise (a request that is not
/// UTF-8 gets one too, not silence).
fn parse_request(request: &[u8]) -> Result<(), String> {
    let Ok(text) = std::str::from_utf8(request) else {
        return Err(format!(
            "error: the request is not UTF-8 text: the only command is {CALIBRATE:?}\n"
        ));
    };
    match text.trim() {
        CALIBRATE => Ok(()),
        other => {
            let echo: String = other.chars().take(MAX_ECHO).collect();
            let cut = if echo.len() < other.len() { "..." } else { "" };
            Err(format!(
                "error: unknown command {echo:?}{cut}: the only command is {CALIBRATE:?}\n"
            ))
        }
    }
}

/// The default socket from the variables' values (see the module doc).
fn default_socket_path(
    runtime_directory: Option<&OsStr>,
    xdg_runtime_dir: Option<&OsStr>,
    uid: u32,
) -> PathBuf {
    let absolute = |v: Option<&OsStr>| {
        v.map(Path::new)
            .filter(|p| p.is_absolute())
            .map(Path::to_path_buf)
    };
    // Several `RuntimeDirectory=` entries arrive colon-separated; ours is the first.
    let runtime = runtime_directory
        .and_then(|v| std::env::split_paths(v).next())
        .filter(|p| p.is_absolute());
    if let Some(dir) = runtime {
        return dir.join(SOCKET_NAME);
    }
    if let Some(dir) = absolute(xdg_runtime_dir) {
        return dir.join("nao-camcal").join(SOCKET_NAME);
    }
    shared_tmp_dir(uid).join(SOCKET_NAME)
}

fn shared_tmp_dir(uid: u32) -> PathBuf {
    PathBuf::from(format!("/tmp/nao-camcal-{uid}"))
}

fn effective_uid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// Creates `dir` (0700) if needed; the one under `/tmp` must then be ours, not a symlink, and
/// closed to others.
fn make_directory(dir: &Path) -> Result<(), TriggerError> {
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
        .map_err(|source| TriggerError::Directory {
            dir: dir.to_path_buf(),
            source,
        })?;
    let uid = effective_uid();
    if dir != shared_tmp_dir(uid) {
        return Ok(());
    }
    let unsafe_dir = |reason: String| TriggerError::UnsafeDirectory {
        dir: dir.to_path_buf(),
        reason,
    };
    let meta = std::fs::symlink_metadata(dir).map_err(|source| TriggerError::Directory {
        dir: dir.to_path_buf(),
        source,
    })?;
    if !meta.file_type().is_dir() {
        return Err(unsafe_dir("is not a directory (a symlink?)".into()));
    }
    if meta.uid() != uid {
        return Err(unsafe_dir(format!(
            "belongs to uid {}, not {uid}",
            meta.uid()
        )));
    }
    if meta.mode() & 0o077 != 0 {
        return Err(unsafe_dir(format!(
            "is open to others (mode {:o})",
            meta.mode() & 0o777
        )));
    }
    Ok(())
}

/// Removes a socket file no daemon answers on; refuses a live one or a non-socket.
fn remove_stale(path: &Path) -> Result<(), TriggerError> {
    let meta = match std::fs::symlink_metadata(path) {
        Ok(meta) => meta,
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(()),
        Err(source) => {
            return Err(TriggerError::Bind {
                path: path.to_path_buf(),
                source,
            })
        }
    };
    if !meta.file_type().is_socket() {
        return Err(TriggerError::NotASocket {
            path: path.to_path_buf(),
        });
    }
    match std::os::unix::net::UnixStream::connect(path) {
        Ok(_) => Err(TriggerError::AlreadyListening {
            path: path.to_path_buf(),
        }),
        Err(e) if e.kind() == ErrorKind::ConnectionRefused => {
            tracing::debug!(socket = %path.display(), "removing stale trigger socket");
            std::fs::remove_file(path).map_err(|source| TriggerError::Bind {
                path: path.to_path_buf(),
                source,
            })
        }
        Err(source) => Err(TriggerError::Bind {
            path: path.to_path_buf(),
            source,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::OsString;
    use std::io::Write;

    fn os(s: &str) -> OsString {
        OsString::from(s)
    }

    #[test]
    fn runtime_directory_wins_and_only_its_first_entry_counts() {
        let path = default_socket_path(
            Some(&os("/run/nao-camcal:/run/other")),
            Some(&os("/run/user/1001")),
            1001,
        );
        assert_eq!(path, Path::new("/run/nao-camcal/trigger.sock"));
    }

    #[test]
    fn xdg_runtime_dir_gets_a_nao_camcal_folder() {
        let path = default_socket_path(None, Some(&os("/run/user/1001")), 1001);
        assert_eq!(path, Path::new("/run/user/1001/nao-camcal/trigger.sock"));
    }

    #[test]
    fn without_runtime_dirs_the_socket_goes_to_a_per_user_tmp_folder() {
        assert_eq!(
            default_socket_path(None, None, 1001),
            Path::new("/tmp/nao-camcal-1001/trigger.sock")
        );
        // Empty or relative values are as good as unset.
        assert_eq!(
            default_socket_path(Some(&os("")), Some(&os("run")), 7),
            Path::new("/tmp/nao-camcal-7/trigger.sock")
        );
    }

    #[test]
    fn a_configured_path_is_taken_as_is() {
        let config = TriggerConfig {
            socket_path: Some(PathBuf::from("/srv/x.sock")),
            ..TriggerConfig::default()
        };
        assert_eq!(socket_path(&config), Path::new("/srv/x.sock"));
        assert_eq!(client_socket_path(&config), Path::new("/srv/x.sock"));
    }

    #[test]
    fn unknown_commands_get_an_error_line_and_start_nothing() {
        assert_eq!(
            parse_request(b"calibrat\n"),
            Err("error: unknown command \"calibrat\": the only command is \"calibrate\"\n".into())
        );
        assert_eq!(parse_request(b"calibrate\n"), Ok(()));
        assert_eq!(parse_request(b" calibrate\r\n"), Ok(()));
        let long = parse_request(&[b'x'; 200]).unwrap_err();
        assert!(long.len() < 120 && long.contains("\"...:"), "{long}");
    }

    #[test]
    fn a_request_that_is_not_utf8_gets_an_error_line() {
        assert_eq!(
            parse_request(b"\xff\xfecalibrate\n"),
            Err("error: the request is not UTF-8 text: the only command is \"calibrate\"\n".into())
        );
    }

    /// Runs `answer` on the server end of a connected pair after `client` has done its part.
    fn answered(client: impl FnOnce(&mut std::os::unix::net::UnixStream)) -> (Vec<u8>, bool) {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        let (mut ours, theirs) = std::os::unix::net::UnixStream::pair().unwrap();
        client(&mut ours);
        let (sender, mut events) = super::super::channel(10);
        rt.block_on(async {
            theirs.set_nonblocking(true).unwrap();
            let server = UnixStream::from_std(theirs).unwrap();
            let _ = answer(server, &sender).await;
        });
        let event = events.try_recv().ok();
        let started = event.is_some();
        let mut reply = Vec::new();
        ours.set_read_timeout(Some(Duration::from_secs(1))).unwrap();
        let _ = ours.read_to_end(&mut reply);
        assert_eq!(
            sender.state().running().is_some(),
            started,
            "the state is claimed only with an event"
        );
        (reply, started)
    }

    #[test]
    fn a_waiting_client_is_answered_and_the_calibration_starts() {
        let (reply, started) = answered(|c| c.write_all(b"calibrate\n").unwrap());
        assert_eq!(reply, b"accepted\n");
        assert!(started);
    }

    #[test]
    fn a_non_utf8_request_is_answered_with_an_error_line() {
        let (reply, started) = answered(|c| c.write_all(b"\xc3\x28\n").unwrap());
        let reply = String::from_utf8(reply).unwrap();
        assert!(
            reply.starts_with("error: ") && reply.contains("not UTF-8"),
            "{reply}"
        );
        assert!(!started);
    }

    /// The client sent its request and left (it timed out while the daemon did not run): the
    /// request must not start a calibration when the daemon gets to it.
    #[test]
    fn a_request_whose_client_has_gone_starts_nothing() {
        let (_, started) = answered(|c| {
            c.write_all(b"calibrate\n").unwrap();
            // What closing its socket does to the daemon's end (the reply cannot arrive).
            c.shutdown(std::net::Shutdown::Both).unwrap();
        });
        assert!(!started, "a calibration started for a client that was gone");
    }

    #[test]
    fn a_regular_file_at_the_socket_path_is_not_removed() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trigger.sock");
        std::fs::write(&path, "keep me").unwrap();
        let err = remove_stale(&path).unwrap_err();
        assert!(matches!(err, TriggerError::NotASocket { .. }), "{err}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "keep me");
    }

    #[test]
    fn a_stale_socket_is_removed_and_a_live_one_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trigger.sock");
        let live = std::os::unix::net::UnixListener::bind(&path).unwrap();
        let err = remove_stale(&path).unwrap_err();
        assert!(
            matches!(err, TriggerError::AlreadyListening { .. }),
            "{err}"
        );
        drop(live); // the file stays, nobody listens: stale
        assert!(path.exists());
        remove_stale(&path).unwrap();
        assert!(!path.exists());
    }

    #[test]
    fn the_client_names_the_socket_and_the_fix_when_no_daemon_runs() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trigger.sock");
        let err = send_trigger(&path).unwrap_err();
        assert_eq!(
            err.to_string(),
            format!(
                "no daemon listening on {}: is nao-camcal running? (systemctl status nao-camcal)",
                path.display()
            )
        );
    }
}
