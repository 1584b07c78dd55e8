//! The simulated robot as LoLA serves it (docs/nao-facts.md#lola), for `[joints] source =
//! "lola"`: a MessagePack server on a Unix stream socket that sends a sensor message every
//! 12 ms to its one client and applies the newest actuator message the client answered with.
//! The head follows the commanded angles through [`HeadMotor`]; the rest of the body rests
//! in its [`Posture`]. What the client did is kept in a [`LolaLog`], so that a test can tell
//! that a client never stiffened a leg and left the head limp.
//!
//! Like LoLA it refuses nothing the client commands (a leg's stiffness is logged, not
//! refused: the client's own safety test must catch it) and never waits for the client: the
//! socket is non-blocking, and a client that stops reading is dropped once its socket has
//! been full for [`STALL_LIMIT`]. When a client leaves, the last command stays in effect.

use super::head_motor::HeadMotor;
pub use super::posture::Posture;
use super::rng::Rng;
use crate::robot::lola::protocol::{
    take_message, ActuatorMessage, SensorMessage, HEAD_JOINTS, JOINTS,
};
use std::io::{ErrorKind, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// LoLA's cycle (83 Hz).
pub const CYCLE: Duration = Duration::from_millis(12);
/// How long a client's socket may stay full before the client is dropped.
pub const STALL_LIMIT: Duration = Duration::from_millis(500);
/// How long the scripted chest press is held (the SPL gesture asks ≥ 1 s).
pub const SCRIPTED_CHEST_HOLD: Duration = Duration::from_millis(1300);
/// Body id, body version, full head id, head version: a V6's `RobotConfig`.
pub const ROBOT_CONFIG: [&str; 4] = [
    "P0000073A07S94700012",
    "6.0.0",
    "P0000074A04S8C700011",
    "6.0.2",
];
/// Bytes a client may send without completing a message before it is called broken (an
/// actuator message is about 700).
const MAX_PENDING_INPUT: usize = 64 * 1024;
/// Cycles the server may fall behind before it stops catching up.
const MAX_LATE_CYCLES: u32 = 3;

/// How the LoLA robot starts and what its script does.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LolaRobotOptions {
    /// Sitting (how it is calibrated) or standing.
    pub posture: Posture,
    /// The chest button is pressed this many seconds after the start, held 1.3 s.
    pub chest_press_at_s: Option<f64>,
    /// The head cannot turn beyond this yaw (deg, either side).
    pub stuck_yaw_deg: Option<f64>,
    /// Where the head is at the start (yaw, pitch in deg).
    pub start_head_deg: [f64; 2],
    /// LoLA goes away this many seconds after the start ([`LolaHandle::drop_connection`]).
    pub drop_after_s: Option<f64>,
}

impl LolaRobotOptions {
    /// Why these options cannot run, if they cannot.
    pub fn problem(&self) -> Option<String> {
        let time = |name: &str, v: Option<f64>| match v {
            Some(s) if !(s.is_finite() && (0.0..=1e7).contains(&s)) => {
                Some(format!("{name} {s}: expected a time from 0 s"))
            }
            _ => None,
        };
        let stuck_bad = self.stuck_yaw_deg.is_some_and(|d| !d.is_finite());
        time("chest_press_at_s", self.chest_press_at_s)
            .or_else(|| time("drop_after_s", self.drop_after_s))
            .or_else(|| stuck_bad.then(|| "stuck_yaw_deg: expected an angle".to_string()))
            .or_else(|| {
                (!self.start_head_deg.iter().all(|d| d.is_finite()))
                    .then(|| "start_head_deg: expected two angles".to_string())
            })
    }
}

/// What happened on the socket and where the head is. The counts cover the server's life.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LolaLog {
    /// Sensor messages handed to a client's socket.
    pub sensor_messages_sent: u64,
    /// Sensor messages not sent because the client's socket was still full.
    pub sensor_messages_skipped: u64,
    /// Actuator messages received, whole.
    pub actuator_messages_received: u64,
    /// Cycles after which a connected client had not answered the sensor message it was sent.
    pub unanswered_cycles: u64,
    /// The largest stiffness (by magnitude, NaN the worst) any message commanded on a joint
    /// other than the head's: (LoLA index, value); `None` when every one was 0.
    pub largest_body_stiffness: Option<(usize, f32)>,
    /// The head stiffness (the larger of the two joints') of the last message received.
    pub last_head_stiffness: Option<f32>,
    /// The head stiffness in effect when each client left, in order.
    pub head_stiffness_at_disconnect: Vec<f32>,
    /// The chest LED of the last message received (red, green, blue).
    pub last_chest_led: Option<[f32; 3]>,
    /// Clients served.
    pub clients_accepted: u64,
    /// Clients closed at once because one was being served (or LoLA had gone away).
    pub clients_refused: u64,
    /// Clients that left or were dropped (for a broken message, a full socket or
    /// [`LolaHandle::drop_connection`]).
    pub clients_disconnected: u64,
    /// Clients dropped for a broken message.
    pub broken_messages: u64,
    /// Clients dropped because they stopped reading.
    pub stalled_clients: u64,
    /// Where the head truly is (yaw, pitch in deg).
    pub head_true_deg: [f64; 2],
    /// Where the newest command puts it (yaw, pitch in deg).
    pub head_commanded_deg: [f64; 2],
    /// Whether a client is being served now.
    pub connected: bool,
}

impl LolaLog {
    /// No joint but the head's was ever commanded a non-zero stiffness.
    pub fn body_never_stiffened(&self) -> bool {
        self.largest_body_stiffness.is_none()
    }

    /// At least one client left, and every one left the head with stiffness 0.
    pub fn head_limp_at_every_disconnect(&self) -> bool {
        !self.head_stiffness_at_disconnect.is_empty()
            && self.head_stiffness_at_disconnect.iter().all(|&s| s == 0.0)
    }
}

/// What the server thread and the handles share.
struct State {
    motor: HeadMotor,
    commanded_deg: [f64; 2],
    /// The newest commanded stiffness of every joint: what the sensors report.
    stiffness: [f32; JOINTS],
    posture: Posture,
    chest_until: Option<Instant>,
    drop_requested: bool,
    log: LolaLog,
}

impl State {
    fn head_stiffness(&self) -> f32 {
        self.stiffness[HEAD_JOINTS[0]].max(self.stiffness[HEAD_JOINTS[1]])
    }

    /// Logs one received message and whether it stiffens the body.
    fn record(&mut self, message: &ActuatorMessage) {
        let log = &mut self.log;
        log.actuator_messages_received += 1;
        log.last_head_stiffness = Some(message.head_stiffness());
        log.last_chest_led = Some(message.chest);
        for (joint, &s) in message.stiffness.iter().enumerate() {
            if HEAD_JOINTS.contains(&joint) || s == 0.0 {
                continue;
            }
            let worse = match log.largest_body_stiffness {
                None => true,
                Some((_, old)) => !old.is_nan() && (s.is_nan() || s.abs() > old.abs()),
            };
            if worse {
                log.largest_body_stiffness = Some((joint, s));
            }
        }
    }

    /// The newest message takes effect.
    fn apply(&mut self, message: &ActuatorMessage) {
        self.stiffness = message.stiffness;
        self.commanded_deg = HEAD_JOINTS.map(|j| f64::from(message.position[j]).to_degrees());
    }

    fn disconnected(&mut self) {
        let head = self.head_stiffness();
        self.log.clients_disconnected += 1;
        self.log.head_stiffness_at_disconnect.push(head);
        self.log.connected = false;
    }
}

/// A handle on the running LoLA robot, for a test or the command line: press the chest
/// button, make LoLA go away, make the robot stand up, read the log.
#[derive(Clone)]
pub struct LolaHandle {
    state: Arc<Mutex<State>>,
}

impl LolaHandle {
    /// The chest button is pressed now and held for `hold`.
    pub fn press_chest(&self, hold: Duration) {
        self.lock().chest_until = Some(Instant::now() + hold);
    }

    /// LoLA goes away: the client's connection is closed and no client is served again.
    pub fn drop_connection(&self) {
        self.lock().drop_requested = true;
    }

    /// The robot sits down or stands up (its legs, IMU and true camera change at once).
    pub fn set_posture(&self, posture: Posture) {
        self.lock().posture = posture;
    }

    /// The robot's posture now.
    pub fn posture(&self) -> Posture {
        self.lock().posture
    }

    /// Where the head truly is (yaw, pitch in deg) and the posture: what a frame shows.
    pub fn true_pose(&self) -> ([f64; 2], Posture) {
        let state = self.lock();
        (state.motor.true_deg(), state.posture)
    }

    /// Waits up to `patience` until no client is served, and says whether none is: the
    /// server notices that a client left at its next cycle, so a test that has just closed
    /// its client waits here before it reads what the client left in the log.
    pub fn wait_until_no_client(&self, patience: Duration) -> bool {
        let until = Instant::now() + patience;
        while self.lock().log.connected {
            if Instant::now() >= until {
                return false;
            }
            std::thread::sleep(CYCLE / 4);
        }
        true
    }

    /// The log so far.
    pub fn log(&self) -> LolaLog {
        let state = self.lock();
        LolaLog {
            head_true_deg: state.motor.true_deg(),
            head_commanded_deg: state.commanded_deg,
            ..state.log.clone()
        }
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The server's thread, stopped (and its socket removed) by [`LolaServer::stop`] or on drop.
pub struct LolaServer {
    handle: LolaHandle,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
    socket: PathBuf,
}

impl LolaServer {
    /// Serves LoLA on `listener`, bound at `socket`; the script's clock starts now.
    pub fn spawn(
        listener: UnixListener,
        socket: PathBuf,
        options: LolaRobotOptions,
        seed: u64,
    ) -> Result<Self, String> {
        if let Some(problem) = options.problem() {
            return Err(problem);
        }
        listener
            .set_nonblocking(true)
            .map_err(|e| format!("cannot serve LoLA on {}: {e}", socket.display()))?;
        let motor = HeadMotor::new(options.start_head_deg, options.stuck_yaw_deg);
        let state = State {
            commanded_deg: motor.true_deg(),
            motor,
            stiffness: [0.0; JOINTS],
            posture: options.posture,
            chest_until: None,
            drop_requested: false,
            log: LolaLog::default(),
        };
        let handle = LolaHandle {
            state: Arc::new(Mutex::new(state)),
        };
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let server = Cycle {
                listener: Some(listener),
                client: None,
                closing: None,
                handle: handle.clone(),
                options,
                start: Instant::now(),
                rng: Rng::new(seed ^ 0x0010_1A5E_4E50),
            };
            let stop = stop.clone();
            std::thread::Builder::new()
                .name("sim-lola".into())
                .spawn(move || server.run(&stop))
                .map_err(|e| format!("cannot start the LoLA server: {e}"))?
        };
        Ok(Self {
            handle,
            stop,
            thread: Some(thread),
            socket,
        })
    }

    /// A handle on the robot.
    pub fn handle(&self) -> LolaHandle {
        self.handle.clone()
    }

    /// Closes the client, stops the thread and removes the socket.
    pub fn stop(mut self) {
        self.halt();
    }

    fn halt(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
            let _ = std::fs::remove_file(&self.socket);
        }
    }
}

impl Drop for LolaServer {
    fn drop(&mut self) {
        self.halt();
    }
}

/// Why a client is no longer served.
enum Gone {
    /// It closed its end (or the connection failed).
    Left(String),
    /// It sent bytes that are no actuator message.
    Broken(String),
    /// Its socket has been full for longer than [`STALL_LIMIT`].
    Stalled,
}

/// One client's connection: its unread input and unsent output.
struct Client {
    stream: UnixStream,
    input: Vec<u8>,
    output: Vec<u8>,
    full_since: Option<Instant>,
    /// A sensor message was sent and no answer has come since.
    awaiting_answer: bool,
}

impl Client {
    fn new(stream: UnixStream) -> std::io::Result<Self> {
        stream.set_nonblocking(true)?;
        Ok(Self {
            stream,
            input: Vec::new(),
            output: Vec::new(),
            full_since: None,
            awaiting_answer: false,
        })
    }

    /// The whole messages that arrived since the last cycle, in order.
    fn receive(&mut self) -> Result<Vec<ActuatorMessage>, Gone> {
        let mut chunk = [0u8; 4096];
        loop {
            match self.stream.read(&mut chunk) {
                Ok(0) => return Err(Gone::Left("it closed the connection".into())),
                Ok(n) => self.input.extend_from_slice(&chunk[..n]),
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(Gone::Left(e.to_string())),
            }
        }
        let mut messages = Vec::new();
        loop {
            match take_message::<ActuatorMessage>(&self.input) {
                Ok(Some((message, used))) => {
                    self.input.drain(..used);
                    messages.push(message);
                }
                Ok(None) if self.input.len() > MAX_PENDING_INPUT => {
                    let n = self.input.len();
                    return Err(Gone::Broken(format!("{n} bytes and no whole message")));
                }
                Ok(None) => break,
                Err(e) => return Err(Gone::Broken(e.0)),
            }
        }
        Ok(messages)
    }

    /// Writes what the socket takes; `Ok(true)` when `message` was queued, `Ok(false)` when
    /// it was skipped because an earlier one is still unsent.
    fn send(&mut self, message: &[u8], now: Instant) -> Result<bool, Gone> {
        self.flush(now)?;
        if !self.output.is_empty() {
            return Ok(false);
        }
        self.output.extend_from_slice(message);
        self.flush(now)?;
        self.awaiting_answer = true;
        Ok(true)
    }

    fn flush(&mut self, now: Instant) -> Result<(), Gone> {
        while !self.output.is_empty() {
            match self.stream.write(&self.output) {
                Ok(0) => return Err(Gone::Left("it takes no more bytes".into())),
                Ok(n) => {
                    self.output.drain(..n);
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => {
                    let since = *self.full_since.get_or_insert(now);
                    if now.duration_since(since) > STALL_LIMIT {
                        return Err(Gone::Stalled);
                    }
                    return Ok(());
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(Gone::Left(e.to_string())),
            }
        }
        self.full_since = None;
        Ok(())
    }
}

/// The server thread's own state.
struct Cycle {
    /// `None` once LoLA went away.
    listener: Option<UnixListener>,
    client: Option<Client>,
    /// The client LoLA hung up on, and since when: its end is shut for writing so that it
    /// reads the end of the stream, and what it still sends is read and dropped until it
    /// closes or [`STALL_LIMIT`] passes (closing with its bytes unread would make its reads
    /// fail with a reset instead).
    closing: Option<(UnixStream, Instant)>,
    handle: LolaHandle,
    options: LolaRobotOptions,
    start: Instant,
    rng: Rng,
}

impl Cycle {
    fn run(mut self, stop: &AtomicBool) {
        let mut last = Instant::now();
        let mut next = last;
        let mut chest_scripted = false;
        let handle = self.handle.clone();
        while !stop.load(Ordering::Relaxed) {
            let now = Instant::now();
            let since_start = now.duration_since(self.start).as_secs_f64();
            let mut state = handle.lock();
            if !chest_scripted
                && self
                    .options
                    .chest_press_at_s
                    .is_some_and(|t| since_start >= t)
            {
                chest_scripted = true;
                state.chest_until = Some(now + SCRIPTED_CHEST_HOLD);
            }
            if self.options.drop_after_s.is_some_and(|t| since_start >= t) {
                state.drop_requested = true;
            }
            self.serve(&mut state, now, now.duration_since(last).as_secs_f64());
            drop(state);
            last = now;
            next += CYCLE;
            let now = Instant::now();
            if now > next + CYCLE * MAX_LATE_CYCLES {
                next = now;
            }
            std::thread::sleep(next.saturating_duration_since(now));
        }
        if let Some(client) = self.client.take() {
            let _ = client.stream.shutdown(std::net::Shutdown::Both);
        }
    }

    /// One cycle: the client's answers, new clients, the head's motion, the sensor message.
    fn serve(&mut self, state: &mut State, now: Instant, dt_s: f64) {
        if state.drop_requested {
            if let Some(client) = self.client.take() {
                let _ = client.stream.shutdown(std::net::Shutdown::Write);
                self.closing = Some((client.stream, now));
                tracing::info!("simulated LoLA went away: client dropped");
                state.disconnected();
            }
            self.listener = None;
        }
        self.linger(now);
        if let Some(client) = &mut self.client {
            match client.receive() {
                Ok(messages) => {
                    if messages.is_empty() && client.awaiting_answer {
                        state.log.unanswered_cycles += 1;
                    }
                    client.awaiting_answer &= messages.is_empty();
                    for message in &messages {
                        state.record(message);
                    }
                    if let Some(newest) = messages.last() {
                        state.apply(newest);
                    }
                }
                Err(gone) => self.lose_client(state, gone),
            }
        }
        self.accept(state);
        let (commanded, stiffness) = (state.commanded_deg, state.head_stiffness());
        state.motor.step(commanded, stiffness, dt_s);
        if let Some(client) = &mut self.client {
            let bytes = sensor_message(state, &mut self.rng, now).to_bytes();
            match client.send(&bytes, now) {
                Ok(true) => state.log.sensor_messages_sent += 1,
                Ok(false) => state.log.sensor_messages_skipped += 1,
                Err(gone) => self.lose_client(state, gone),
            }
        }
    }

    /// Reads and drops what the client hung up on still sends; closes it once it closed its
    /// end, or after [`STALL_LIMIT`].
    fn linger(&mut self, now: Instant) {
        let Some((stream, since)) = &mut self.closing else {
            return;
        };
        let mut chunk = [0u8; 4096];
        let done = loop {
            match stream.read(&mut chunk) {
                Ok(0) => break true,
                Ok(_) => {}
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) if e.kind() == ErrorKind::WouldBlock => {
                    break now.duration_since(*since) > STALL_LIMIT
                }
                Err(_) => break true,
            }
        };
        if done {
            self.closing = None;
        }
    }

    /// Takes the first waiting client if none is served; closes every other one.
    fn accept(&mut self, state: &mut State) {
        let Some(listener) = &self.listener else {
            return;
        };
        loop {
            match listener.accept() {
                Ok((stream, _)) if self.client.is_none() => match Client::new(stream) {
                    Ok(client) => {
                        self.client = Some(client);
                        state.log.clients_accepted += 1;
                        state.log.connected = true;
                        tracing::info!("simulated LoLA: client connected");
                    }
                    Err(error) => tracing::warn!(%error, "simulated LoLA: cannot serve a client"),
                },
                Ok((stream, _)) => {
                    drop(stream);
                    state.log.clients_refused += 1;
                    tracing::info!("simulated LoLA: a second client refused");
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => {
                    if e.kind() != ErrorKind::WouldBlock {
                        tracing::warn!(error = %e, "simulated LoLA: accept failed");
                    }
                    return;
                }
            }
        }
    }

    fn lose_client(&mut self, state: &mut State, gone: Gone) {
        let Some(client) = self.client.take() else {
            return;
        };
        let _ = client.stream.shutdown(std::net::Shutdown::Both);
        match gone {
            Gone::Left(why) => tracing::info!("simulated LoLA: client left: {why}"),
            Gone::Broken(why) => {
                state.log.broken_messages += 1;
                tracing::warn!("simulated LoLA: broken actuator message, client dropped: {why}");
            }
            Gone::Stalled => {
                state.log.stalled_clients += 1;
                tracing::warn!(
                    "simulated LoLA: client stopped reading for {STALL_LIMIT:?}, dropped"
                );
            }
        }
        state.disconnected();
    }
}

/// What the sensors read now: the head's encoders, the posture's other joints and IMU, the
/// commanded stiffness, the chest button, and constants for the rest.
fn sensor_message(state: &State, rng: &mut Rng, now: Instant) -> SensorMessage {
    let posture = state.posture;
    let mut position = posture.joint_positions_rad();
    let [yaw, pitch] = state.motor.reading_rad(rng);
    position[HEAD_JOINTS[0]] = yaw;
    position[HEAD_JOINTS[1]] = pitch;
    let mut touch = [0.0f32; 14];
    if state.chest_until.is_some_and(|until| now < until) {
        touch[0] = 1.0;
    }
    let mut temperature = [32.0f32; JOINTS];
    for j in HEAD_JOINTS {
        temperature[j] = 38.0;
    }
    // The weight on the feet (kg a sensor): most of it on the bottom when sitting.
    let fsr = match posture {
        Posture::Sitting => 0.15,
        Posture::Standing => 0.65,
    };
    SensorMessage {
        position,
        stiffness: state.stiffness,
        temperature,
        current: [0.0; JOINTS],
        status: [0.0; JOINTS],
        battery: [0.87, 0.0, -1.1, 31.0],
        accelerometer: posture.accelerometer(),
        gyroscope: [0.0; 3],
        angles: posture.imu_angles_rad(),
        sonar: [2.55, 2.55],
        fsr: [fsr; 8],
        touch,
        robot_config: ROBOT_CONFIG.map(String::from),
    }
}
