//! The simulated robot: a NAO on its placement plate with a hidden camera offset, a hidden
//! placement error and a hidden IMU tilt error. Standing, it plays a scripted head motion and
//! the SPL calibration gesture and publishes joints into the `nao-camcal` shared memory at
//! 83 Hz; or, sitting or standing, it serves LoLA and its head goes where the client commands
//! ([`SimRobot::start_lola`], `lola.rs`). Either way it serves frames rendered from the true
//! camera at the head's true pose through the frame socket, or writes them to a V4L2 output
//! node looped to a capture node ([`FrameSink`]). The daemon reads it through its real
//! backends, exactly as it reads a robot.

use super::dressing::{draw_boards, draw_render_options, EffectLevel};
use super::lola::{LolaHandle, LolaRobotOptions, LolaServer};
use super::options::RenderOptions;
use super::posture::Posture;
use super::props::Props;
use super::render::render_frame;
use super::rng::Rng;
use super::v4l2_output::{yuyv_from_luma, V4l2Output, YuyvFrame};
use crate::field::{FieldDimensions, FieldModel};
use crate::geometry::{Camera, CameraView, EulerZyx, Intrinsics, Isometry, Offset, World};
use crate::kinematics::{BodyState, CameraName, Placement, TorsoSplit};
use crate::lock::{lock_path_beside, InstanceLock};
use crate::robot::camera::{monotonic_now, CameraConfig, FlipMode, Frame, FrameServer};
use crate::robot::joints::{CamcalShmWriter, JointBackendKind, JointSample, JointsConfig};
use serde::{Deserialize, Serialize};
use std::os::unix::net::UnixListener;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// LoLA's cycle: the shared memory is written at this period (83 Hz).
pub const JOINT_PERIOD: Duration = super::lola::CYCLE;

/// What the simulated robot hides: the truth a calibration should find.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimTruth {
    /// The camera offset (docs/conventions.md#offsets).
    pub offset: Offset,
    /// Where the robot truly stands relative to its plate (dx, dy in the world, mm).
    pub placement_error_mm: [f64; 2],
    /// The torso's true roll and pitch against what the IMU reports (deg):
    /// true torso = reported torso · Ry(pitch)·Rx(roll).
    pub body_error_deg: [f64; 2],
}

impl SimTruth {
    /// A truth drawn from a seed: offset angles within ±3°, placement within ±20 mm, torso
    /// tilt within ±0.8°, as a robot on a plate after a fall.
    pub fn draw(seed: u64) -> Self {
        let mut rng = Rng::new(seed ^ 0x005E_ED0F_5151);
        let mut u = |a: f64| rng.uniform(-a, a);
        Self {
            offset: Offset {
                yaw_deg: u(3.0),
                pitch_deg: u(3.0),
                roll_deg: u(3.0),
                translation_mm: [0.0; 3],
            },
            placement_error_mm: [u(20.0), u(20.0)],
            body_error_deg: [u(0.8), u(0.8)],
        }
    }
}

/// The head and buttons at one moment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadState {
    /// HeadYaw (deg).
    pub yaw_deg: f64,
    /// HeadPitch (deg).
    pub pitch_deg: f64,
    /// Front head button pressed.
    pub head_front: bool,
    /// Chest button pressed.
    pub chest: bool,
}

/// A scripted head motion: the gesture (unless left out), then a still hold at each head
/// pose in turn with a smooth move between them, then still at the last pose. The script
/// starts again every `period_s` when that is set.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadScript {
    /// Head poses (yaw, pitch) in deg.
    pub poses: Vec<[f64; 2]>,
    /// How long each pose is held (s).
    pub hold_s: f64,
    /// Head speed between poses (deg/s).
    pub speed_deg_s: f64,
    /// Whether the gesture is played at the start.
    pub gesture: bool,
    /// Repeat period (s); `None` plays it once.
    pub period_s: Option<f64>,
}

/// When the gesture's parts happen (s from the script's start): front head button, then the
/// chest button held 1.3 s (the rule asks ≥ 1 s).
const HEAD_PRESS_S: (f64, f64) = (0.4, 0.6);
const CHEST_PRESS_S: (f64, f64) = (0.9, 2.2);

impl Default for HeadScript {
    /// Five head yaws over ±40°, at two pitches 14° apart that show the penalty area from the
    /// plate: a heading error of the robot and a yaw of the camera look alike from one pitch.
    fn default() -> Self {
        Self {
            poses: [
                [-40.0, 15.0],
                [-20.0, 29.0],
                [0.0, 15.0],
                [20.0, 29.0],
                [40.0, 15.0],
            ]
            .to_vec(),
            hold_s: 1.0,
            speed_deg_s: 60.0,
            gesture: true,
            period_s: None,
        }
    }
}

impl HeadScript {
    /// The head still at one pose (yaw, pitch in deg), without the gesture.
    pub fn still_at(yaw_deg: f64, pitch_deg: f64) -> Self {
        Self {
            poses: vec![[yaw_deg, pitch_deg]],
            gesture: false,
            ..Self::default()
        }
    }

    /// When the head starts moving through the poses (s).
    fn motion_start_s(&self) -> f64 {
        if self.gesture {
            CHEST_PRESS_S.1 + 0.3
        } else {
            0.0
        }
    }

    /// The state `t` seconds after the script started.
    pub fn state_at(&self, t: f64) -> HeadState {
        let t = match self.period_s {
            Some(p) if p > 0.0 => t.rem_euclid(p),
            _ => t,
        };
        let within = |(a, b): (f64, f64)| self.gesture && t >= a && t < b;
        let [yaw_deg, pitch_deg] = self.pose_at(t - self.motion_start_s());
        HeadState {
            yaw_deg,
            pitch_deg,
            head_front: within(HEAD_PRESS_S),
            chest: within(CHEST_PRESS_S),
        }
    }

    /// The head pose `t` seconds into the motion: holds, and smoothstep moves between.
    fn pose_at(&self, mut t: f64) -> [f64; 2] {
        let Some(first) = self.poses.first() else {
            return [0.0, 0.0];
        };
        let mut at = *first;
        if t < 0.0 {
            return at;
        }
        for next in self.poses.iter().skip(1) {
            if t < self.hold_s {
                return at;
            }
            t -= self.hold_s;
            let distance = (next[0] - at[0]).hypot(next[1] - at[1]);
            let duration = distance / self.speed_deg_s.max(1e-3);
            if t < duration {
                let s = t / duration;
                let s = s * s * (3.0 - 2.0 * s);
                return [at[0] + s * (next[0] - at[0]), at[1] + s * (next[1] - at[1])];
            }
            t -= duration;
            at = *next;
        }
        at
    }
}

/// What the simulated robot takes from a daemon's configuration, so that it serves what that
/// daemon reads. The daemon's config converts into it (`From<&DaemonConfig>`), so every
/// function here that takes settings also takes a `&DaemonConfig`.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSettings {
    /// `[field] preset`.
    pub field_preset: String,
    /// The intrinsics of the configured frames.
    pub intrinsics: Intrinsics,
    /// `[placement]`: where the robot is put down.
    pub placement: Placement,
    /// `[camera]`: frame size and rate, flip, the frame socket.
    pub camera: CameraConfig,
    /// `[joints]`: the memory is `shm_name`, else the `nao-camcal` layout's own.
    pub joints: JointsConfig,
}

/// The world the simulated robot stands in and how its camera sees it.
#[derive(Debug, Clone)]
pub struct SimWorld {
    /// The field.
    pub model: FieldModel,
    /// The camera's intrinsics (as the daemon's config has them).
    pub intrinsics: Intrinsics,
    /// The nominal placement (the daemon's config).
    pub placement: Placement,
    /// The hidden truth.
    pub truth: SimTruth,
    /// A hand over the lens: every frame nearly black (for the daemon's bad-frame paths).
    pub lens_covered: bool,
    props: Props,
    options: RenderOptions,
}

impl SimWorld {
    /// The world of a daemon configuration with a truth.
    pub fn new(
        settings: impl Into<SimSettings>,
        truth: SimTruth,
        seed: u64,
    ) -> Result<Self, String> {
        let settings = settings.into();
        let dimensions =
            FieldDimensions::preset(&settings.field_preset).map_err(|e| e.to_string())?;
        let model = FieldModel::new(dimensions);
        let intrinsics = settings.intrinsics;
        let mut rng = Rng::new(seed);
        let props = Props {
            goals: true,
            room: true,
            boards: draw_boards(&model, EffectLevel::Mild, &mut rng),
            ..Props::default()
        };
        let options = draw_render_options(EffectLevel::Mild, false, intrinsics.width, &mut rng);
        Ok(Self {
            model,
            intrinsics,
            placement: settings.placement,
            truth,
            lens_covered: false,
            props,
            options,
        })
    }

    /// The body state the robot's sensors report at a head pose: the posture's hip height
    /// and IMU tilt (standing ready: the default height, IMU level).
    pub fn reported_body(head: &HeadState, posture: Posture) -> BodyState {
        posture.body(head.yaw_deg, head.pitch_deg)
    }

    /// The true camera pose at a head pose in a posture.
    pub fn true_camera(&self, head: &HeadState, posture: Posture) -> Isometry<World, Camera> {
        let body = Self::reported_body(head, posture);
        let split = TorsoSplit::of(&self.placement, &body, CameraName::Top);
        let [roll, pitch] = self.truth.body_error_deg;
        let tilt = Isometry::rotation(EulerZyx::from_degrees(0.0, pitch, roll).rotation());
        let [dx, dy] = self.truth.placement_error_mm;
        let shift: Isometry<World, World> = Isometry::translation(dx, dy, 0.0);
        shift * self.truth.offset.apply(&split.world_from_camera(&tilt))
    }

    /// The frame the true camera sees at a head pose in a posture; `seed` varies the noise.
    pub fn render(&self, head: &HeadState, posture: Posture, seed: u64) -> image::GrayImage {
        if self.lens_covered {
            let mut rng = Rng::new(seed);
            let (w, h) = (self.intrinsics.width, self.intrinsics.height);
            return image::GrayImage::from_fn(w, h, |_, _| {
                image::Luma([(4.0 + 2.0 * rng.normal()).clamp(0.0, 255.0) as u8])
            });
        }
        let view = CameraView::new(self.intrinsics, self.true_camera(head, posture));
        render_frame(&self.model, &view, &self.props, &self.options, seed)
    }
}

/// The leg joints of a NAO standing ready (as the default standing height assumes), as
/// (LoLA index, rad) for slots 7-17, so that the daemon's kinematics read the same hip height.
pub fn standing_leg_positions_rad() -> [(usize, f32); 11] {
    let all = Posture::Standing.joint_positions_rad();
    std::array::from_fn(|k| (7 + k, all[7 + k]))
}

/// Where the simulated robot's frames go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FrameSink {
    /// Served on request over the frame socket (`[camera] sim_socket`), for `source = "sim"`.
    Socket,
    /// Written continuously to a V4L2 video output node (vivid's, looped to its capture
    /// node), for a daemon that reads the capture node with `source = "v4l2"`.
    V4l2Output(PathBuf),
}

/// Where the head truly is and how the body rests when a frame is taken: the script's pose,
/// or the LoLA head's.
type PoseNow = Arc<dyn Fn() -> (HeadState, Posture) + Send + Sync>;

/// A frame sink made ready before any thread starts, so that a wrong node or a socket in use
/// fails first: the frame socket bound, or the output node open.
enum FrameOut {
    Socket(UnixListener, PathBuf),
    Output(Box<V4l2Output>, PathBuf),
}

/// How the frames leave the robot: the socket's server, or the render and output threads.
enum Frames {
    Server(FrameServer, PathBuf),
    Output(Vec<std::thread::JoinHandle<()>>),
}

/// How the joints leave the robot: the shared-memory publisher thread, or LoLA's server.
enum Joints {
    Shm(std::thread::JoinHandle<()>),
    Lola(LolaServer),
}

/// A running simulated robot: the joint publisher (or LoLA server) and the frame server (or
/// writer).
pub struct SimRobot {
    stop: Arc<AtomicBool>,
    joints: Option<Joints>,
    frames: Option<Frames>,
    /// The hidden truth.
    pub truth: SimTruth,
    /// The locks on the joint memory (or LoLA's socket) and the frame socket, released after
    /// the cleanup.
    _locks: Vec<InstanceLock>,
}

impl SimRobot {
    /// Starts publishing joints into the configured `nao-camcal` memory and serving frames
    /// on the configured socket; the script's clock starts now.
    pub fn start(
        settings: impl Into<SimSettings>,
        world: SimWorld,
        script: HeadScript,
        seed: u64,
    ) -> Result<Self, String> {
        Self::start_to(settings, world, script, seed, &FrameSink::Socket)
    }

    /// [`SimRobot::start`] with the frames going to `sink`.
    pub fn start_to(
        settings: impl Into<SimSettings>,
        world: SimWorld,
        script: HeadScript,
        seed: u64,
        sink: &FrameSink,
    ) -> Result<Self, String> {
        let config = settings.into();
        let shm_name = config.joints.shm_name.clone().unwrap_or_else(|| {
            crate::robot::joints::backend_names(JointBackendKind::NaoCamcal)
                .1
                .to_string()
        });
        // A second simulator on one config must not take over the first one's memory and
        // socket (and delete them when it ends): each is locked before anything is made.
        let mut locks: Vec<InstanceLock> = lock_shm(&shm_name)?.into_iter().collect();
        let out = prepare_frames(&config.camera, sink, &mut locks)?;
        let mut writer = CamcalShmWriter::create(&shm_name).map_err(|e| e.to_string())?;
        let start = monotonic_now();
        let stop = Arc::new(AtomicBool::new(false));
        let publisher = {
            let (stop, script) = (stop.clone(), script.clone());
            std::thread::Builder::new()
                .name("sim-joints".into())
                .spawn(move || {
                    let mut next = std::time::Instant::now();
                    while !stop.load(Ordering::Relaxed) {
                        let now = monotonic_now();
                        let head = script.state_at((now - start).as_secs_f64());
                        writer.publish(&joint_sample(&head, now));
                        next += JOINT_PERIOD;
                        let wait = next.saturating_duration_since(std::time::Instant::now());
                        std::thread::sleep(wait);
                    }
                })
                .map_err(|e| format!("cannot start the joint publisher: {e}"))?
        };
        let pose: PoseNow = Arc::new(move || {
            let head = script.state_at((monotonic_now() - start).as_secs_f64());
            (head, Posture::Standing)
        });
        let running = Running {
            stop,
            joints: Joints::Shm(publisher),
            locks,
        };
        running.with_frames(&config, world, out, pose, seed, &shm_name)
    }

    /// A robot that serves LoLA on `[joints] lola_socket` (its head goes where the client
    /// commands, [`LolaServer`]) and frames at its head's true pose to `sink`; the options'
    /// clock starts now. Its handle is [`SimRobot::lola`].
    pub fn start_lola(
        settings: impl Into<SimSettings>,
        world: SimWorld,
        options: LolaRobotOptions,
        seed: u64,
        sink: &FrameSink,
    ) -> Result<Self, String> {
        let config = settings.into();
        if let Some(problem) = options.problem() {
            return Err(problem);
        }
        let socket = config.joints.lola_socket.clone();
        let what = format!("the LoLA socket {}", crate::files::echo_path(&socket));
        let fix = "stop that nao-camcal sim first or give this one another [joints] lola_socket";
        let mut locks = vec![lock_socket(&socket, &what, fix)?];
        let out = prepare_frames(&config.camera, sink, &mut locks)?;
        let server = LolaServer::spawn(bind_socket(&socket)?, socket.clone(), options, seed)?;
        let handle = server.handle();
        let pose: PoseNow = Arc::new(move || {
            let ([yaw_deg, pitch_deg], posture) = handle.true_pose();
            let head = HeadState {
                yaw_deg,
                pitch_deg,
                head_front: false,
                chest: false,
            };
            (head, posture)
        });
        let running = Running {
            stop: Arc::new(AtomicBool::new(false)),
            joints: Joints::Lola(server),
            locks,
        };
        let joints = format!("LoLA on {}", socket.display());
        running.with_frames(&config, world, out, pose, seed, &joints)
    }

    /// The LoLA robot's handle: `None` for the shared-memory one.
    pub fn lola(&self) -> Option<LolaHandle> {
        match &self.joints {
            Some(Joints::Lola(server)) => Some(server.handle()),
            _ => None,
        }
    }

    /// Stops the threads and removes the sockets (the memory goes with the writer).
    pub fn stop(mut self) {
        self.shutdown();
    }

    /// Whether frames still flow: false once the output node failed (its driver unloaded).
    pub fn frames_flowing(&self) -> bool {
        match &self.frames {
            Some(Frames::Output(threads)) => threads.iter().all(|t| !t.is_finished()),
            Some(Frames::Server(..)) => true,
            None => false,
        }
    }

    fn shutdown(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        match self.joints.take() {
            Some(Joints::Shm(publisher)) => {
                let _ = publisher.join();
            }
            Some(Joints::Lola(server)) => server.stop(),
            None => {}
        }
        match self.frames.take() {
            Some(Frames::Server(server, socket)) => {
                let _ = server.stop();
                let _ = std::fs::remove_file(socket);
            }
            Some(Frames::Output(threads)) => {
                for t in threads {
                    let _ = t.join();
                }
            }
            None => {}
        }
    }
}

impl Drop for SimRobot {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// A robot whose joints run, before its frames do.
struct Running {
    stop: Arc<AtomicBool>,
    joints: Joints,
    locks: Vec<InstanceLock>,
}

impl Running {
    /// Starts the frames (stopping the joints if they cannot start) and logs where both go.
    fn with_frames(
        self,
        config: &SimSettings,
        world: SimWorld,
        out: FrameOut,
        pose: PoseNow,
        seed: u64,
        joints: &str,
    ) -> Result<SimRobot, String> {
        let truth = world.truth;
        let upside_down = config.camera.flip != FlipMode::None;
        let mut robot = SimRobot {
            stop: self.stop,
            joints: Some(self.joints),
            frames: None,
            truth,
            _locks: self.locks,
        };
        let to = match &out {
            FrameOut::Socket(_, socket) => socket.display().to_string(),
            FrameOut::Output(_, device) => device.display().to_string(),
        };
        let frames = match out {
            FrameOut::Socket(listener, socket) => {
                let mut sequence = 0u32;
                FrameServer::spawn(listener, move || {
                    let now = monotonic_now();
                    let (head, posture) = pose();
                    sequence = sequence.wrapping_add(1);
                    Frame {
                        luma: world.render(&head, posture, seed.wrapping_add(u64::from(sequence))),
                        timestamp: now,
                        sequence,
                    }
                })
                .map(|server| Frames::Server(server, socket))
                .map_err(|e| format!("cannot start the frame server: {e}"))
            }
            FrameOut::Output(output, _) => {
                let fps = config.camera.fps;
                spawn_output(*output, world, pose, seed, upside_down, fps, &robot.stop)
                    .map(Frames::Output)
            }
        };
        // On an error, dropping the robot stops the joints and removes what they made.
        robot.frames = Some(frames?);
        tracing::info!(joints = %joints, frames = %to, "simulated robot running");
        Ok(robot)
    }
}

/// Output buffers: enough that the driver's queue never runs dry between two wake-ups of
/// the output thread, few enough that a new frame is shown soon (3 frame periods).
const OUTPUT_BUFFERS: u32 = 4;

/// Locks the joint memory (`/dev/shm/<name>.lock`, where the memory itself lives). A name
/// the memory cannot have is left to the writer, which refuses it with its own message.
fn lock_shm(shm_name: &str) -> Result<Option<InstanceLock>, String> {
    let plain = shm_name.strip_prefix('/').filter(|n| {
        !n.is_empty() && n.len() < crate::robot::joints::MAX_SHM_NAME && !n.contains(['/', '\0'])
    });
    let Some(name) = plain else {
        return Ok(None);
    };
    let path = Path::new("/dev/shm").join(format!("{name}.lock"));
    let what = format!("the joint memory {}", crate::files::echo(shm_name));
    let fix = "stop that nao-camcal sim first or give this one another [joints] shm_name";
    InstanceLock::acquire(&path, &what, fix)
        .map(Some)
        .map_err(|e| e.to_string())
}

/// Locks a socket the robot serves (`<socket>.lock`), creating its folder.
fn lock_socket(socket: &Path, what: &str, fix: &str) -> Result<InstanceLock, String> {
    if let Some(dir) = socket.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    InstanceLock::acquire(&lock_path_beside(socket), what, fix).map_err(|e| e.to_string())
}

/// The frame sink made ready: the frame socket locked (into `locks`) and bound, or the
/// output node opened.
fn prepare_frames(
    camera: &CameraConfig,
    sink: &FrameSink,
    locks: &mut Vec<InstanceLock>,
) -> Result<FrameOut, String> {
    match sink {
        FrameSink::Socket => {
            let socket = &camera.sim_socket;
            let what = format!("the frame socket {}", crate::files::echo_path(socket));
            let fix = "stop that nao-camcal sim first or give this one another [camera] sim_socket";
            locks.push(lock_socket(socket, &what, fix)?);
            Ok(FrameOut::Socket(bind_socket(socket)?, socket.clone()))
        }
        FrameSink::V4l2Output(device) => Ok(FrameOut::Output(
            Box::new(V4l2Output::open(
                device,
                camera.width,
                camera.height,
                OUTPUT_BUFFERS,
            )?),
            device.clone(),
        )),
    }
}

/// A fresh listening socket at `socket` (an old one left behind is removed: the lock says no
/// simulator serves it).
fn bind_socket(socket: &Path) -> Result<UnixListener, String> {
    if let Some(dir) = socket.parent() {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    match std::fs::remove_file(socket) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => {
            return Err(format!(
                "cannot remove the old socket {}: {e}",
                socket.display()
            ))
        }
    }
    UnixListener::bind(socket).map_err(|e| format!("cannot listen on {}: {e}", socket.display()))
}

/// Two threads: one renders the true camera's view at the current head pose (at most `fps`
/// a second), the other keeps the output node's queue full with the newest frame, at the
/// node's own frame rate. A frame on the node is at most one render time plus a few output
/// periods old; the daemon's stillness window must be longer than that.
fn spawn_output(
    mut output: V4l2Output,
    world: SimWorld,
    pose: PoseNow,
    seed: u64,
    upside_down: bool,
    fps: u32,
    stop: &Arc<AtomicBool>,
) -> Result<Vec<std::thread::JoinHandle<()>>, String> {
    let render_once = move |number: u64| {
        let (head, posture) = pose();
        let luma = world.render(&head, posture, seed.wrapping_add(number));
        YuyvFrame {
            number,
            bytes: Arc::new(yuyv_from_luma(&luma, upside_down)),
        }
    };
    let latest = Arc::new(std::sync::Mutex::new(render_once(0)));
    let renderer = {
        let (stop, latest) = (stop.clone(), latest.clone());
        let period = Duration::from_secs_f64(1.0 / f64::from(fps.max(1)));
        std::thread::Builder::new()
            .name("sim-render".into())
            .spawn(move || {
                let mut number = 0;
                while !stop.load(Ordering::Relaxed) {
                    let began = std::time::Instant::now();
                    number += 1;
                    let frame = render_once(number);
                    *latest.lock().unwrap_or_else(|e| e.into_inner()) = frame;
                    std::thread::sleep(period.saturating_sub(began.elapsed()));
                }
            })
            .map_err(|e| format!("cannot start the renderer: {e}"))?
    };
    let writer = {
        let (stop, latest) = (stop.clone(), latest);
        std::thread::Builder::new()
            .name("sim-v4l2-out".into())
            .spawn(move || {
                tracing::info!("{}", output.describe());
                while !stop.load(Ordering::Relaxed) {
                    let frame = latest.lock().unwrap_or_else(|e| e.into_inner()).clone();
                    if let Err(error) = output.show(&frame) {
                        tracing::info!(%error, "video output failed; no more frames: {error}");
                        return;
                    }
                }
            })
            .map_err(|e| format!("cannot start the output writer: {e}"))?
    };
    Ok(vec![renderer, writer])
}

/// What the robot's sensors read at a head state: head joints, standing legs, a level IMU
/// (the hidden body error is what it does not see), the two buttons of the gesture.
fn joint_sample(head: &HeadState, now: Duration) -> JointSample {
    let mut positions_rad = [0.0f32; 25];
    positions_rad[0] = head.yaw_deg.to_radians() as f32;
    positions_rad[1] = head.pitch_deg.to_radians() as f32;
    for (i, v) in standing_leg_positions_rad() {
        positions_rad[i] = v;
    }
    let mut touch = [0.0f32; 14];
    touch[0] = if head.chest { 1.0 } else { 0.0 };
    touch[1] = if head.head_front { 1.0 } else { 0.0 };
    JointSample {
        timestamp: now,
        positions_rad,
        imu_angles_rad: Some([0.0, 0.0]),
        touch,
        head_id: Some("SIMULATED-HEAD".to_string()),
        body_id: Some("SIMULATED-BODY".to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn script_plays_the_gesture_then_holds_each_pose() {
        let s = HeadScript::default();
        assert!(!s.state_at(0.1).head_front && s.state_at(0.5).head_front);
        assert!(s.state_at(1.5).chest && !s.state_at(2.3).chest);
        let start = s.motion_start_s();
        assert_eq!(s.state_at(start + 0.5).yaw_deg, -40.0);
        // 20° at 60°/s takes 1/3 s: after hold + move the head is at the next pose.
        let next = start + s.hold_s + 20.0 / 60.0 + 0.1;
        assert_eq!(s.state_at(next).yaw_deg, -20.0);
        let mid = start + s.hold_s + 10.0 / 60.0;
        let y = s.state_at(mid).yaw_deg;
        assert!(y > -40.0 && y < -20.0, "{y}");
        assert_eq!(s.state_at(1e4).yaw_deg, 40.0);
    }

    #[test]
    fn a_repeating_script_plays_the_gesture_again() {
        let s = HeadScript {
            period_s: Some(30.0),
            ..HeadScript::default()
        };
        assert!(s.state_at(30.5).head_front);
        assert!(s.state_at(31.5).chest);
    }

    #[test]
    fn true_camera_carries_the_hidden_truth() {
        let settings = SimSettings {
            field_preset: "spl2020".into(),
            intrinsics: Intrinsics::nao_v6_upper(640, 480),
            placement: Placement {
                x_mm: -2000.0,
                y_mm: 0.0,
                theta_deg: 180.0,
            },
            camera: CameraConfig::default(),
            joints: JointsConfig::default(),
        };
        let truth = SimTruth::draw(3);
        let world = SimWorld::new(settings, truth, 3).unwrap();
        let head = HeadState {
            yaw_deg: 0.0,
            pitch_deg: 18.0,
            head_front: false,
            chest: false,
        };
        let clean = SimWorld {
            truth: SimTruth {
                offset: Offset::ZERO,
                placement_error_mm: [0.0; 2],
                body_error_deg: [0.0; 2],
            },
            ..world.clone()
        };
        let nominal = clean.true_camera(&head, Posture::Standing);
        let moved = world.true_camera(&head, Posture::Standing);
        let angle = (nominal.inner.rotation.inverse() * moved.inner.rotation)
            .angle()
            .to_degrees();
        assert!(angle > 0.1, "{angle}");
    }
}
