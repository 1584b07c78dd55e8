//! The daemon's log: to the systemd journal when there is one, so results are fields to
//! filter on (`journalctl -t nao-camcal OFFSET_PITCH_DEG=...`), else one plain line per event
//! on stderr.
//!
//! Event fields keep their names, upper-cased: `tracing::info!(offset_pitch_deg = x, rms_px =
//! y, "calibration written")` arrives as `OFFSET_PITCH_DEG` and `RMS_PX` (tracing-journald
//! would prefix them `F_` by default). A field must therefore not be named like a journal
//! field of its own (`priority`, `message`, `syslog_identifier`, ...).
//!
//! The journal is used only when its socket exists and stderr is not a terminal: a person who
//! starts the daemon from a shell on the robot sees its log there.

use std::io::IsTerminal;
use std::path::Path;
use tracing_journald::{Priority, PriorityMappings};
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::EnvFilter;

/// journald's native-protocol socket.
const JOURNAL_SOCKET: &str = "/run/systemd/journal/socket";
/// `SYSLOG_IDENTIFIER` of every record (`journalctl -t nao-camcal`).
const SYSLOG_IDENTIFIER: &str = "nao-camcal";

/// syslog's meaning of the levels (tracing-journald's default makes every info a "notice"):
/// info is routine (6), debug and trace are debugging (7).
const PRIORITIES: PriorityMappings = PriorityMappings {
    error: Priority::Error,
    warn: Priority::Warning,
    info: Priority::Informational,
    debug: Priority::Debug,
    trace: Priority::Debug,
};

/// Where the log went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogTarget {
    /// The systemd journal, with structured fields.
    Journal,
    /// Plain lines on stderr.
    Stderr,
    /// A global subscriber was already installed; nothing changed.
    AlreadySet,
}

/// Installs the daemon's global subscriber: one line per step by default (the core's
/// per-stage lines only from `-v` on), `-v` info everywhere, `-vv` debug, `-vvv` trace;
/// `RUST_LOG` (tracing-subscriber's filter syntax) wins when set.
pub fn init_daemon_logging(verbosity: u8) -> LogTarget {
    let level = match verbosity {
        0 => "info,nao_camcal::calibration=warn,nao_camcal::pipeline=warn",
        1 => "info",
        2 => "debug",
        _ => "trace",
    };
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(level));
    let stderr_is_terminal = std::io::stderr().is_terminal();
    let journal = if Path::new(JOURNAL_SOCKET).exists() && !stderr_is_terminal {
        // An existing socket nobody reads (journald stopped) fails here: use stderr then.
        tracing_journald::layer().ok().map(|layer| {
            layer
                .with_syslog_identifier(SYSLOG_IDENTIFIER.to_string())
                .with_field_prefix(None)
                .with_priority_mappings(PRIORITIES)
        })
    } else {
        None
    };
    let target = if journal.is_some() {
        LogTarget::Journal
    } else {
        LogTarget::Stderr
    };
    let stderr = journal.is_none().then(|| {
        tracing_subscriber::fmt::layer()
            .with_writer(std::io::stderr)
            .with_ansi(stderr_is_terminal)
    });
    let installed = tracing_subscriber::registry()
        .with(filter)
        .with(journal)
        .with(stderr)
        .try_init();
    match installed {
        Ok(()) => target,
        Err(_) => LogTarget::AlreadySet,
    }
}
