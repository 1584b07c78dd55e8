//! The daemon's edges to the system, for real: SIGUSR1 delivered to this process, the trigger
//! socket spoken by the `nao-camcal trigger` client, systemd's notification socket, and
//! journald's native protocol (a fake journal socket on a private /run, see
//! docs/nao-facts.md#tools-the-checks-rely-on).

use nao_camcal::daemon::config::TriggerConfig;
use nao_camcal::daemon::logging::{init_daemon_logging, LogTarget};
use nao_camcal::daemon::notify::{watchdog_interval, Notifier};
use nao_camcal::daemon::trigger::{self, send_trigger, TriggerError, TriggerSource};
use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// Safety net for awaits that must complete; never part of what is asserted.
const HANG: Duration = Duration::from_secs(20);

fn socket_only(path: &Path) -> TriggerConfig {
    TriggerConfig {
        signal: false,
        socket_path: Some(path.to_path_buf()),
        ..TriggerConfig::default()
    }
}

async fn client(path: &Path) -> Result<String, TriggerError> {
    let path = path.to_path_buf();
    tokio::task::spawn_blocking(move || send_trigger(&path))
        .await
        .expect("client thread")
}

/// Catches a SIGUSR1 handler that is installed late (the default action kills the process)
/// or whose events never reach the channel.
#[tokio::test]
async fn sigusr1_sends_a_signal_trigger() {
    let dir = tempfile::tempdir().unwrap();
    let config = TriggerConfig {
        socket: false,
        // The daemon's lock goes beside the socket path even when the socket is off.
        socket_path: Some(dir.path().join("trigger.sock")),
        ..TriggerConfig::default()
    };
    let (sender, mut events) = trigger::channel(10);
    let listeners = trigger::listen(&config, &sender).expect("install SIGUSR1 handler");
    assert_eq!(listeners.socket_path(), None);
    // SAFETY: kill with our own pid and a signal whose handler is installed above.
    let rc = unsafe { libc::kill(libc::getpid(), libc::SIGUSR1) };
    assert_eq!(rc, 0);
    let event = tokio::time::timeout(HANG, events.recv())
        .await
        .expect("the signal arrives")
        .expect("channel open");
    assert_eq!(event.source, TriggerSource::Signal);
}

/// The whole socket protocol: accepted, refused with the progress while a calibration runs,
/// accepted again once it ends, and a clear error after the daemon is gone.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn socket_trigger_is_accepted_refused_while_running_and_gone_after_stop() {
    let dir = tempfile::tempdir().unwrap();
    let socket_dir = dir.path().join("run").join("nao-camcal");
    let path = socket_dir.join("trigger.sock");
    let (sender, mut events) = trigger::channel(10);
    let listeners = trigger::listen(&socket_only(&path), &sender).expect("listen");
    assert_eq!(listeners.socket_path(), Some(path.as_path()));
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode(&path), 0o600, "socket mode");
    assert_eq!(mode(&socket_dir), 0o700, "directory mode");

    assert_eq!(client(&path).await.unwrap(), "accepted");
    let event = tokio::time::timeout(HANG, events.recv())
        .await
        .unwrap()
        .unwrap();
    assert_eq!(event.source, TriggerSource::Socket);
    event.claim.set_views(3);
    assert_eq!(
        client(&path).await.unwrap(),
        "refused: a calibration is running (view 3/10)"
    );
    drop(event);
    assert_eq!(client(&path).await.unwrap(), "accepted");

    drop(listeners);
    assert!(!path.exists(), "the socket file is removed at stop");
    let err = client(&path).await.unwrap_err();
    assert!(matches!(err, TriggerError::NoDaemon { .. }), "{err}");
    assert!(err.to_string().contains("is nao-camcal running?"), "{err}");
}

/// A crashed daemon leaves its socket file behind; the next start must replace it, while a
/// second daemon next to a live one must not steal its socket: its lock refuses it.
#[tokio::test]
async fn stale_socket_is_replaced_and_live_one_is_kept() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trigger.sock");
    drop(std::os::unix::net::UnixListener::bind(&path).unwrap());
    assert!(path.exists());
    let (sender, _events) = trigger::channel(10);
    let first = trigger::listen(&socket_only(&path), &sender).expect("stale file replaced");
    let err = trigger::listen(&socket_only(&path), &sender).unwrap_err();
    assert!(matches!(err, TriggerError::Locked(_)), "{err}");
    assert!(
        err.to_string().contains("trigger.sock.lock"),
        "names the lock: {err}"
    );
    assert!(path.exists(), "the live socket is kept");
    drop(first);
    assert!(!dir.path().join("trigger.sock.lock").exists());
}

/// `from_env` and `watchdog_interval` read process-global variables, so they are all set
/// and checked in this one test.
#[test]
fn notifier_and_watchdog_follow_the_environment() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notify.sock");
    let systemd = UnixDatagram::bind(&path).unwrap();
    systemd.set_read_timeout(Some(HANG)).unwrap();
    std::env::set_var("NOTIFY_SOCKET", &path);
    std::env::set_var("WATCHDOG_USEC", "6000000");
    std::env::set_var("WATCHDOG_PID", std::process::id().to_string());

    let notifier = Notifier::from_env().expect("path in NOTIFY_SOCKET");
    notifier.ready().unwrap();
    let mut buf = [0u8; 64];
    let n = systemd.recv(&mut buf).unwrap();
    assert_eq!(&buf[..n], b"READY=1");
    assert_eq!(watchdog_interval(), Some(Duration::from_secs(6)));

    std::env::set_var("WATCHDOG_PID", "1");
    assert_eq!(watchdog_interval(), None, "another process's watchdog");
    std::env::remove_var("NOTIFY_SOCKET");
    std::env::remove_var("WATCHDOG_USEC");
    std::env::remove_var("WATCHDOG_PID");
    assert!(!Notifier::from_env().unwrap().is_enabled());
    assert_eq!(watchdog_interval(), None);
}

// ---- journald ----------------------------------------------------------------------------

/// Set in the child process that runs a logging test on a private /run.
const CHILD_ENV: &str = "NAO_CAMCAL_LOGGING_CHILD";

/// Records arrive in the native journal protocol with MESSAGE, PRIORITY, our identifier and
/// the event's fields named as written (no `F_` prefix); debug events stay out by default.
#[test]
fn journal_records_carry_message_priority_and_unprefixed_fields() {
    match std::env::var(CHILD_ENV).as_deref() {
        Ok("journal") => journal_child(),
        Ok(_) => {}
        Err(_) => {
            run_on_private_run(
                "journal_records_carry_message_priority_and_unprefixed_fields",
                "journal",
            );
        }
    }
}

/// Without a journal socket the log is plain lines on stderr, fields as `key=value`.
#[test]
fn without_a_journal_the_log_is_plain_lines_on_stderr() {
    match std::env::var(CHILD_ENV).as_deref() {
        Ok("stderr") => stderr_child(),
        Ok(_) => {}
        Err(_) => {
            let Some(stderr) = run_on_private_run(
                "without_a_journal_the_log_is_plain_lines_on_stderr",
                "stderr",
            ) else {
                return;
            };
            let line = stderr
                .lines()
                .find(|l| l.contains("calibration written"))
                .unwrap_or_else(|| panic!("no log line on stderr:\n{stderr}"));
            assert!(line.contains("offset_pitch_deg=1.25"), "{line}");
            assert!(line.contains("rms_px=0.75"), "{line}");
            assert!(line.contains("INFO"), "{line}");
            assert!(
                !line.contains('\x1b'),
                "no ANSI colours off a terminal: {line:?}"
            );
            assert!(!stderr.contains("not wanted"), "debug is off by default");
        }
    }
}

/// Re-runs test `name` of this binary in a new mount namespace with an empty tmpfs on /run.
/// Returns the child's stderr, or `None` (with the reason printed) where this is not
/// permitted.
fn run_on_private_run(name: &str, mode: &str) -> Option<String> {
    let Some(unshare) = unshare_flags() else {
        eprintln!("skipped {name}: cannot create a mount namespace here (unshare -m / -rm)");
        return None;
    };
    let exe = std::env::current_exe().unwrap();
    let output = Command::new("unshare")
        .args(unshare)
        .args(["--propagation", "private", "sh", "-c"])
        .arg(r#"mount -t tmpfs tmpfs /run || exit 77; exec "$0" "$@""#)
        .arg(&exe)
        .arg("--exact")
        .arg(crate::harness_name(module_path!(), name))
        .args(["--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, mode)
        .env_remove("RUST_LOG")
        .stdin(Stdio::null())
        .output()
        .expect("run unshare");
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    if output.status.code() == Some(77) {
        eprintln!("skipped {name}: cannot mount a tmpfs on /run: {stderr}");
        return None;
    }
    assert!(
        output.status.success(),
        "child {mode} failed ({}):\n{stdout}\n{stderr}",
        output.status
    );
    assert!(
        stdout.contains("1 passed"),
        "the child ran the test:\n{stdout}"
    );
    Some(stderr)
}

fn unshare_flags() -> Option<&'static [&'static str]> {
    [&["-m"][..], &["-r", "-m"][..]].into_iter().find(|flags| {
        Command::new("unshare")
            .args(*flags)
            .arg("true")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    })
}

fn journal_child() {
    let socket_path = PathBuf::from("/run/systemd/journal/socket");
    std::fs::create_dir_all(socket_path.parent().unwrap()).unwrap();
    let journal = UnixDatagram::bind(&socket_path).expect("bind fake journal socket");
    journal.set_read_timeout(Some(HANG)).unwrap();

    assert_eq!(init_daemon_logging(0), LogTarget::Journal);
    tracing::debug!(detail = 1, "not wanted");
    tracing::info!(
        offset_pitch_deg = 1.25,
        rms_px = 0.75,
        "calibration written"
    );

    let mut buf = vec![0u8; 1 << 16];
    let record = loop {
        let n = journal.recv(&mut buf).expect("a record arrives");
        if n > 0 {
            // The layer probes the socket with an empty datagram first.
            break parse_journal_record(&buf[..n]);
        }
    };
    let field = |key: &str| {
        record
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    };
    assert_eq!(field("MESSAGE"), Some("calibration written"), "{record:?}");
    assert_eq!(field("PRIORITY"), Some("6"), "{record:?}");
    assert_eq!(field("SYSLOG_IDENTIFIER"), Some("nao-camcal"), "{record:?}");
    assert_eq!(field("OFFSET_PITCH_DEG"), Some("1.25"), "{record:?}");
    assert_eq!(field("RMS_PX"), Some("0.75"), "{record:?}");
    assert_eq!(field("F_OFFSET_PITCH_DEG"), None, "{record:?}");
}

fn stderr_child() {
    assert!(!Path::new("/run/systemd/journal/socket").exists());
    assert_eq!(init_daemon_logging(0), LogTarget::Stderr);
    tracing::debug!(detail = 1, "not wanted");
    tracing::info!(
        offset_pitch_deg = 1.25,
        rms_px = 0.75,
        "calibration written"
    );
}

/// Parses journald's native protocol: `KEY=value\n`, or `KEY\n` + little-endian u64 length +
/// value + `\n` for values that may hold newlines.
fn parse_journal_record(mut data: &[u8]) -> Vec<(String, String)> {
    let mut fields = Vec::new();
    while !data.is_empty() {
        let end = data
            .iter()
            .position(|&b| b == b'=' || b == b'\n')
            .expect("field name ends");
        let key = String::from_utf8(data[..end].to_vec()).unwrap();
        if data[end] == b'=' {
            let rest = &data[end + 1..];
            let nl = rest.iter().position(|&b| b == b'\n').expect("value ends");
            fields.push((key, String::from_utf8_lossy(&rest[..nl]).into_owned()));
            data = &rest[nl + 1..];
        } else {
            let rest = &data[end + 1..];
            let len = u64::from_le_bytes(rest[..8].try_into().unwrap()) as usize;
            let value = &rest[8..8 + len];
            assert_eq!(
                rest[8 + len],
                b'\n',
                "binary field {key} ends with a newline"
            );
            fields.push((key, String::from_utf8_lossy(value).into_owned()));
            data = &rest[8 + len + 1..];
        }
    }
    fields
}

// ---- the real binary ---------------------------------------------------------------------

const BIN: &str = env!("CARGO_BIN_EXE_nao-camcal");

/// A `nao-camcal run` child on a config of its own in `dir` (no joint memory, no camera: it
/// starts and waits for triggers), its stderr in a file.
struct Daemon {
    child: std::process::Child,
    socket: PathBuf,
    log: PathBuf,
}

fn daemon_config(dir: &Path) -> PathBuf {
    let config = dir.join("nao-camcal.toml");
    std::fs::write(
        &config,
        format!(
            "[joints]\nshm_name = \"/nao_camcal_signals_absent_{}\"\n[trigger]\ngesture = false\nsignal = false\nsocket_path = \"{}\"\n[output]\npath = \"{}\"\n",
            std::process::id(),
            dir.join("trigger.sock").display(),
            dir.join("offsets.toml").display()
        ),
    )
    .unwrap();
    config
}

impl Daemon {
    /// Starts the daemon on `config`, logging to `log`; does not wait.
    fn spawn(config: &Path, log: &Path) -> Self {
        let child = Command::new(BIN)
            .args(["run", "--config"])
            .arg(config)
            .env_remove("RUST_LOG")
            .env_remove("NOTIFY_SOCKET")
            .env_remove("WATCHDOG_USEC")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(log).unwrap())
            .spawn()
            .expect("start nao-camcal run");
        let dir = config.parent().unwrap();
        Self {
            child,
            socket: dir.join("trigger.sock"),
            log: log.to_path_buf(),
        }
    }

    /// Starts the daemon and waits for its ready line.
    fn start(dir: &Path) -> Self {
        let daemon = Self::spawn(&daemon_config(dir), &dir.join("run.log"));
        daemon.wait_for_log("nao-camcal ready");
        daemon
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Waits (up to 10 s) until the log holds `text`.
    fn wait_for_log(&self, text: &str) {
        let until = std::time::Instant::now() + Duration::from_secs(10);
        while !self.log().contains(text) {
            assert!(
                std::time::Instant::now() < until,
                "no {text:?} in the log:\n{}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits (up to 10 s) until every thread is stopped: SIGSTOP arrives asynchronously.
    fn wait_stopped(&self) {
        let tasks = PathBuf::from(format!("/proc/{}/task", self.child.id()));
        let stopped = || {
            std::fs::read_dir(&tasks).unwrap().all(|t| {
                let stat =
                    std::fs::read_to_string(t.unwrap().path().join("stat")).unwrap_or_default();
                // The state follows the parenthesised command name.
                stat.rsplit_once(") ")
                    .is_some_and(|(_, rest)| rest.starts_with('T'))
            })
        };
        let until = std::time::Instant::now() + Duration::from_secs(10);
        while !stopped() {
            assert!(std::time::Instant::now() < until, "the daemon did not stop");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn signal(&self, signal: libc::c_int) {
        // SAFETY: kill on our own child's pid.
        assert_eq!(unsafe { libc::kill(self.child.id() as i32, signal) }, 0);
    }

    /// Waits up to `limit` for the exit; kills and fails past it.
    fn wait_exit(&mut self, limit: Duration) -> std::process::ExitStatus {
        let until = std::time::Instant::now() + limit;
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return status;
            }
            if std::time::Instant::now() >= until {
                let _ = self.child.kill();
                panic!("the daemon did not exit within {limit:?}:\n{}", self.log());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// SIGHUP (a closed ssh session, `kill -HUP`) stops the daemon as SIGTERM does: one log line
/// saying the config is not reloaded and how to apply a new one, exit 0, the socket removed.
/// Without a handler it died of the signal (rc 129), silently, its socket left behind.
#[test]
fn sighup_logs_one_line_and_exits_cleanly_without_its_socket() {
    let dir = tempfile::tempdir().unwrap();
    let mut daemon = Daemon::start(dir.path());
    assert!(daemon.socket.exists(), "the daemon listens");
    daemon.signal(libc::SIGHUP);
    let status = daemon.wait_exit(Duration::from_secs(5));
    let log = daemon.log();
    assert_eq!(status.code(), Some(0), "{status}:\n{log}");
    let line = log
        .lines()
        .find(|l| l.contains("SIGHUP"))
        .unwrap_or_else(|| panic!("no SIGHUP line in the log:\n{log}"));
    assert!(line.contains("systemctl restart nao-camcal"), "{line}");
    assert!(!daemon.socket.exists(), "the socket file is removed");
    assert!(!log.contains("panicked"), "{log}");
    let ready = log
        .lines()
        .find(|l| l.contains("nao-camcal ready"))
        .unwrap();
    assert!(
        !ready.contains("gesture") && ready.contains(&daemon.socket.display().to_string()),
        "the ready line names the socket, and no gesture when it is off: {ready}"
    );
}

/// A `nao-camcal trigger` that gave up while the daemon could not run (stopped here with
/// SIGSTOP, as a swapping robot stalls it) left its request in the socket: once the daemon
/// runs again that request must not start a calibration, and the next client still gets
/// `accepted` at once.
#[test]
fn a_trigger_whose_client_gave_up_starts_no_calibration() {
    let dir = tempfile::tempdir().unwrap();
    let daemon = Daemon::start(dir.path());
    daemon.signal(libc::SIGSTOP);
    daemon.wait_stopped();
    {
        let mut client = std::os::unix::net::UnixStream::connect(&daemon.socket).unwrap();
        std::io::Write::write_all(&mut client, b"calibrate\n").unwrap();
        // The client gives up and goes.
    }
    daemon.signal(libc::SIGCONT);
    daemon.wait_for_log("withdrawn");
    let log = daemon.log();
    assert!(
        !log.contains("calibration triggered"),
        "a calibration started for a client that was gone:\n{log}"
    );
    let out = Command::new(BIN)
        .args(["trigger", "--config"])
        .arg(dir.path().join("nao-camcal.toml"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}\n{}", daemon.log());
    daemon.wait_for_log("calibration triggered by socket");
}

/// Two daemons on one config: the second stops within 5 s with one error line naming the lock
/// file and the first one's pid; the first keeps its socket and still answers. After the
/// first is SIGKILLed (socket and lock file left behind), a new one starts: no stale lock.
#[test]
fn a_second_daemon_on_one_config_is_refused_and_a_killed_ones_lock_is_not_stale() {
    let dir = tempfile::tempdir().unwrap();
    let mut first = Daemon::start(dir.path());
    let config = dir.path().join("nao-camcal.toml");
    let mut second = Daemon::spawn(&config, &dir.path().join("second.log"));
    let status = second.wait_exit(Duration::from_secs(5));
    assert_eq!(status.code(), Some(1), "{}", second.log());
    let log = second.log();
    let errors: Vec<&str> = log.lines().filter(|l| l.starts_with("error: ")).collect();
    assert_eq!(errors.len(), 1, "{log}");
    let lock = dir.path().join("trigger.sock.lock");
    assert!(
        errors[0].contains(&lock.display().to_string())
            && errors[0].contains(&format!("pid {}", first.child.id()))
            && errors[0].len() < 300,
        "{}",
        errors[0]
    );
    assert!(first.socket.exists(), "the first one's socket is kept");
    let out = Command::new(BIN)
        .args(["trigger", "--config"])
        .arg(&config)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "the first still answers");
    first.wait_for_log("calibration triggered by socket");

    first.signal(libc::SIGKILL);
    first.wait_exit(Duration::from_secs(5));
    assert!(first.socket.exists() && lock.exists(), "a kill leaves both");
    let mut third = Daemon::spawn(&config, &dir.path().join("third.log"));
    third.wait_for_log("nao-camcal ready");
    third.signal(libc::SIGTERM);
    assert_eq!(third.wait_exit(Duration::from_secs(5)).code(), Some(0));
    assert!(!lock.exists(), "a clean exit removes the lock file");
}

/// Catches: two daemons whose sockets differ (a shell's XDG_RUNTIME_DIR beside the unit's
/// RUNTIME_DIRECTORY) but whose output is one, both running and writing one file and one
/// history (the second's start settled the first's pending line as aborted).
#[test]
fn a_second_daemon_on_one_output_is_refused_whatever_its_socket() {
    let dir = tempfile::tempdir().unwrap();
    let mut first = Daemon::start(dir.path());
    let other = dir.path().join("other");
    std::fs::create_dir(&other).unwrap();
    let text = std::fs::read_to_string(dir.path().join("nao-camcal.toml")).unwrap();
    let config = other.join("nao-camcal.toml");
    let first_socket = dir.path().join("trigger.sock").display().to_string();
    let second_socket = other.join("trigger.sock").display().to_string();
    std::fs::write(&config, text.replace(&first_socket, &second_socket)).unwrap();
    let mut second = Daemon::spawn(&config, &other.join("second.log"));
    let status = second.wait_exit(Duration::from_secs(5));
    assert_eq!(status.code(), Some(1), "{}", second.log());
    let log = second.log();
    let errors: Vec<&str> = log.lines().filter(|l| l.starts_with("error: ")).collect();
    assert_eq!(errors.len(), 1, "{log}");
    assert!(
        errors[0].contains("offsets.toml.history.lock")
            && errors[0].contains("[output] path")
            && errors[0].contains(&format!("pid {}", first.child.id()))
            && errors[0].chars().count() < 300,
        "{}",
        errors[0]
    );
    first.signal(libc::SIGTERM);
    assert_eq!(first.wait_exit(Duration::from_secs(5)).code(), Some(0));
}
