//! The socket to LoLA: connect, take one whole sensor message, send one actuator message.
//! Every failure is a [`JointError::Lola`] whose text names the socket and the fix.

use super::protocol::{take_message, ActuatorMessage, SensorMessage};
use crate::robot::joints::JointError;
use std::io::{ErrorKind, Read};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Longest message taken: LoLA's sensor message is under 1 KiB; more without a whole
/// message is no LoLA.
const MAX_MESSAGE: usize = 64 * 1024;

/// An open connection to LoLA.
pub struct LolaConnection {
    stream: UnixStream,
    socket: PathBuf,
    /// Bytes received and not yet taken as a message.
    pending: Vec<u8>,
}

impl LolaConnection {
    /// Connects to LoLA's socket.
    pub fn connect(socket: &Path) -> Result<Self, JointError> {
        let shown = crate::files::echo_path(socket);
        let stream = UnixStream::connect(socket).map_err(|e| {
            JointError::Lola(match e.kind() {
                ErrorKind::NotFound => format!(
                    "LoLA's socket {shown} does not exist: is LoLA running (NAO OS: `systemctl status lola`)? Or set [joints] lola_socket"
                ),
                ErrorKind::ConnectionRefused => format!(
                    "LoLA's socket {shown} refuses connections: LoLA is not running (NAO OS: `systemctl restart lola`)"
                ),
                ErrorKind::PermissionDenied => format!(
                    "LoLA's socket {shown} may not be opened by this user: run nao-camcal as the nao user"
                ),
                _ => format!("cannot connect to LoLA's socket {shown}: {e}"),
            })
        })?;
        Ok(Self {
            stream,
            socket: socket.to_path_buf(),
            pending: Vec::new(),
        })
    }

    /// The socket's path, for messages.
    pub fn socket(&self) -> &Path {
        &self.socket
    }

    /// The next sensor message, waiting at most `patience` for it.
    pub fn receive(&mut self, patience: Duration) -> Result<SensorMessage, JointError> {
        let until = Instant::now() + patience;
        let mut chunk = [0u8; 4096];
        loop {
            match take_message::<SensorMessage>(&self.pending) {
                Ok(Some((message, used))) => {
                    self.pending.drain(..used);
                    return Ok(message);
                }
                Ok(None) if self.pending.len() > MAX_MESSAGE => {
                    return Err(self.problem(format!(
                        "sent {} bytes without one whole message: it is no LoLA",
                        self.pending.len()
                    )))
                }
                Ok(None) => {}
                Err(e) => {
                    return Err(self.problem(format!("sent what is no LoLA sensor message ({e})")))
                }
            }
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(self.problem(format!(
                    "sent no sensor message for {} ms (it sends one every 12 ms): is another client (the team framework) connected to it? Stop the framework first",
                    patience.as_millis()
                )));
            }
            self.stream
                .set_read_timeout(Some(left.max(Duration::from_millis(1))))
                .map_err(|e| self.problem(format!("cannot wait for it: {e}")))?;
            match self.stream.read(&mut chunk) {
                Ok(0) => {
                    return Err(
                        self.problem("closed the connection (LoLA stopped or restarted)".into())
                    )
                }
                Ok(n) => self.pending.extend_from_slice(&chunk[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                    ) => {}
                Err(e) => return Err(self.problem(format!("cannot be read: {e}"))),
            }
        }
    }

    /// Sends one actuator message, waiting at most `patience` for the socket to take it.
    /// Sent with MSG_NOSIGNAL: a LoLA that went away is an error here, never a SIGPIPE that
    /// kills a command which restored SIGPIPE's default action.
    pub fn send(
        &mut self,
        message: &ActuatorMessage,
        patience: Duration,
    ) -> Result<(), JointError> {
        use std::os::fd::AsRawFd;
        self.stream
            .set_write_timeout(Some(patience.max(Duration::from_millis(1))))
            .map_err(|e| self.problem(format!("cannot be written: {e}")))?;
        let bytes = message.to_bytes();
        let mut sent = 0;
        while sent < bytes.len() {
            let rest = &bytes[sent..];
            // SAFETY: `rest` is a live buffer of `rest.len()` bytes; the fd is this stream's.
            let n = unsafe {
                libc::send(
                    self.stream.as_raw_fd(),
                    rest.as_ptr().cast(),
                    rest.len(),
                    libc::MSG_NOSIGNAL,
                )
            };
            if n < 0 {
                let e = std::io::Error::last_os_error();
                if e.kind() == ErrorKind::Interrupted {
                    continue;
                }
                return Err(self.problem(format!("took no command: {e}")));
            }
            sent += n as usize;
        }
        Ok(())
    }

    fn problem(&self, what: String) -> JointError {
        JointError::Lola(format!(
            "LoLA ({}) {what}",
            crate::files::echo_path(&self.socket)
        ))
    }
}
