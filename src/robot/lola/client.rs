//! LoLA's client: one thread owns the connection and answers every sensor message with a
//! command, so LoLA is never left without an answer however slow the calibration is. It
//! keeps the newest joint sample for the daemon ([`LolaJoints`]) and takes the head's goal
//! and the LEDs from a [`HeadControl`].
//!
//! Safety lives here, below every caller:
//! - commands are built by `HeadCommand`, which stiffens the two head joints only;
//! - a goal that is not renewed within the watchdog time is dropped: the head goes limp
//!   (a calibration stuck in a camera read or killed by a panic cannot hold the head);
//! - closing (and dropping) the client ramps the head to stiffness 0 and sends 0 for a few
//!   cycles before it disconnects;
//! - a LoLA that goes silent or away ends the thread; every later call says so.

use super::connection::LolaConnection;
use super::motion::{Goal, HeadDrive, HeadMotion};
use super::protocol::{HeadCommand, Leds, SensorMessage};
use crate::robot::joints::{check_values, JointError, JointSample, JointSource};
use crate::robot::monotonic_now;
use std::path::Path;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// LoLA's cycle.
pub const CYCLE: Duration = Duration::from_millis(12);
/// LoLA silent this long is gone (about 40 cycles).
const SILENCE: Duration = Duration::from_millis(500);
/// Cycles of stiffness 0 sent before disconnecting, so the last word LoLA heard is "limp".
const LIMP_CYCLES: u32 = 3;
/// The backend's name in messages.
const BACKEND: &str = "lola";
/// How long the last "limp" to a LoLA that went silent may take to send.
const LAST_WORD: Duration = Duration::from_millis(20);

/// What the thread and its callers share.
struct Shared {
    state: Mutex<State>,
    /// Signalled after every cycle.
    cycled: Condvar,
}

struct State {
    latest: Option<JointSample>,
    /// Why the connection ended, once it has.
    lost: Option<String>,
    goal: Goal,
    /// When the goal was last renewed.
    steered_at: Instant,
    leds: Leds,
    motion: HeadMotion,
    /// The watchdog dropped a goal that was not renewed.
    watchdog_fired: bool,
    /// `close` was called: go limp, then disconnect.
    closing: bool,
    /// The thread has ended.
    ended: bool,
}

/// A running LoLA client.
pub struct LolaClient {
    shared: Arc<Shared>,
    thread: Option<std::thread::JoinHandle<()>>,
    socket: String,
}

/// The head as last measured and commanded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadStatus {
    /// Measured (yaw, pitch) (deg).
    pub measured_deg: [f64; 2],
    /// Commanded (yaw, pitch) (deg).
    pub commanded_deg: [f64; 2],
    /// Commanded stiffness.
    pub stiffness: f32,
    /// The watchdog let the head go since the last [`HeadControl::steer`].
    pub watchdog_fired: bool,
}

impl LolaClient {
    /// Connects to LoLA at `socket` and waits for its first sensor message, so that a LoLA
    /// that is not there, or serves another client, is one clear error now. The head stays
    /// limp until a [`HeadControl`] steers it; `watchdog` is how long a goal lasts unrenewed.
    pub fn connect(
        socket: &Path,
        drive: HeadDrive,
        watchdog: Duration,
    ) -> Result<Self, JointError> {
        let mut connection = LolaConnection::connect(socket)?;
        let first = connection.receive(SILENCE)?;
        let sample = sample_of(&first, monotonic_now());
        check_values(BACKEND, &crate::files::echo_path(socket), &sample)?;
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                latest: Some(sample),
                lost: None,
                goal: Goal::Limp,
                steered_at: Instant::now(),
                leds: Leds::OFF,
                motion: HeadMotion::default(),
                watchdog_fired: false,
                closing: false,
                ended: false,
            }),
            cycled: Condvar::new(),
        });
        tracing::info!(
            socket = %socket.display(),
            head_id = first.head_id(),
            body_id = first.body_id(),
            battery_percent = f64::from(first.battery[0]) * 100.0,
            "connected to LoLA at {}: head {}, body {}, battery {:.0} %",
            socket.display(),
            first.head_id(),
            first.body_id(),
            f64::from(first.battery[0]) * 100.0
        );
        let thread = {
            let shared = shared.clone();
            std::thread::Builder::new()
                .name("lola".into())
                .spawn(move || serve(connection, first, &shared, drive, watchdog))
                .map_err(|e| JointError::Lola(format!("cannot start LoLA's thread: {e}")))?
        };

        Ok(Self {
            shared,
            thread: Some(thread),
            socket: crate::files::echo_path(socket),
        })
    }

    /// The joint samples, as a joint source.
    pub fn joints(&self, max_age: Duration) -> LolaJoints {
        LolaJoints {
            shared: self.shared.clone(),
            socket: self.socket.clone(),
            max_age,
        }
    }

    /// The head's and the LEDs' controls.
    pub fn head(&self) -> HeadControl {
        HeadControl {
            shared: self.shared.clone(),
        }
    }

    /// Lets the head go (stiffness ramped to 0, then 0 for a few cycles) and disconnects.
    pub fn close(mut self) {
        self.shut_down();
    }

    fn shut_down(&mut self) {
        lock(&self.shared).closing = true;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl Drop for LolaClient {
    fn drop(&mut self) {
        self.shut_down();
    }
}

/// Steers the head and sets the LEDs; clonable, for the calibration.
#[derive(Clone)]
pub struct HeadControl {
    shared: Arc<Shared>,
}

impl HeadControl {
    /// Go to (yaw, pitch) in degrees and hold there; renews the goal for the watchdog. An
    /// error once LoLA is gone.
    pub fn steer(&self, head_deg: [f64; 2]) -> Result<(), JointError> {
        let mut state = lock(&self.shared);
        if let Some(lost) = &state.lost {
            return Err(JointError::Lola(lost.clone()));
        }
        if state.watchdog_fired {
            return Err(JointError::Lola(
                "the calibration stopped steering the head for longer than [standalone] watchdog_ms; the head was let go".into(),
            ));
        }
        state.goal = Goal::Hold(head_deg);
        state.steered_at = Instant::now();
        Ok(())
    }

    /// Allows steering again after the watchdog let the head go (a new calibration).
    pub fn rearm(&self) {
        lock(&self.shared).watchdog_fired = false;
    }

    /// Let the head go: stiffness ramps to 0.
    pub fn release(&self) {
        lock(&self.shared).goal = Goal::Limp;
    }

    /// What the LEDs show from the next cycle on.
    pub fn set_leds(&self, leds: Leds) {
        lock(&self.shared).leds = leds;
    }

    /// The head now; `None` once LoLA is gone.
    pub fn status(&self) -> Option<HeadStatus> {
        let state = lock(&self.shared);
        if state.lost.is_some() {
            return None;
        }
        let latest = state.latest.as_ref()?;
        Some(HeadStatus {
            measured_deg: [latest.head_yaw_deg(), latest.head_pitch_deg()],
            commanded_deg: state.motion.commanded_deg,
            stiffness: state.motion.stiffness,
            watchdog_fired: state.watchdog_fired,
        })
    }

    /// Why LoLA is gone, if it is.
    pub fn lost(&self) -> Option<String> {
        lock(&self.shared).lost.clone()
    }

    /// Waits up to `patience` for the commanded stiffness to reach 0 (or LoLA to be gone).
    pub fn wait_limp(&self, patience: Duration) -> bool {
        let until = Instant::now() + patience;
        let mut state = lock(&self.shared);
        loop {
            if state.motion.stiffness == 0.0 || state.ended {
                return true;
            }
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return false;
            }
            state = self
                .shared
                .cycled
                .wait_timeout(state, left)
                .map(|(s, _)| s)
                .unwrap_or_else(|e| e.into_inner().0);
        }
    }
}

/// LoLA's joint samples as a [`JointSource`].
pub struct LolaJoints {
    shared: Arc<Shared>,
    socket: String,
    max_age: Duration,
}

impl JointSource for LolaJoints {
    fn backend(&self) -> &'static str {
        BACKEND
    }

    fn read(&mut self) -> Result<JointSample, JointError> {
        let state = lock(&self.shared);
        if let Some(lost) = &state.lost {
            return Err(JointError::Lola(lost.clone()));
        }
        let Some(sample) = state.latest.clone() else {
            return Err(JointError::Lola(format!(
                "LoLA ({}) sent no sample yet",
                self.socket
            )));
        };
        let age = monotonic_now().saturating_sub(sample.timestamp);
        if age > self.max_age {
            return Err(JointError::Stale {
                backend: BACKEND,
                name: self.socket.clone(),
                age_ms: age.as_millis() as u64,
                limit_ms: self.max_age.as_millis() as u64,
                tried_ms: None,
            });
        }
        check_values(BACKEND, &self.socket, &sample)?;
        Ok(sample)
    }
}

fn lock(shared: &Shared) -> MutexGuard<'_, State> {
    shared.state.lock().unwrap_or_else(|e| e.into_inner())
}

/// The thread: one command for every sensor message until closed or LoLA is gone.
fn serve(
    mut connection: LolaConnection,
    first: SensorMessage,
    shared: &Shared,
    drive: HeadDrive,
    watchdog: Duration,
) {
    // A panic here must not look like a LoLA still there: it ends the connection as lost.
    struct Ended<'a>(&'a Shared);
    impl Drop for Ended<'_> {
        fn drop(&mut self) {
            let mut state = lock(self.0);
            if !state.ended && std::thread::panicking() {
                state.lost = Some("LoLA's client thread failed (a bug): restart nao-camcal".into());
            }
            state.ended = true;
            state.motion.stiffness = 0.0;
            drop(state);
            self.0.cycled.notify_all();
        }
    }
    let _ended = Ended(shared);
    let mut sensors = first;
    let mut limp_cycles = 0;
    let mut last = Instant::now();
    loop {
        let now = Instant::now();
        let dt = now.duration_since(last).as_secs_f64().clamp(0.0, 0.1);
        last = now;
        let (message, done) = {
            let mut state = lock(shared);
            state.latest = Some(sample_of(&sensors, monotonic_now()));
            if let Goal::Hold(_) = state.goal {
                if state.closing || state.steered_at.elapsed() > watchdog {
                    if !state.closing {
                        tracing::warn!(
                            "watchdog: the head's goal was not renewed for {} ms; the head is let go",
                            watchdog.as_millis()
                        );
                        state.watchdog_fired = true;
                    }
                    state.goal = Goal::Limp;
                }
            }
            let measured = [
                f64::from(sensors.position[0]).to_degrees(),
                f64::from(sensors.position[1]).to_degrees(),
            ];
            let goal = state.goal;
            state.motion.step(goal, measured, dt, &drive);
            let command = command_of(&state);
            if state.closing && state.motion.stiffness == 0.0 {
                limp_cycles += 1;
            }
            (
                command.message(&sensors.position),
                state.closing && limp_cycles > LIMP_CYCLES,
            )
        };
        shared.cycled.notify_all();
        if done {
            break;
        }
        let next = connection
            .send(&message, CYCLE)
            .and_then(|()| connection.receive(SILENCE));
        match next {
            Ok(s) => sensors = s,
            Err(e) => {
                // A LoLA that went silent may still read: its last word from us is "limp"
                // (best effort; to a closed socket this fails at once, and that is fine).
                let limp = HeadCommand {
                    head_stiffness: 0.0,
                    ..command_of(&lock(shared))
                };
                let _ = connection.send(&limp.message(&sensors.position), LAST_WORD);
                let mut state = lock(shared);
                if !state.closing {
                    tracing::warn!(error = %e, "{e}");
                }
                state.lost = Some(e.to_string());
                break;
            }
        }
    }
    let mut state = lock(shared);
    state.ended = true;
    state.motion.stiffness = 0.0;
    drop(state);
    shared.cycled.notify_all();
    tracing::debug!(socket = %connection.socket().display(), "LoLA connection closed");
}

/// The command of the head's state.
fn command_of(state: &State) -> HeadCommand {
    HeadCommand {
        head_rad: [
            state.motion.commanded_deg[0].to_radians() as f32,
            state.motion.commanded_deg[1].to_radians() as f32,
        ],
        head_stiffness: state.motion.stiffness,
        leds: state.leds,
    }
}

/// A joint sample of a sensor message received at `now`.
pub fn sample_of(sensors: &SensorMessage, now: Duration) -> JointSample {
    let id = |s: &str| (!s.trim().is_empty()).then(|| s.trim().to_string());
    JointSample {
        timestamp: now,
        positions_rad: sensors.position,
        imu_angles_rad: Some(sensors.angles),
        touch: sensors.touch,
        head_id: id(sensors.head_id()),
        body_id: id(sensors.body_id()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::lola::protocol::{take_message, ActuatorMessage};
    use std::io::{Read, Write};
    use std::os::unix::net::UnixListener;
    use std::sync::atomic::{AtomicBool, Ordering};

    const DRIVE: HeadDrive = HeadDrive {
        stiffness: 0.3,
        ramp_s: 0.1,
        speed_deg_s: 60.0,
    };

    fn sensors(head_deg: [f64; 2]) -> SensorMessage {
        SensorMessage {
            position: {
                let mut p = [0.0; 25];
                p[0] = head_deg[0].to_radians() as f32;
                p[1] = head_deg[1].to_radians() as f32;
                p
            },
            stiffness: [0.0; 25],
            temperature: [30.0; 25],
            current: [0.0; 25],
            status: [0.0; 25],
            battery: [1.0, 0.0, 0.0, 30.0],
            accelerometer: [0.0, 0.0, -9.81],
            gyroscope: [0.0; 3],
            angles: [0.0; 2],
            sonar: [1.0; 2],
            fsr: [0.0; 8],
            touch: [0.0; 14],
            robot_config: ["B".into(), "6".into(), "H".into(), "6".into()],
        }
    }

    /// A LoLA that sends a sensor message every 12 ms whose head is where it was last
    /// commanded (no lag), and keeps every command; stops after `cycles` or on `stop`.
    fn fake_lola(
        socket: &Path,
        cycles: usize,
        stop: Arc<AtomicBool>,
    ) -> std::thread::JoinHandle<Vec<ActuatorMessage>> {
        let listener = UnixListener::bind(socket).unwrap();
        std::thread::spawn(move || {
            let (mut stream, _) = listener.accept().unwrap();
            stream.set_nonblocking(true).unwrap();
            let (mut pending, mut commands) = (Vec::new(), Vec::<ActuatorMessage>::new());
            let mut head = [0.0, 0.0];
            for _ in 0..cycles {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                if stream.write_all(&sensors(head).to_bytes()).is_err() {
                    break;
                }
                std::thread::sleep(CYCLE);
                let mut chunk = [0u8; 8192];
                match stream.read(&mut chunk) {
                    Ok(0) => break,
                    Ok(n) => pending.extend_from_slice(&chunk[..n]),
                    Err(_) => {}
                }
                while let Some((m, used)) = take_message::<ActuatorMessage>(&pending).unwrap() {
                    pending.drain(..used);
                    head = [
                        f64::from(m.position[0]).to_degrees(),
                        f64::from(m.position[1]).to_degrees(),
                    ];
                    commands.push(m);
                }
            }
            commands
        })
    }

    #[test]
    fn the_head_is_steered_then_let_go_on_close_and_no_other_joint_is_ever_stiff() {
        let dir = tempfile::tempdir().unwrap();
        let socket = dir.path().join("robocup");
        let stop = Arc::new(AtomicBool::new(false));
        let lola = fake_lola(&socket, 2000, stop.clone());
        let client = LolaClient::connect(&socket, DRIVE, Duration::from_secs(1)).unwrap();
        let head = client.head();
        let until = Instant::now() + Duration::from_secs(3);
        loop {
            head.steer([20.0, 10.0]).unwrap();
            let s = head.status().unwrap();
            if (s.measured_deg[0] - 20.0).abs() < 0.1 && (s.measured_deg[1] - 10.0).abs() < 0.1 {
                break;
            }
            assert!(Instant::now() < until, "never got there: {s:?}");
            std::thread::sleep(Duration::from_millis(20));
        }
        client.close();
        stop.store(true, Ordering::Relaxed);
        let commands = lola.join().unwrap();
        assert!(commands.iter().all(|m| m.body_stiffness().is_none()));
        assert!(commands.iter().any(|m| m.head_stiffness() == 0.3));
        let last = commands.last().unwrap();
        assert_eq!(last.head_stiffness(), 0.0);
        // The last few words LoLA heard were all "limp".
        let tail = &commands[commands.len() - LIMP_CYCLES as usize..];
        assert!(tail.iter().all(|m| m.head_stiffness() == 0.0));
    }

    #[test]
    fn a_goal_not_renewed_is_dropped_by_the_watchdog() {
        let dir = tempfile::tempdir().unwrap();
        let socket = dir.path().join("robocup");
        let stop = Arc::new(AtomicBool::new(false));
        let lola = fake_lola(&socket, 2000, stop.clone());
        let client = LolaClient::connect(&socket, DRIVE, Duration::from_millis(200)).unwrap();
        let head = client.head();
        let steered = Instant::now();
        head.steer([10.0, 0.0]).unwrap();
        while head.status().unwrap().stiffness == 0.0 {
            assert!(
                steered.elapsed() < Duration::from_secs(1),
                "never stiffened"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        // Not renewed: after the watchdog time the head is let go without anyone asking.
        assert!(head.wait_limp(Duration::from_secs(2)));
        assert!(steered.elapsed() >= Duration::from_millis(200));
        assert!(head.status().unwrap().watchdog_fired);
        client.close();
        stop.store(true, Ordering::Relaxed);
        let commands = lola.join().unwrap();
        assert!(commands.iter().any(|m| m.head_stiffness() > 0.0));
        assert_eq!(commands.last().unwrap().head_stiffness(), 0.0);
    }

    #[test]
    fn a_lola_that_goes_away_is_a_clear_error_not_a_hang() {
        let dir = tempfile::tempdir().unwrap();
        let socket = dir.path().join("robocup");
        let missing = LolaClient::connect(&socket, DRIVE, Duration::from_secs(1))
            .err()
            .unwrap();
        assert!(missing.to_string().contains("does not exist"), "{missing}");
        let stop = Arc::new(AtomicBool::new(false));
        let lola = fake_lola(&socket, 20, stop);
        let client = LolaClient::connect(&socket, DRIVE, Duration::from_secs(1)).unwrap();
        let _ = lola.join();
        let head = client.head();
        let until = Instant::now() + Duration::from_secs(2);
        while head.lost().is_none() {
            assert!(Instant::now() < until, "the loss was not noticed");
            std::thread::sleep(Duration::from_millis(10));
        }
        let err = head.steer([0.0, 0.0]).unwrap_err().to_string();
        assert!(err.contains("closed the connection"), "{err}");
        let mut joints = client.joints(Duration::from_millis(100));
        assert!(matches!(joints.read(), Err(JointError::Lola(_))));
    }

    /// LoLA stops sending but still reads: the client declares it gone after its silence
    /// limit, and the last command it sent lets the head go.
    #[test]
    fn a_lola_gone_silent_hears_the_head_let_go_last() {
        let dir = tempfile::tempdir().unwrap();
        let socket = dir.path().join("robocup");
        let listener = UnixListener::bind(&socket).unwrap();
        let lola = std::thread::spawn(move || {
            let (mut stream, _) = listener.accept().unwrap();
            stream
                .set_read_timeout(Some(Duration::from_millis(50)))
                .unwrap();
            let (mut pending, mut commands) = (Vec::new(), Vec::<ActuatorMessage>::new());
            let started = Instant::now();
            let mut chunk = [0u8; 8192];
            while started.elapsed() < Duration::from_secs(3) {
                // Sensors for the first second only; reading goes on.
                if started.elapsed() < Duration::from_secs(1) {
                    let _ = stream.write_all(&sensors([0.0, 0.0]).to_bytes());
                    std::thread::sleep(CYCLE);
                }
                match stream.read(&mut chunk) {
                    Ok(0) => break,
                    Ok(n) => pending.extend_from_slice(&chunk[..n]),
                    Err(_) => {}
                }
                while let Some((m, used)) = take_message::<ActuatorMessage>(&pending).unwrap() {
                    pending.drain(..used);
                    commands.push(m);
                }
            }
            commands
        });
        let client = LolaClient::connect(&socket, DRIVE, Duration::from_secs(5)).unwrap();
        let head = client.head();
        let until = Instant::now() + Duration::from_secs(3);
        while head.lost().is_none() {
            head.steer([10.0, 5.0]).unwrap_or(());
            assert!(Instant::now() < until, "the silence was not noticed");
            std::thread::sleep(Duration::from_millis(10));
        }
        assert!(head
            .lost()
            .unwrap()
            .contains("sent no sensor message for 500 ms"));
        let commands = lola.join().unwrap();
        assert!(commands.iter().any(|m| m.head_stiffness() == 0.3));
        assert_eq!(commands.last().unwrap().head_stiffness(), 0.0);
        assert!(commands.iter().all(|m| m.body_stiffness().is_none()));
    }

    #[test]
    fn a_lola_serving_another_client_is_named_as_such() {
        let dir = tempfile::tempdir().unwrap();
        let socket = dir.path().join("robocup");
        // Accepts, then sends nothing: as a LoLA busy with the framework would look.
        let listener = UnixListener::bind(&socket).unwrap();
        let hold = std::thread::spawn(move || {
            let conn = listener.accept();
            std::thread::sleep(Duration::from_millis(800));
            drop(conn);
        });
        let err = LolaClient::connect(&socket, DRIVE, Duration::from_secs(1))
            .err()
            .unwrap();
        assert!(err.to_string().contains("is another client"), "{err}");
        hold.join().unwrap();
    }
}
