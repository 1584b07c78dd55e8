//! systemd service notifications (`sd_notify(3)`), spoken directly: one datagram of
//! `KEY=value` lines to the socket named by `NOTIFY_SOCKET`. A `Type=notify` unit waits for
//! `READY=1`, shows `STATUS=` in `systemctl status`, and with `WatchdogSec=` restarts the
//! service when `WATCHDOG=1` pings stop. Outside systemd (no `NOTIFY_SOCKET`) every call is a
//! no-op, so the same service runs from a shell.
//!
//! Known limit: `vsock:` addresses (systemd inside a VM) are not supported; such a
//! `NOTIFY_SOCKET` is refused with an error naming it.
//!
//! Why not the `sd-notify` crate: its `notify` reads `NOTIFY_SOCKET` from the process's
//! environment on every call and cannot be given a socket. [`Notifier::new`] takes one, so the
//! service tests point a running service at their own socket; with the crate they would have
//! to set the variable for the whole test binary while other tests' threads read the
//! environment (`std::env::set_var` is unsound then, and every service test running
//! at the same time would report to that socket). A `Notifier` also parses the address once,
//! at start, so a bad `NOTIFY_SOCKET` is one clear error before the service runs.

use std::ffi::{OsStr, OsString};
use std::os::linux::net::SocketAddrExt;
use std::os::unix::ffi::OsStrExt;
use std::os::unix::net::{SocketAddr, UnixDatagram};
use std::time::Duration;

/// Why a notification could not be set up or sent.
#[derive(Debug, thiserror::Error)]
pub enum NotifyError {
    /// `NOTIFY_SOCKET` is neither an absolute path nor an abstract name.
    #[error(
        "NOTIFY_SOCKET={value:?} is neither an absolute socket path nor an abstract name \
         (@name): start nao-camcal from a Type=notify systemd unit or unset NOTIFY_SOCKET"
    )]
    BadAddress {
        /// The variable's value.
        value: OsString,
    },
    /// The socket could not be created or the datagram not sent.
    #[error("cannot notify systemd on {socket:?}: {source}")]
    Send {
        /// The socket named by `NOTIFY_SOCKET`.
        socket: OsString,
        /// The system's reason.
        source: std::io::Error,
    },
}

/// The sending end of systemd's notification socket, or nothing outside systemd.
#[derive(Debug)]
pub struct Notifier {
    target: Option<Target>,
}

#[derive(Debug)]
struct Target {
    /// As given, for error messages.
    name: OsString,
    addr: SocketAddr,
    socket: UnixDatagram,
}

impl Notifier {
    /// The notifier of this process: systemd's socket from `NOTIFY_SOCKET`, or a no-op when
    /// the variable is unset or empty.
    pub fn from_env() -> Result<Self, NotifyError> {
        match std::env::var_os("NOTIFY_SOCKET") {
            Some(value) if !value.is_empty() => Self::new(value),
            _ => Ok(Self::disabled()),
        }
    }

    /// A notifier sending to `socket`: an absolute path, or `@name` for an abstract socket.
    pub fn new(socket: impl AsRef<OsStr>) -> Result<Self, NotifyError> {
        let name = socket.as_ref().to_os_string();
        let bytes = name.as_bytes();
        let addr = match bytes.first() {
            Some(b'/') => SocketAddr::from_pathname(&name),
            Some(b'@') => SocketAddr::from_abstract_name(&bytes[1..]),
            _ => return Err(NotifyError::BadAddress { value: name }),
        }
        .map_err(|source| NotifyError::Send {
            socket: name.clone(),
            source,
        })?;
        let socket = UnixDatagram::unbound().map_err(|source| NotifyError::Send {
            socket: name.clone(),
            source,
        })?;
        Ok(Self {
            target: Some(Target { name, addr, socket }),
        })
    }

    /// A notifier that sends nothing.
    pub fn disabled() -> Self {
        Self { target: None }
    }

    /// Whether notifications go anywhere (the service runs under systemd).
    pub fn is_enabled(&self) -> bool {
        self.target.is_some()
    }

    /// The service is up: systemd finishes starting the unit.
    pub fn ready(&self) -> Result<(), NotifyError> {
        self.send("READY=1")
    }

    /// One line for `systemctl status`, e.g. `calibrating: view 3/10`. Line breaks are sent as
    /// spaces: a newline would start another assignment.
    pub fn status(&self, text: &str) -> Result<(), NotifyError> {
        self.send(&format!("STATUS={}", text.replace(['\n', '\r'], " ")))
    }

    /// The service is alive (`WatchdogSec=`); send at least every half [`watchdog_interval`].
    pub fn watchdog(&self) -> Result<(), NotifyError> {
        self.send("WATCHDOG=1")
    }

    /// The service is shutting down.
    pub fn stopping(&self) -> Result<(), NotifyError> {
        self.send("STOPPING=1")
    }

    /// Sends `state` (newline-separated assignments) as one datagram.
    pub fn send(&self, state: &str) -> Result<(), NotifyError> {
        let Some(target) = &self.target else {
            return Ok(());
        };
        target
            .socket
            .send_to_addr(state.as_bytes(), &target.addr)
            .map(drop)
            .map_err(|source| NotifyError::Send {
                socket: target.name.clone(),
                source,
            })
    }
}

/// The watchdog timeout systemd enforces on this process (`WATCHDOG_USEC`), if any: `None`
/// without `WatchdogSec=`, or when `WATCHDOG_PID` names another process (a helper started by
/// the service). Ping with [`Notifier::watchdog`] every half of it.
pub fn watchdog_interval() -> Option<Duration> {
    let usec = std::env::var("WATCHDOG_USEC").ok();
    let pid = std::env::var("WATCHDOG_PID").ok();
    parse_watchdog(usec.as_deref(), pid.as_deref(), std::process::id())
}

/// [`watchdog_interval`] from the variables' values.
fn parse_watchdog(usec: Option<&str>, pid: Option<&str>, own_pid: u32) -> Option<Duration> {
    if let Some(pid) = pid {
        if pid.trim().parse::<u32>().ok()? != own_pid {
            return None;
        }
    }
    let usec: u64 = usec?.trim().parse().ok()?;
    (usec > 0).then(|| Duration::from_micros(usec))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fake_systemd() -> (tempfile::TempDir, std::path::PathBuf, UnixDatagram) {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("notify.sock");
        let socket = UnixDatagram::bind(&path).expect("bind fake NOTIFY_SOCKET");
        socket
            .set_read_timeout(Some(Duration::from_secs(5)))
            .expect("timeout");
        (dir, path, socket)
    }

    fn recv(socket: &UnixDatagram) -> String {
        let mut buf = [0u8; 512];
        let n = socket.recv(&mut buf).expect("a datagram arrives");
        String::from_utf8(buf[..n].to_vec()).expect("utf-8")
    }

    #[test]
    fn each_call_sends_exactly_its_datagram() {
        let (_dir, path, systemd) = fake_systemd();
        let notifier = Notifier::new(&path).expect("path address");
        assert!(notifier.is_enabled());
        notifier.ready().unwrap();
        assert_eq!(recv(&systemd), "READY=1");
        notifier.status("calibrating: view 3/10").unwrap();
        assert_eq!(recv(&systemd), "STATUS=calibrating: view 3/10");
        notifier.watchdog().unwrap();
        assert_eq!(recv(&systemd), "WATCHDOG=1");
        notifier.stopping().unwrap();
        assert_eq!(recv(&systemd), "STOPPING=1");
    }

    #[test]
    fn a_newline_in_the_status_cannot_inject_an_assignment() {
        let (_dir, path, systemd) = fake_systemd();
        let notifier = Notifier::new(&path).unwrap();
        notifier.status("failed\nREADY=1").unwrap();
        assert_eq!(recv(&systemd), "STATUS=failed READY=1");
    }

    #[test]
    fn abstract_socket_names_start_with_an_at_sign() {
        let name = format!("nao-camcal-test-notify-{}", std::process::id());
        let addr = SocketAddr::from_abstract_name(name.as_bytes()).unwrap();
        let systemd = UnixDatagram::bind_addr(&addr).expect("bind abstract socket");
        systemd
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        let notifier = Notifier::new(format!("@{name}")).unwrap();
        notifier.ready().unwrap();
        assert_eq!(recv(&systemd), "READY=1");
    }

    #[test]
    fn relative_or_vsock_addresses_are_refused_by_name() {
        for bad in ["notify.sock", "vsock:2:1234"] {
            let err = Notifier::new(bad).unwrap_err();
            assert!(matches!(err, NotifyError::BadAddress { .. }), "{err}");
            assert!(err.to_string().contains(bad), "{err}");
        }
    }

    #[test]
    fn a_missing_socket_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("gone.sock");
        let err = Notifier::new(&path).unwrap().ready().unwrap_err();
        assert!(err.to_string().contains("gone.sock"), "{err}");
    }

    #[test]
    fn disabled_notifier_sends_nothing_and_succeeds() {
        let notifier = Notifier::disabled();
        assert!(!notifier.is_enabled());
        notifier.ready().unwrap();
        notifier.watchdog().unwrap();
    }

    #[test]
    fn watchdog_interval_is_read_for_this_process_only() {
        let own = 4242;
        assert_eq!(
            parse_watchdog(Some("20000000"), None, own),
            Some(Duration::from_secs(20))
        );
        assert_eq!(
            parse_watchdog(Some("20000000"), Some("4242"), own),
            Some(Duration::from_secs(20))
        );
        assert_eq!(parse_watchdog(Some("20000000"), Some("17"), own), None);
        assert_eq!(parse_watchdog(None, Some("4242"), own), None);
        assert_eq!(parse_watchdog(Some("0"), None, own), None);
        assert_eq!(parse_watchdog(Some("soon"), None, own), None);
        assert_eq!(parse_watchdog(Some("20000000"), Some("me"), own), None);
    }
}
