//! The daemon's subcommands: `run`, `trigger`, `joints`, `doctor`, `sim` and `demo`. Each
//! takes its options already parsed (the binary parses them, `src/bin_cli/daemon.rs`) and
//! prints one line per error naming the thing and the fix.

use super::config::{self, DaemonConfig};
use super::logging::init_daemon_logging;
use super::notify::Notifier;
use super::service::{read_fresh, serve, Context, Outcome, RunLimits};
use super::trigger::{client_socket_path, send_trigger};
use crate::robot::camera::FrameSourceKind;
use crate::robot::joints::{self, JointBackendKind};
use crate::sim::lola::LolaRobotOptions;
use crate::sim::robot::{FrameSink, HeadScript, SimRobot, SimTruth, SimWorld};
use crate::sim::Posture;
use crate::store::OutputConfig;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// Where the config is looked for when `--config` is not given, in order.
pub fn default_config_paths() -> Vec<PathBuf> {
    let mut paths = Vec::new();
    if let Some(home) = std::env::var_os("HOME") {
        paths.push(Path::new(&home).join(".config/nao-camcal/nao-camcal.toml"));
    }
    paths.push(PathBuf::from("/etc/nao-camcal/nao-camcal.toml"));
    paths
}

/// The configuration: the file given, else the first default path that exists, else the
/// built-in defaults (an empty file is a working NAO V6 configuration).
fn load_config(given: Option<&Path>) -> Result<(DaemonConfig, String), String> {
    if let Some(path) = given {
        return config::load(path)
            .map(|c| (c, path.display().to_string()))
            .map_err(|e| e.to_string());
    }
    for path in default_config_paths() {
        if path.exists() {
            return config::load(&path)
                .map(|c| (c, path.display().to_string()))
                .map_err(|e| e.to_string());
        }
    }
    Ok((DaemonConfig::default(), "built-in defaults".to_string()))
}

fn fail(code: u8, message: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(code)
}

/// Runs the service until SIGTERM, with the config file given, else the first of
/// [`default_config_paths`] that exists, else the built-in defaults.
pub fn run(config: Option<&Path>, standalone: bool, verbose: u8) -> ExitCode {
    init_daemon_logging(verbose);
    let (mut config, from) = match load_config(config) {
        Ok(c) => c,
        // stderr reaches the journal under systemd: one line, not a log record too.
        Err(e) => return fail(2, e),
    };
    tracing::info!(config = %from, "configuration from {from}");
    if standalone {
        config.joints.source = JointBackendKind::Lola;
    }
    let context = match Context::new(config) {
        Ok(c) => c,
        Err(e) => return fail(2, e),
    };
    let notifier = match Notifier::from_env() {
        Ok(n) => n,
        Err(e) => return fail(2, e),
    };
    match runtime().and_then(|rt| rt.block_on(serve(context, notifier, RunLimits::default()))) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => fail(1, e),
    }
}

fn runtime() -> Result<tokio::runtime::Runtime, String> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| format!("cannot start the async runtime: {e}"))
}

/// Asks the running daemon to calibrate, at the trigger socket of the config (found as by
/// [`run`]); exit 0 when accepted, 3 when refused.
pub fn trigger(config: Option<&Path>) -> ExitCode {
    let (config, _) = match load_config(config) {
        Ok(c) => c,
        Err(e) => return fail(2, e),
    };
    match send_trigger(&client_socket_path(&config.trigger)) {
        Ok(reply) if reply == "accepted" => {
            println!("calibration started: follow it with journalctl -fu nao-camcal");
            ExitCode::SUCCESS
        }
        Ok(reply) => {
            println!("{reply}");
            ExitCode::from(3)
        }
        Err(e) => fail(1, e),
    }
}

/// What `nao-camcal joints` is asked to read.
#[derive(Debug, Clone)]
pub struct JointsOptions {
    /// The config file (for the joint backend), found as by [`run`] when not given.
    pub config: Option<PathBuf>,
    /// The backend to read instead of the configured one, by its name (nao-camcal,
    /// bhuman-lbh or naodevils); any other name is refused.
    pub source: Option<String>,
    /// JSON instead of a line for a person.
    pub json: bool,
}

fn backend_of(name: &str) -> Result<JointBackendKind, String> {
    match name {
        "nao-camcal" => Ok(JointBackendKind::NaoCamcal),
        "bhuman-lbh" => Ok(JointBackendKind::BhumanLbh),
        "naodevils" => Ok(JointBackendKind::Naodevils),
        "lola" => Ok(JointBackendKind::Lola),
        other => Err(format!(
            "unknown joint source \"{other}\": choose nao-camcal, bhuman-lbh, naodevils or lola"
        )),
    }
}

/// Prints one fresh joint sample.
pub fn joints(args: &JointsOptions) -> ExitCode {
    let (mut config, _) = match load_config(args.config.as_deref()) {
        Ok(c) => c,
        Err(e) => return fail(2, e),
    };
    if let Some(name) = &args.source {
        match backend_of(name) {
            Ok(kind) => {
                config.joints.source = kind;
                config.joints.shm_name = None;
            }
            Err(e) => return fail(2, e),
        }
    }
    match fresh_sample(&config) {
        Ok((sample, backend)) => {
            let age = joints::monotonic_now().saturating_sub(sample.timestamp);
            if args.json {
                println!("{}", sample.to_json(backend, age));
            } else {
                println!("{}", sample.summary(backend, age));
            }
            ExitCode::SUCCESS
        }
        Err(e) => fail(1, e),
    }
}

fn fresh_sample(config: &DaemonConfig) -> Result<(joints::JointSample, &'static str), String> {
    // LoLA is read as its client with the head limp (every command has stiffness 0), and
    // closed again once the sample is read.
    let lola = match config.joints.source {
        JointBackendKind::Lola => Some(
            crate::robot::lola::LolaClient::connect(
                &config.joints.lola_socket,
                crate::robot::lola::HeadDrive {
                    stiffness: 0.0,
                    ramp_s: 0.1,
                    speed_deg_s: 1.0,
                },
                Duration::from_millis(config.standalone.watchdog_ms),
            )
            .map_err(|e| e.to_string())?,
        ),
        _ => None,
    };
    let max_age = Duration::from_millis(config.joints.max_age_ms);
    let mut source: Box<dyn joints::JointSource> = match &lola {
        Some(client) => Box::new(client.joints(max_age)),
        None => joints::open(&config.joints).map_err(|e| e.to_string())?,
    };
    let backend = source.backend();
    let patience = Duration::from_millis(config.joints.max_age_ms.max(100).saturating_mul(2));
    read_fresh(source.as_mut(), patience)
        .map(|s| (s, backend))
        .map_err(|e| e.to_string())
}

/// Checks in one go what a calibration needs, with the config (found as by [`run`]); exit 1
/// when any check fails.
pub fn doctor(config: Option<&Path>) -> ExitCode {
    let mut failed = 0;
    let mut line = |ok: bool, what: &str, detail: String| {
        if !ok {
            failed += 1;
        }
        println!("{} {what:<8} {detail}", if ok { "pass" } else { "FAIL" });
    };
    let config = match load_config(config) {
        Ok((c, from)) => {
            line(true, "config", format!("parses ({from})"));
            c
        }
        Err(e) => {
            line(false, "config", e);
            println!("1 check failed; the others need a config that parses");
            return ExitCode::from(1);
        }
    };
    match crate::robot::camera::open(&config.camera).and_then(|mut c| c.next_frame()) {
        Ok(f) => line(
            true,
            "camera",
            format!(
                "{} delivers {}×{} frames",
                crate::robot::camera::source_name(&config.camera),
                f.luma.width(),
                f.luma.height()
            ),
        ),
        Err(e) => line(false, "camera", e.to_string()),
    }
    match fresh_sample(&config) {
        Ok((s, backend)) => line(
            true,
            "joints",
            format!(
                "{backend} fresh: head yaw {:+.1}°, pitch {:+.1}°",
                s.head_yaw_deg(),
                s.head_pitch_deg()
            ),
        ),
        Err(e) => line(false, "joints", e),
    }
    match check_writable(&config.output) {
        Ok(()) => line(
            true,
            "output",
            format!("{} can be written", config.output.path.display()),
        ),
        Err(e) => line(false, "output", e),
    }
    match installed_unit() {
        Some(path) => line(true, "unit", format!("installed at {}", path.display())),
        None => line(
            false,
            "unit",
            "nao-camcal.service is not installed: copy systemd/nao-camcal.service to /etc/systemd/system/ (or systemd/nao-camcal-user.service to /nao/etc/systemd/user/ on NAO OS 2.8)".to_string(),
        ),
    }
    if failed == 0 {
        println!("all checks passed");
        ExitCode::SUCCESS
    } else {
        println!("{failed} check(s) failed");
        ExitCode::from(1)
    }
}

/// Whether the offsets file may be written: the store's own check (a regular file or none,
/// links followed, its directory there), so that `doctor` and a write never disagree; then
/// whether a file can be created next to it (and removed again).
fn check_writable(output: &OutputConfig) -> Result<(), String> {
    let path = output.path.as_path();
    crate::store::check_output(output).map_err(|e| format!("{e} (or set [output] path)"))?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let probe = dir.join(format!(".nao-camcal-doctor-{}", std::process::id()));
    std::fs::write(&probe, b"")
        .and_then(|()| std::fs::remove_file(&probe))
        .map_err(|e| {
            format!(
                "cannot write in {}: {e} (fix its owner or permissions, or set [output] path)",
                dir.display()
            )
        })
}

fn installed_unit() -> Option<PathBuf> {
    let mut candidates = vec![
        PathBuf::from("/etc/systemd/system/nao-camcal.service"),
        PathBuf::from("/nao/etc/systemd/user/nao-camcal.service"),
        PathBuf::from("/usr/lib/systemd/system/nao-camcal.service"),
    ];
    if let Some(home) = std::env::var_os("HOME") {
        candidates.push(Path::new(&home).join(".config/systemd/user/nao-camcal.service"));
    }
    candidates.into_iter().find(|p| p.exists())
}

/// What `nao-camcal sim` is asked to play. Times and poses are checked by [`sim`], with
/// the flag's name in the error.
#[derive(Debug, Clone)]
pub struct SimOptions {
    /// The daemon config the simulated robot serves, found as by [`run`] when not given.
    pub config: Option<PathBuf>,
    /// Seed of the hidden truth and of the rendering.
    pub seed: u64,
    /// Where the hidden truth is written (TOML).
    pub truth_out: Option<PathBuf>,
    /// The gesture and head motion play again every this many seconds.
    pub repeat_s: Option<f64>,
    /// The gesture is not played.
    pub no_gesture: bool,
    /// Stop after this many seconds (None: at a stop signal).
    pub duration_s: Option<f64>,
    /// A V4L2 video output node the frames are written to, instead of the frame socket.
    pub frames_to: Option<PathBuf>,
    /// How long the head holds each pose (s).
    pub hold_s: f64,
    /// Head poses as `YAW,PITCH` in degrees (none: the default script's).
    pub poses: Vec<String>,
    /// No hidden torso tilt.
    pub level_torso: bool,
    /// Serve LoLA on `[joints] lola_socket` (the head goes where the client commands)
    /// instead of publishing the scripted head into the shared memory.
    pub lola: bool,
    /// With `lola`: sitting or standing.
    pub posture: Posture,
    /// With `lola`: the chest button is pressed this many seconds after the start (1.3 s).
    pub chest_press_at_s: Option<f64>,
}

/// `"-40,18"` → `[-40.0, 18.0]`.
fn parse_pose(text: &str) -> Result<[f64; 2], String> {
    let bad = || format!("--pose {text}: expected YAW,PITCH in degrees, like 0,18");
    let (yaw, pitch) = text.split_once(',').ok_or_else(bad)?;
    let angle = |v: &str| v.trim().parse::<f64>().ok().filter(|a| a.is_finite());
    match (angle(yaw), angle(pitch)) {
        (Some(y), Some(p)) => Ok([y, p]),
        _ => Err(bad()),
    }
}

/// Longest `--duration-s` or `--repeat-s`: a year.
const SIM_MAX_SECONDS: f64 = 365.0 * 86_400.0;

/// Why a time flag of `sim` is out of range, if it is.
fn sim_seconds_problem(flag: &str, seconds: f64) -> Option<String> {
    (!(seconds > 0.0 && seconds <= SIM_MAX_SECONDS)).then(|| {
        format!(
            "{flag} {seconds:?}: expected a time > 0 s and at most {SIM_MAX_SECONDS} s (a year)"
        )
    })
}

/// Runs the simulated robot.
pub fn sim(args: &SimOptions, verbose: u8) -> ExitCode {
    crate::cli::init_logging(verbose.max(1));
    let (mut config, _) = match load_config(args.config.as_deref()) {
        Ok(c) => c,
        Err(e) => return fail(2, e),
    };
    config.camera.source = FrameSourceKind::Sim;
    let mut truth = SimTruth::draw(args.seed);
    if args.level_torso {
        truth.body_error_deg = [0.0; 2];
    }
    let poses: Vec<[f64; 2]> = match args.poses.iter().map(|p| parse_pose(p)).collect() {
        Ok(p) => p,
        Err(e) => return fail(2, e),
    };
    // Checked before anything starts (`from_secs_f64` panics past its range).
    for (flag, value) in [
        ("--duration-s", args.duration_s),
        ("--repeat-s", args.repeat_s),
    ] {
        if let Some(e) = value.and_then(|s| sim_seconds_problem(flag, s)) {
            return fail(2, e);
        }
    }
    if !(args.hold_s.is_finite() && args.hold_s >= 0.0) {
        return fail(
            2,
            format!("--hold-s {}: expected a time >= 0 s", args.hold_s),
        );
    }
    let script = HeadScript {
        gesture: !args.no_gesture,
        period_s: args.repeat_s,
        hold_s: args.hold_s,
        ..HeadScript::default()
    };
    let script = match poses.is_empty() {
        true => script,
        false => HeadScript { poses, ..script },
    };
    let sink = match &args.frames_to {
        Some(device) => FrameSink::V4l2Output(device.clone()),
        None => FrameSink::Socket,
    };
    let lola = LolaRobotOptions {
        posture: args.posture,
        chest_press_at_s: args.chest_press_at_s,
        ..LolaRobotOptions::default()
    };
    if let Some(problem) = lola.problem().filter(|_| args.lola) {
        return fail(2, format!("--{}", problem.replace('_', "-")));
    }
    let robot = match SimWorld::new(&config, truth, args.seed).and_then(|w| match args.lola {
        true => SimRobot::start_lola(&config, w, lola, args.seed, &sink),
        false => SimRobot::start_to(&config, w, script, args.seed, &sink),
    }) {
        Ok(r) => r,
        Err(e) => return fail(1, e),
    };
    if let Some(path) = &args.truth_out {
        let written = toml::to_string(&truth)
            .map_err(|e| format!("cannot format the truth: {e}"))
            .and_then(|text| {
                crate::store::write_atomically(path, text.as_bytes()).map_err(|e| e.to_string())
            });
        if let Err(e) = written {
            return fail(1, e);
        }
    }
    let frames = match &args.frames_to {
        Some(device) => format!("frames written to {}", device.display()),
        None => format!("frames on {}", config.camera.sim_socket.display()),
    };
    let joints = match args.lola {
        true => format!(
            "LoLA served on {} ({})",
            config.joints.lola_socket.display(),
            args.posture.name()
        ),
        false => format!(
            "joints in {}",
            config
                .joints
                .shm_name
                .as_deref()
                .unwrap_or(joints::backend_names(JointBackendKind::NaoCamcal).1)
        ),
    };
    println!(
        "simulated robot: {joints}, {frames}; hidden offset yaw {:+.3}°, pitch {:+.3}°, roll {:+.3}°",
        truth.offset.yaw_deg,
        truth.offset.pitch_deg,
        truth.offset.roll_deg
    );
    // Until the duration or a signal, then clean up: the memory and the socket go away.
    let duration = args.duration_s.map(Duration::from_secs_f64);
    let waited = runtime().map(|rt| {
        rt.block_on(async {
            // SIGHUP too: unhandled, it killed the simulator and left its memory behind.
            let Ok(mut signals) = super::service::StopSignals::new() else {
                return;
            };
            let sleep =
                tokio::time::sleep(duration.unwrap_or(Duration::from_secs(u32::MAX as u64)));
            // A video output whose driver went away ends the simulator: no frames left.
            let output_lost = async {
                while robot.frames_flowing() {
                    tokio::time::sleep(Duration::from_millis(200)).await;
                }
            };
            tokio::select! {
                _ = sleep => {}
                _ = signals.recv() => {}
                _ = output_lost => {}
            }
        })
    });
    let flowing = robot.frames_flowing();
    if let Some(log) = robot.lola().map(|l| l.log()) {
        println!(
            "LoLA: {} sensor and {} actuator messages, {} unanswered cycles; clients {} served, {} refused; body stiffness {}; head stiffness as clients left {:?}",
            log.sensor_messages_sent,
            log.actuator_messages_received,
            log.unanswered_cycles,
            log.clients_accepted,
            log.clients_refused,
            log.largest_body_stiffness
                .map_or("never".to_string(), |(j, s)| format!("{s} on {}", joints::JOINT_NAMES[j])),
            log.head_stiffness_at_disconnect
        );
    }
    robot.stop();
    if let Err(e) = waited {
        return fail(1, e);
    }
    if !flowing {
        return fail(
            1,
            "the video output stopped taking frames (its driver went away?); run with -vv for the reason",
        );
    }
    ExitCode::SUCCESS
}

/// What `nao-camcal demo` is asked to do.
#[derive(Debug, Clone)]
pub struct DemoOptions {
    /// Seed of the simulated robot's hidden truth.
    pub seed: u64,
    /// Where the offsets, backup, history and debug pictures are kept (None: a temporary
    /// folder, removed at the end).
    pub out: Option<PathBuf>,
    /// Standalone: the robot sits and is served over LoLA, and the daemon moves its head
    /// through the `[standalone]` poses itself after a chest press.
    pub lola: bool,
}

/// The simulated robot and the daemon together: gesture, views, offsets; true against
/// measured.
pub fn demo(args: &DemoOptions, verbose: u8) -> ExitCode {
    init_daemon_logging(verbose);
    let demo_dir = match DemoDir::create() {
        Ok(t) => t,
        Err(e) => return fail(1, e),
    };
    let temp = demo_dir.0.clone();
    let out = args.out.clone().unwrap_or_else(|| temp.join("out"));
    if let Err(e) = std::fs::create_dir_all(&out) {
        return fail(1, format!("cannot create {}: {e}", out.display()));
    }
    let mut config = DaemonConfig::default();
    config.camera.source = FrameSourceKind::Sim;
    config.camera.sim_socket = temp.join("frames.sock");
    config.joints.shm_name = Some(format!("/nao_camcal_demo_{}", std::process::id()));
    config.trigger.signal = false;
    config.trigger.socket_path = Some(temp.join("trigger.sock"));
    config.output.path = out.join("offsets.toml");
    config.calibration.max_views = HeadScript::default().poses.len();
    if args.out.is_some() {
        config.debug.dir = Some(out.join("debug"));
    }
    if args.lola {
        config.joints.source = JointBackendKind::Lola;
        config.joints.lola_socket = temp.join("robocup");
        config.calibration.max_views = config.standalone.poses().len();
    }
    let truth = SimTruth::draw(args.seed);
    let (x, y, theta) = (
        config.placement.x_mm,
        config.placement.y_mm,
        config.placement.theta_deg,
    );
    let started = match args.lola {
        false => {
            println!(
                "simulated NAO on its plate at ({x:.0}, {y:.0}) mm facing {theta:.0}°, hidden camera offset, placement and torso tilt; it makes the calibration gesture and turns its head through {} poses",
                HeadScript::default().poses.len()
            );
            SimWorld::new(&config, truth, args.seed)
                .and_then(|w| SimRobot::start(&config, w, HeadScript::default(), args.seed))
        }
        true => {
            println!(
                "simulated NAO sitting on its plate at ({x:.0}, {y:.0}) mm facing {theta:.0}°, hidden camera offset, placement and torso tilt, served over LoLA; its chest button is held after 1 s, and the daemon moves its head through {} poses itself",
                config.standalone.poses().len()
            );
            let options = crate::sim::lola::LolaRobotOptions {
                chest_press_at_s: Some(1.0),
                ..Default::default()
            };
            SimWorld::new(&config, truth, args.seed).and_then(|w| {
                SimRobot::start_lola(&config, w, options, args.seed, &FrameSink::Socket)
            })
        }
    };
    let robot = match started {
        Ok(r) => r,
        Err(e) => return fail(1, e),
    };
    let lola = robot.lola();
    let context = match Context::new(config.clone()) {
        Ok(c) => c,
        Err(e) => return fail(1, e),
    };
    let limits = RunLimits {
        calibrations: Some(1),
    };
    let outcome =
        runtime().and_then(|rt| rt.block_on(serve(context, Notifier::disabled(), limits)));
    // The sim's LoLA sees the client leave at its next cycle.
    let log = lola.map(|l| {
        l.wait_until_no_client(Duration::from_secs(1));
        l.log()
    });
    robot.stop();
    if let Some(log) = &log {
        println!(
            "LoLA heard {} commands: stiffness on any joint but the head's {}; head stiffness when the client left {:?}",
            log.actuator_messages_received,
            match log.largest_body_stiffness {
                None => "never above 0".to_string(),
                Some((joint, s)) => format!("{s} on joint {joint} (A BUG)"),
            },
            log.head_stiffness_at_disconnect
        );
    }
    let code = match outcome.as_deref() {
        Ok([Outcome::Written { calibration, files }]) => {
            print_comparison(&truth, calibration);
            if args.out.is_some() {
                println!("offsets written to {}", files.offsets.display());
            } else {
                println!("offsets, backup and history were written to a temporary folder, removed now (keep them with --out DIR)");
            }
            ExitCode::SUCCESS
        }
        Ok([Outcome::Failed(why)]) => fail(3, format!("the calibration failed: {why}")),
        Ok(_) => fail(1, "the daemon stopped before calibrating"),
        Err(e) => fail(1, e),
    };
    code
}

/// The demo's own folder for its sockets (and its files without `--out`): private (0700),
/// new (never one that already exists), and removed however the demo ends.
struct DemoDir(PathBuf);

impl DemoDir {
    fn create() -> Result<Self, String> {
        use std::os::unix::fs::DirBuilderExt;
        let base = std::env::temp_dir();
        let mut last = String::new();
        for attempt in 0..100u32 {
            let dir = base.join(format!("nao-camcal-demo-{}-{attempt}", std::process::id()));
            match std::fs::DirBuilder::new().mode(0o700).create(&dir) {
                Ok(()) => return Ok(Self(dir)),
                Err(e) => last = format!("cannot create {}: {e}", dir.display()),
            }
        }
        Err(last)
    }
}

impl Drop for DemoDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn print_comparison(truth: &SimTruth, c: &crate::calibration::Calibration) {
    let (o, s, t) = (&c.offset, &c.sigma, &truth.offset);
    println!("                 true      measured ± 1σ");
    let row = |name: &str, t: f64, m: f64, s: f64, unit: &str| {
        println!("  {name:<14} {t:+8.3}  {m:+8.3} ± {s:.3} {unit}");
    };
    row("yaw", t.yaw_deg, o.yaw_deg, s.yaw_deg, "°");
    row("pitch", t.pitch_deg, o.pitch_deg, s.pitch_deg, "°");
    row("roll", t.roll_deg, o.roll_deg, s.roll_deg, "°");
    if let Some(b) = &c.body {
        row(
            "torso roll",
            truth.body_error_deg[0],
            b.roll_deg,
            b.sigma_roll_deg,
            "°",
        );
        row(
            "torso pitch",
            truth.body_error_deg[1],
            b.pitch_deg,
            b.sigma_pitch_deg,
            "°",
        );
    }
    if let (Some([dx, dy]), Some([sx, sy])) = (c.placement_mm, c.placement_sigma_mm) {
        row("placement dx", truth.placement_error_mm[0], dx, sx, "mm");
        row("placement dy", truth.placement_error_mm[1], dy, sy, "mm");
    }
    if let (Some(h), Some(sh)) = (c.placement_heading_deg, c.placement_heading_sigma_deg) {
        // The simulated robot stands on its plate at the right heading.
        row("heading", 0.0, h, sh, "°");
    }
    let error = (o.to_isometry().inner.rotation.inverse() * t.to_isometry().inner.rotation)
        .angle()
        .to_degrees();
    println!(
        "camera rotation error {error:.3}°; RMS {:.2} px over {} points in {} views",
        c.quality.reprojection_rms_px, c.quality.points, c.quality.views_used
    );
}
