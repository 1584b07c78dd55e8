//! Standalone mode end to end against the simulated LoLA robot (`sim/lola.rs`): nao-camcal
//! is LoLA's client, the chest button starts a calibration, the head is moved through the
//! poses by nao-camcal itself, and the offsets are written. Every exit path leaves the head
//! limp, and no joint but the head's is ever stiffened: the sim's LoLA logs every command.

use nao_camcal::daemon::config::DaemonConfig;
use nao_camcal::daemon::notify::Notifier;
use nao_camcal::daemon::service::{serve, Context, Outcome, RunLimits};
use nao_camcal::robot::joints::JointBackendKind;
use nao_camcal::robot::lola::{HeadDrive, LolaClient};
use nao_camcal::sim::lola::{LolaHandle, LolaLog, LolaRobotOptions, Posture};
use nao_camcal::sim::robot::{FrameSink, SimRobot, SimTruth, SimWorld};
use std::path::Path;
use std::time::{Duration, Instant};

use crate::common::runtime;

const BIN: &str = env!("CARGO_BIN_EXE_nao-camcal");

/// A service that has not finished within this has hung.
const HANG_LIMIT: Duration = Duration::from_secs(150);

fn config(dir: &Path) -> DaemonConfig {
    let mut c = DaemonConfig::default();
    c.camera.source = nao_camcal::robot::camera::FrameSourceKind::Sim;
    c.camera.sim_socket = dir.join("frames.sock");
    // Frames are rendered on request: on a loaded machine one can take over a second.
    c.camera.stall_timeout_ms = 10_000;
    c.joints.source = JointBackendKind::Lola;
    c.joints.lola_socket = dir.join("robocup");
    c.trigger.signal = false;
    c.trigger.socket_path = Some(dir.join("trigger.sock"));
    c.output.path = dir.join("offsets.toml");
    // Margin for a busy machine; the tour ends the collection when every pose is visited.
    c.calibration.collect_s = 90.0;
    c
}

/// Two poses: enough to see the tour start, move and end, in a few seconds.
fn short_tour(c: &mut DaemonConfig) {
    c.standalone.yaws_deg = vec![-20.0, 20.0];
    c.standalone.pitches_deg = vec![12.0];
}

fn robot(config: &DaemonConfig, seed: u64, options: LolaRobotOptions) -> (SimRobot, LolaHandle) {
    let world = SimWorld::new(config, SimTruth::draw(seed), seed).unwrap();
    let robot = SimRobot::start_lola(config, world, options, seed, &FrameSink::Socket).unwrap();
    let handle = robot.lola().expect("a LoLA robot");
    (robot, handle)
}

fn chest_at(s: f64) -> LolaRobotOptions {
    LolaRobotOptions {
        chest_press_at_s: Some(s),
        ..LolaRobotOptions::default()
    }
}

/// Serves until one calibration ended (or the service did).
fn serve_one(config: &DaemonConfig) -> Result<Vec<Outcome>, String> {
    let context = Context::new(config.clone()).unwrap();
    runtime().block_on(async move {
        tokio::time::timeout(
            HANG_LIMIT,
            serve(
                context,
                Notifier::disabled(),
                RunLimits {
                    calibrations: Some(1),
                },
            ),
        )
        .await
        .unwrap_or_else(|_| panic!("the service did not finish within {HANG_LIMIT:?}"))
    })
}

/// Starts the LoLA robot, serves one calibration and returns what the service ended with
/// and LoLA's log once the client has left.
fn run_once(
    config: &DaemonConfig,
    seed: u64,
    options: LolaRobotOptions,
) -> (Result<Vec<Outcome>, String>, LolaLog) {
    let (robot, handle) = robot(config, seed, options);
    let result = serve_one(config);
    // The sim's LoLA notices a client left at its next cycle.
    assert!(handle.wait_until_no_client(Duration::from_secs(2)));
    let log = handle.log();
    robot.stop();
    (result, log)
}

/// What every exit path must leave: no joint but the head's ever stiffened, and the head
/// limp when the client left (the last command LoLA heard says stiffness 0).
fn assert_let_go(log: &LolaLog) {
    assert!(
        log.body_never_stiffened(),
        "{:?}",
        log.largest_body_stiffness
    );
    assert!(
        log.head_limp_at_every_disconnect(),
        "{:?}",
        log.head_stiffness_at_disconnect
    );
    assert_eq!(log.last_head_stiffness, Some(0.0), "{log:?}");
}

/// The one calibration's failure.
fn failure(result: Result<Vec<Outcome>, String>) -> String {
    match result.as_deref() {
        Ok([Outcome::Failed(why)]) => why.clone(),
        other => panic!("expected one failure, got {other:?}"),
    }
}

/// Waits until the sim's LoLA has heard a stiff head (the tour has begun).
fn wait_for_stiff_head(handle: &LolaHandle, patience: Duration) {
    let until = Instant::now() + patience;
    while handle.log().last_head_stiffness.unwrap_or(0.0) < 0.1 {
        assert!(
            Instant::now() < until,
            "the head was never stiffened: {:?}",
            handle.log()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_sitting_robot_calibrates_itself_from_the_chest_button() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let seed = 31;
    let started = Instant::now();
    let (outcomes, log) = run_once(&config, seed, chest_at(1.5));
    let took = started.elapsed();
    let outcomes = outcomes.unwrap();
    let Outcome::Written { calibration, files } = &outcomes[0] else {
        panic!("calibration failed: {:?}", outcomes[0]);
    };
    let truth = SimTruth::draw(seed).offset;
    let error = (calibration.offset.to_isometry().inner.rotation.inverse()
        * truth.to_isometry().inner.rotation)
        .angle()
        .to_degrees();
    let sigma = calibration.sigma.rotation_deg();
    eprintln!(
        "standalone: {} views, error {error:.3}° (σ {sigma:.3}°), {:.1} s from start; {log:?}",
        calibration.quality.views_used,
        took.as_secs_f64()
    );
    assert!(
        calibration.quality.views_used >= 8,
        "{:?}",
        calibration.quality
    );
    assert!(
        error < 0.2 && error < 3.0 * sigma.max(0.02),
        "off by {error:.3}° (σ {sigma:.3}°)"
    );
    assert!(files.offsets.exists());
    // LoLA was answered: at most 2 % of its cycles went without a command in time.
    assert!(
        log.unanswered_cycles * 50 <= log.sensor_messages_sent,
        "{} of {} cycles unanswered",
        log.unanswered_cycles,
        log.sensor_messages_sent
    );
    // The head went where it was sent: the last pose of the tour (yaw -40°, pitch 20°).
    let [yaw, pitch] = log.head_true_deg;
    assert!(
        (yaw + 40.0).abs() < 3.0 && (pitch - 20.0).abs() < 3.0,
        "{yaw} {pitch}"
    );
    assert_let_go(&log);
}

#[test]
fn a_standing_robot_is_refused_and_its_head_never_moves() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = config(dir.path());
    short_tour(&mut config);
    let options = LolaRobotOptions {
        posture: Posture::Standing,
        ..chest_at(1.5)
    };
    let (outcomes, log) = run_once(&config, 32, options);
    let why = failure(outcomes);
    assert!(
        why.contains("refused to move the head: the robot does not sit"),
        "{why}"
    );
    assert!(!config.output.path.exists());
    assert_eq!(log.head_true_deg, [0.0, 0.0], "the head moved");
    assert_let_go(&log);
}

#[test]
fn a_gate_refusal_lets_the_head_go() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = config(dir.path());
    short_tour(&mut config);
    // No real answer is this exact: the gate refuses whatever the fit finds.
    config.gate.max_rms_px = 0.001;
    let (outcomes, log) = run_once(&config, 33, chest_at(1.5));
    let why = failure(outcomes);
    assert!(why.contains("RMS"), "{why}");
    assert!(!config.output.path.exists());
    assert_let_go(&log);
}

#[test]
fn a_pose_never_reached_fails_with_where_the_head_stopped_and_lets_it_go() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = config(dir.path());
    short_tour(&mut config);
    config.standalone.reach_ms = 2000;
    let options = LolaRobotOptions {
        // A cable or a hand: the head turns 10° and no further.
        stuck_yaw_deg: Some(10.0),
        ..chest_at(1.5)
    };
    let (outcomes, log) = run_once(&config, 34, options);
    let why = failure(outcomes);
    assert!(
        why.contains(
            "did not reach pose 1 of 2 (yaw -20°, pitch +12°) in 2.0 s: it stays at yaw -10."
        ),
        "{why}"
    );
    assert!(!config.output.path.exists());
    assert_let_go(&log);
}

#[test]
fn lola_gone_mid_tour_ends_the_service_with_one_clear_line() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = config(dir.path());
    short_tour(&mut config);
    let (robot, handle) = robot(&config, 35, chest_at(1.5));
    let dropper = {
        let handle = handle.clone();
        std::thread::spawn(move || {
            wait_for_stiff_head(&handle, Duration::from_secs(60));
            handle.drop_connection();
        })
    };
    let started = Instant::now();
    let result = serve_one(&config);
    dropper.join().unwrap();
    // The sim's LoLA notices a client left at its next cycle.
    assert!(handle.wait_until_no_client(Duration::from_secs(2)));
    let log = handle.log();
    robot.stop();
    let why = result.expect_err("the service ends when LoLA is gone");
    assert!(!why.contains('\n'), "{why}");
    assert!(
        why.contains("LoLA is gone") && why.contains("closed the connection"),
        "{why}"
    );
    assert!(started.elapsed() < Duration::from_secs(60), "not a hang");
    assert!(!config.output.path.exists());
    assert!(log.body_never_stiffened());
}

#[test]
fn a_robot_that_stands_up_mid_tour_stops_the_calibration_and_its_head() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = config(dir.path());
    short_tour(&mut config);
    let (robot, handle) = robot(&config, 38, chest_at(1.5));
    let lifter = {
        let handle = handle.clone();
        std::thread::spawn(move || {
            wait_for_stiff_head(&handle, Duration::from_secs(60));
            handle.set_posture(Posture::Standing);
        })
    };
    let result = serve_one(&config);
    lifter.join().unwrap();
    assert!(handle.wait_until_no_client(Duration::from_secs(2)));
    let log = handle.log();
    robot.stop();
    let why = failure(result);
    assert!(
        why.contains("the robot moved during the calibration: the robot does not sit"),
        "{why}"
    );
    assert!(!config.output.path.exists());
    assert_let_go(&log);
}

/// The watchdog against the sim's LoLA: a goal that is not renewed is dropped, and LoLA
/// hears the head go limp while the client is still connected.
#[test]
fn a_head_goal_not_renewed_is_let_go_by_the_watchdog() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let (robot, handle) = robot(&config, 36, LolaRobotOptions::default());
    let drive = HeadDrive {
        stiffness: 0.3,
        ramp_s: 0.2,
        speed_deg_s: 60.0,
    };
    let client = LolaClient::connect(
        &config.joints.lola_socket,
        drive,
        Duration::from_millis(300),
    )
    .unwrap();
    client.head().steer([15.0, 10.0]).unwrap();
    wait_for_stiff_head(&handle, Duration::from_secs(5));
    // Nobody renews the goal: within the watchdog time and the ramp LoLA hears stiffness 0.
    let until = Instant::now() + Duration::from_secs(3);
    while handle.log().last_head_stiffness != Some(0.0) {
        assert!(Instant::now() < until, "not let go: {:?}", handle.log());
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(handle.log().connected, "let go while still connected");
    assert!(client.head().status().unwrap().watchdog_fired);
    client.close();
    // The sim's LoLA notices a client left at its next cycle.
    assert!(handle.wait_until_no_client(Duration::from_secs(2)));
    let log = handle.log();
    robot.stop();
    assert_let_go(&log);
}

/// SIGTERM to the real binary in the middle of the tour: exit 0, nothing written, and the
/// last command LoLA heard lets the head go.
#[test]
fn sigterm_mid_tour_lets_the_head_go_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = config(dir.path());
    short_tour(&mut config);
    let (robot, handle) = robot(&config, 37, chest_at(2.0));
    let file = dir.path().join("standalone.toml");
    let text = format!(
        "[camera]\nsource = \"sim\"\nsim_socket = {:?}\nstall_timeout_ms = 10000\n\
         [joints]\nlola_socket = {:?}\n\
         [trigger]\nsignal = false\nsocket_path = {:?}\n\
         [output]\npath = {:?}\n\
         [calibration]\ncollect_s = 90\n\
         [standalone]\nyaws_deg = [-20.0, 20.0]\npitches_deg = [12.0]\n",
        config.camera.sim_socket,
        config.joints.lola_socket,
        config.trigger.socket_path.as_ref().unwrap(),
        config.output.path
    );
    std::fs::write(&file, text).unwrap();
    let mut child = std::process::Command::new(BIN)
        .args(["run", "--standalone", "--config"])
        .arg(&file)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_stiff_head(&handle, Duration::from_secs(60));
    // The chest shows the SPL's calibration colour while the head is moved.
    assert_eq!(handle.log().last_chest_led, Some([1.0, 0.0, 1.0]));
    // SAFETY: kill with our child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGTERM) }, 0);
    let until = Instant::now() + Duration::from_secs(20);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(Instant::now() < until, "no exit after SIGTERM");
        std::thread::sleep(Duration::from_millis(20));
    };
    // The sim's LoLA notices a client left at its next cycle.
    assert!(handle.wait_until_no_client(Duration::from_secs(2)));
    let log = handle.log();
    robot.stop();
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    assert!(status.success(), "{status:?}: {stderr}");
    assert!(stderr.contains("chest button held"), "{stderr}");
    assert!(!config.output.path.exists());
    assert_let_go(&log);
}
