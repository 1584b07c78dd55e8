//! What starts a calibration: the SPL gesture on the robot's buttons, `SIGUSR1`
//! (`systemctl kill -s USR1 nao-camcal`), or `nao-camcal trigger` over a Unix socket. All
//! three end in one channel of [`TriggerEvent`]s that the service loop reads.
//!
//! A trigger is accepted only while no calibration runs, and the decision is made where the
//! trigger arrives, not in the service loop: [`TriggerSender::fire`] claims the shared
//! [`CalibrationState`] (idle → running) before it sends, so the socket can answer at once
//! even while the service is busy, and two triggers in the same instant cannot both start a
//! calibration. The claim travels inside the event and frees the state when the service
//! drops it, so a calibration that ends in any way (done, failed, panicked) frees it too.
//!
//! One daemon per config: [`listen`] first takes a lock ([`InstanceLock`], `flock(2)`) on
//! `<socket path>.lock`, also when the socket is off, and a second daemon is refused with
//! the first one's pid. The simulated robot locks its joint memory and frame socket the same
//! way.
//!
//! The gesture is read by the service (it polls the joints); it feeds
//! [`crate::daemon::gesture::GestureDetector`] and calls
//! [`TriggerSender::fire`]`(TriggerSource::Gesture)` on
//! [`crate::daemon::gesture::GestureEvent::Triggered`].

mod socket;

pub use socket::{client_socket_path, send_trigger, socket_path};

use crate::daemon::config::TriggerConfig;
use crate::lock::{InstanceLock, LockError};
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use tokio::signal::unix::{signal, SignalKind};
use tokio::sync::mpsc;
use tokio::task::JoinHandle;

/// Where a trigger came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TriggerSource {
    /// The front head button, then the chest button held.
    Gesture,
    /// `SIGUSR1`.
    Signal,
    /// A `calibrate` line on the trigger socket.
    Socket,
}

impl fmt::Display for TriggerSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Gesture => "gesture",
            Self::Signal => "signal",
            Self::Socket => "socket",
        })
    }
}

/// An accepted trigger: run one calibration, reporting progress through `claim`, then drop
/// the event (which makes the service idle again).
#[derive(Debug)]
pub struct TriggerEvent {
    /// Where it came from.
    pub source: TriggerSource,
    /// The running calibration's hold on [`CalibrationState`].
    pub claim: CalibrationClaim,
}

/// Whether a calibration runs, shared by the trigger sources and the service.
#[derive(Debug)]
pub struct CalibrationState {
    max_views: usize,
    running: Mutex<Option<Progress>>,
}

/// How far a running calibration is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Views taken so far.
    pub views: usize,
    /// Most views it takes (`[calibration] max_views`).
    pub max_views: usize,
}

impl fmt::Display for Progress {
    /// `view 3/10`, as in the refusal line and the systemd status.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "view {}/{}", self.views, self.max_views)
    }
}

impl CalibrationState {
    /// An idle service whose calibrations take at most `max_views` views.
    pub fn new(max_views: usize) -> Self {
        Self {
            max_views,
            running: Mutex::new(None),
        }
    }

    /// The running calibration's progress, or `None` when idle.
    pub fn running(&self) -> Option<Progress> {
        *self.lock()
    }

    /// Idle → running at view 0, or the progress of the calibration already running.
    fn try_claim(self: &Arc<Self>) -> Result<CalibrationClaim, Progress> {
        let mut running = self.lock();
        if let Some(progress) = *running {
            return Err(progress);
        }
        *running = Some(Progress {
            views: 0,
            max_views: self.max_views,
        });
        Ok(CalibrationClaim {
            state: Arc::clone(self),
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Option<Progress>> {
        // The guarded value is a plain Copy state: a panic elsewhere cannot leave it torn.
        self.running.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// Proof that a calibration runs; dropping it makes the service idle.
#[derive(Debug)]
pub struct CalibrationClaim {
    state: Arc<CalibrationState>,
}

impl CalibrationClaim {
    /// Records that `views` views are taken (shown to refused triggers).
    pub fn set_views(&self, views: usize) {
        if let Some(progress) = self.state.lock().as_mut() {
            progress.views = views;
        }
    }

    /// The progress last recorded.
    pub fn progress(&self) -> Progress {
        self.state.running().unwrap_or(Progress {
            views: 0,
            max_views: self.state.max_views,
        })
    }
}

impl Drop for CalibrationClaim {
    fn drop(&mut self) {
        *self.state.lock() = None;
    }
}

/// Why a trigger was not accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// A calibration is already running.
    #[error("a calibration is running ({0})")]
    Busy(Progress),
    /// The service no longer reads triggers.
    #[error("nao-camcal is shutting down")]
    Stopped,
}

/// The sending side of the trigger channel, cloned into every source.
#[derive(Debug, Clone)]
pub struct TriggerSender {
    events: mpsc::Sender<TriggerEvent>,
    state: Arc<CalibrationState>,
}

/// A trigger channel for calibrations of at most `max_views` views: the sender for the
/// sources (and the service's gesture detector), the receiver for the service loop.
pub fn channel(max_views: usize) -> (TriggerSender, mpsc::Receiver<TriggerEvent>) {
    // One slot is enough: an event holds the claim, so at most one is ever in flight.
    let (events, receiver) = mpsc::channel(1);
    let state = Arc::new(CalibrationState::new(max_views));
    (TriggerSender { events, state }, receiver)
}

impl TriggerSender {
    /// Starts a calibration unless one is running; logs the decision either way.
    pub fn fire(&self, source: TriggerSource) -> Result<(), Refusal> {
        self.reserve(source).map(Reserved::send)
    }

    /// Claims the state and a slot in the channel for a trigger from `source` without sending
    /// it yet: the socket answers its client first and sends only when the answer was
    /// delivered, so a request whose client has gone starts nothing. Refusals are logged.
    pub fn reserve(&self, source: TriggerSource) -> Result<Reserved<'_>, Refusal> {
        let reserved = self
            .state
            .try_claim()
            .map_err(Refusal::Busy)
            .and_then(|claim| {
                // A closed channel drops the claim here, which frees the state.
                let permit = self.events.try_reserve().map_err(|_| Refusal::Stopped)?;
                Ok(Reserved {
                    source,
                    claim,
                    permit,
                })
            });
        if let Err(refusal) = &reserved {
            tracing::info!(
                %source,
                reason = %refusal,
                "trigger by {source} refused: {refusal}"
            );
        }
        reserved
    }

    /// The state the sources consult (for the service's status line).
    pub fn state(&self) -> &Arc<CalibrationState> {
        &self.state
    }
}

/// An accepted trigger that holds the state and its channel slot but has not reached the
/// service: [`Reserved::send`] starts the calibration, dropping it (or
/// [`Reserved::withdraw`]) leaves the service idle.
#[derive(Debug)]
pub struct Reserved<'a> {
    source: TriggerSource,
    claim: CalibrationClaim,
    permit: mpsc::Permit<'a, TriggerEvent>,
}

impl Reserved<'_> {
    /// Sends the trigger to the service loop (cannot fail: the slot is held).
    pub fn send(self) {
        let source = self.source;
        self.permit.send(TriggerEvent {
            source,
            claim: self.claim,
        });
        tracing::info!(%source, "calibration triggered by {source}");
    }

    /// Gives the trigger up, saying why; the service stays idle.
    pub fn withdraw(self, why: &str) {
        let source = self.source;
        tracing::info!(%source, reason = why, "trigger by {source} withdrawn: {why}");
    }
}

/// Why the trigger sources could not start, or `nao-camcal trigger` could not reach them.
#[derive(Debug, thiserror::Error)]
pub enum TriggerError {
    /// Nothing listens on the socket (no file, or a stale one).
    #[error(
        "no daemon listening on {}: is nao-camcal running? (systemctl status nao-camcal)",
        path.display()
    )]
    NoDaemon {
        /// The socket tried.
        path: PathBuf,
    },
    /// The socket is someone else's (it is mode 0600).
    #[error(
        "permission denied on {}: the trigger socket is mode 0600, run as the daemon's user",
        path.display()
    )]
    PermissionDenied {
        /// The socket tried.
        path: PathBuf,
    },
    /// The daemon did not answer in time.
    #[error("no answer from nao-camcal on {} within {seconds} s", path.display())]
    Timeout {
        /// The socket tried.
        path: PathBuf,
        /// How long we waited.
        seconds: u64,
    },
    /// The daemon closed the connection without a reply line.
    #[error("nao-camcal on {} closed the connection without answering", path.display())]
    NoReply {
        /// The socket tried.
        path: PathBuf,
    },
    /// Another failure talking to the socket.
    #[error("talking to nao-camcal on {}: {source}", path.display())]
    Io {
        /// The socket tried.
        path: PathBuf,
        /// The system's reason.
        source: std::io::Error,
    },
    /// The socket's directory could not be made.
    #[error(
        "cannot create the trigger socket's directory {}: {source}: set [trigger] socket_path",
        dir.display()
    )]
    Directory {
        /// The directory.
        dir: PathBuf,
        /// The system's reason.
        source: std::io::Error,
    },
    /// The socket's directory in a shared place is not safely ours.
    #[error(
        "the trigger socket's directory {} {reason}: remove it or set [trigger] socket_path",
        dir.display()
    )]
    UnsafeDirectory {
        /// The directory.
        dir: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// Something that is not a socket sits at the socket path.
    #[error("{} exists and is not a socket: remove it or set [trigger] socket_path", path.display())]
    NotASocket {
        /// The path.
        path: PathBuf,
    },
    /// A live daemon already listens there.
    #[error(
        "another nao-camcal is listening on {}: stop it first (systemctl stop nao-camcal)",
        path.display()
    )]
    AlreadyListening {
        /// The socket.
        path: PathBuf,
    },
    /// Binding or securing the socket failed.
    #[error("cannot listen on {}: {source}", path.display())]
    Bind {
        /// The socket.
        path: PathBuf,
        /// The system's reason.
        source: std::io::Error,
    },
    /// Another daemon with this socket path runs (or the lock beside it cannot be taken).
    #[error(transparent)]
    Locked(#[from] LockError),
    /// The SIGUSR1 handler could not be installed.
    #[error("cannot handle SIGUSR1: {source}: set [trigger] signal = false")]
    Signal {
        /// The system's reason.
        source: std::io::Error,
    },
}

/// The running signal and socket sources; dropping it stops them and removes the socket.
#[derive(Debug)]
pub struct TriggerListeners {
    tasks: Vec<JoinHandle<()>>,
    socket: Option<socket::SocketFile>,
    /// Held for the service's life; last, so the socket file goes before the lock.
    _lock: InstanceLock,
}

/// Starts the sources `config` enables other than the gesture (which the service feeds):
/// the `SIGUSR1` handler and the trigger socket. Must run inside a tokio runtime.
///
/// First it takes the daemon's lock, `<socket path>.lock` (also when the socket is off): two
/// daemons with one config would both calibrate on one trigger and write one output.
pub fn listen(
    config: &TriggerConfig,
    sender: &TriggerSender,
) -> Result<TriggerListeners, TriggerError> {
    let lock = socket::lock(&socket_path(config))?;
    let mut listeners = TriggerListeners {
        tasks: Vec::new(),
        socket: None,
        _lock: lock,
    };
    if config.signal {
        let mut usr1 = signal(SignalKind::user_defined1())
            .map_err(|source| TriggerError::Signal { source })?;
        let sender = sender.clone();
        listeners.tasks.push(tokio::spawn(async move {
            while usr1.recv().await.is_some() {
                let _ = sender.fire(TriggerSource::Signal);
            }
        }));
    }
    if config.socket {
        let path = socket_path(config);
        let (file, listener) = socket::bind(&path)?;
        tracing::info!(socket = %path.display(), "listening for triggers");
        listeners.socket = Some(file);
        listeners
            .tasks
            .push(tokio::spawn(socket::serve(listener, sender.clone())));
    }
    Ok(listeners)
}

impl TriggerListeners {
    /// The trigger socket, when it is enabled.
    pub fn socket_path(&self) -> Option<&Path> {
        self.socket.as_ref().map(|s| s.path())
    }
}

impl Drop for TriggerListeners {
    fn drop(&mut self) {
        for task in &self.tasks {
            task.abort();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_trigger_while_one_runs_is_refused_with_the_progress() {
        let (sender, mut events) = channel(10);
        sender.fire(TriggerSource::Gesture).unwrap();
        let event = events.try_recv().expect("the first trigger is sent");
        assert_eq!(event.source, TriggerSource::Gesture);
        event.claim.set_views(3);
        let refusal = sender.fire(TriggerSource::Socket).unwrap_err();
        assert_eq!(refusal.to_string(), "a calibration is running (view 3/10)");
        assert!(
            events.try_recv().is_err(),
            "the refused trigger is not sent"
        );
    }

    #[test]
    fn dropping_the_event_makes_the_service_idle_again() {
        let (sender, mut events) = channel(10);
        sender.fire(TriggerSource::Signal).unwrap();
        assert!(sender.state().running().is_some());
        drop(events.try_recv().unwrap());
        assert_eq!(sender.state().running(), None);
        sender.fire(TriggerSource::Signal).unwrap();
        assert_eq!(events.try_recv().unwrap().source, TriggerSource::Signal);
    }

    #[test]
    fn an_accepted_trigger_waiting_in_the_channel_blocks_others() {
        let (sender, _events) = channel(10);
        sender.fire(TriggerSource::Socket).unwrap();
        assert_eq!(
            sender.fire(TriggerSource::Gesture),
            Err(Refusal::Busy(Progress {
                views: 0,
                max_views: 10
            }))
        );
    }

    #[test]
    fn a_closed_service_refuses_and_stays_idle() {
        let (sender, events) = channel(10);
        drop(events);
        assert_eq!(sender.fire(TriggerSource::Socket), Err(Refusal::Stopped));
        assert_eq!(sender.state().running(), None);
    }
}
