//! The daemon end to end against the simulated robot: the robot plays the SPL calibration
//! gesture and a head motion through five poses; the service reads its joints from shared
//! memory and its frames from the frame socket, calibrates, and writes the offsets, backup
//! and history. The offsets must match the robot's hidden truth.

use nao_camcal::daemon::config::DaemonConfig;
use nao_camcal::daemon::notify::Notifier;
use nao_camcal::daemon::service::{serve, Context, Outcome, RunLimits};
use nao_camcal::sim::robot::{HeadScript, SimRobot, SimTruth, SimWorld};
use std::path::Path;
use std::time::Duration;

use crate::common::{self, runtime};

fn config(dir: &Path, tag: &str) -> DaemonConfig {
    let mut c = DaemonConfig::default();
    c.camera.source = nao_camcal::robot::camera::FrameSourceKind::Sim;
    c.camera.sim_socket = dir.join("frames.sock");
    // The simulated camera renders each frame on request: with both cores busy a frame can
    // take over the default 1 s stall limit, which would fail the camera, not the test's point.
    c.camera.stall_timeout_ms = 10_000;
    c.joints.shm_name = Some(format!("/nao_camcal_test_{tag}_{}", std::process::id()));
    c.trigger.signal = false;
    c.trigger.socket_path = Some(dir.join("trigger.sock"));
    c.output.path = dir.join("offsets.toml");
    c.calibration.max_views = 5;
    c.calibration.collect_s = 20.0;
    c
}

/// How long the simulated head holds each pose (s). On an idle machine the service takes a
/// view within half a second; with both cores loaded by other work (four busy loops) the
/// frames render late and a 1 s hold missed the fifth pose in two runs of three.
const HOLD_S: f64 = 3.0;

/// A service that has not finished within this has hung (a calibration takes about 10 s on
/// an idle machine): fail instead of waiting.
const HANG_LIMIT: Duration = Duration::from_secs(180);

async fn before_it_hangs<T>(f: impl std::future::Future<Output = T>) -> T {
    tokio::time::timeout(HANG_LIMIT, f)
        .await
        .unwrap_or_else(|_| panic!("the service did not finish within {HANG_LIMIT:?}"))
}

fn angle_between(a: &nao_camcal::geometry::Offset, b: &nao_camcal::geometry::Offset) -> f64 {
    (a.to_isometry().inner.rotation.inverse() * b.to_isometry().inner.rotation)
        .angle()
        .to_degrees()
}

#[test]
fn gesture_views_offsets_backup_and_history() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = config(dir.path(), "gesture");
    let truth = SimTruth::draw(7);
    let world = SimWorld::new(&config, truth, 7).unwrap();
    // Each pose held for HOLD_S instead of the default 1 s, and collection open for a
    // minute: the margin a busy machine needs to take a still frame at each of the five poses.
    config.calibration.collect_s = 60.0;
    let script = HeadScript {
        hold_s: HOLD_S,
        ..HeadScript::default()
    };
    let robot = SimRobot::start(&config, world, script, 7).unwrap();
    // An old calibration in place: it must become the backup.
    std::fs::write(&config.output.path, "# the previous calibration\n").unwrap();
    let context = Context::new(config.clone()).unwrap();
    // systemd's side of sd_notify: a datagram socket the service reports to.
    let notify_path = dir.path().join("notify.sock");
    let systemd = std::os::unix::net::UnixDatagram::bind(&notify_path).unwrap();
    systemd.set_nonblocking(true).unwrap();
    let outcomes = runtime()
        .block_on(before_it_hangs(serve(
            context,
            Notifier::new(&notify_path).unwrap(),
            RunLimits {
                calibrations: Some(1),
            },
        )))
        .unwrap();
    robot.stop();
    let mut notes = Vec::new();
    let mut buf = [0u8; 512];
    while let Ok(n) = systemd.recv(&mut buf) {
        notes.push(String::from_utf8_lossy(&buf[..n]).into_owned());
    }
    for expected in [
        "READY=1",
        "STATUS=idle: waiting for a trigger",
        "STATUS=calibrating: view 1/5",
        "STATUS=calibrating: view 5/5",
        "STATUS=calibrating: fitting 5 views",
        "STATUS=idle: last calibration written",
        "STOPPING=1",
    ] {
        assert!(
            notes.iter().any(|n| n == expected),
            "no {expected} in {notes:?}"
        );
    }
    let Outcome::Written { calibration, files } = &outcomes[0] else {
        panic!("calibration failed: {:?}", outcomes[0]);
    };
    let error = angle_between(&calibration.offset, &truth.offset);
    eprintln!(
        "measured {:?} (σ {:?}) body {:?} placement {:?}; truth {:?}; error {error:.3}°",
        calibration.offset, calibration.sigma, calibration.body, calibration.placement_mm, truth
    );
    assert!(
        calibration.quality.views_used >= 4,
        "{:?}",
        calibration.quality
    );
    // The robot's heading is fitted too (heading = "auto": the two head pitches 14° apart
    // tell it from the camera's yaw), at a yaw σ of about 0.06°.
    let sigma = calibration.sigma.rotation_deg();
    assert!(
        error < 0.2 && error < 3.0 * sigma,
        "camera offset off by {error:.3}° (σ {sigma:.3}°)"
    );
    let heading = calibration
        .placement_heading_deg
        .expect("the views span 14° of head pitch: the heading is fitted");
    assert!(heading.abs() < 0.5, "heading {heading:.2}° on the plate");
    let body = calibration
        .body
        .expect("head yaw spans 80°: the body is fitted");
    assert!((body.roll_deg - truth.body_error_deg[0]).abs() < 0.1);
    assert!((body.pitch_deg - truth.body_error_deg[1]).abs() < 0.1);
    let [dx, dy] = calibration
        .placement_mm
        .expect("placement is free by default");
    assert!((dx - truth.placement_error_mm[0]).abs() < 15.0, "dx {dx}");
    assert!((dy - truth.placement_error_mm[1]).abs() < 15.0, "dy {dy}");
    let written = std::fs::read_to_string(&files.offsets).unwrap();
    assert!(written.contains("yaw_deg"), "{written}");
    let backup = std::fs::read_to_string(files.backup.as_ref().unwrap()).unwrap();
    assert_eq!(backup, "# the previous calibration\n");
    let history = std::fs::read_to_string(&files.history).unwrap();
    assert_eq!(history.lines().count(), 1);
    assert!(history.contains("SIMULATED-HEAD"), "{history}");
}

#[test]
fn socket_trigger_without_joint_memory_fails_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = config(dir.path(), "nojoints");
    config.trigger.gesture = false;
    let socket = dir.path().join("trigger.sock");
    let outcomes = common::trigger_and_serve(config.clone(), socket, Duration::ZERO, HANG_LIMIT);
    let Outcome::Failed(why) = &outcomes[0] else {
        panic!("calibrated without joints: {:?}", outcomes[0]);
    };
    let name = config.joints.shm_name.as_deref().unwrap();
    assert!(why.contains(name) && why.contains("nao-camcal"), "{why}");
    assert!(!config.output.path.exists(), "nothing may be written");
}

/// Triggers a calibration through the socket and returns the service's outcomes.
fn trigger_and_serve(config: DaemonConfig, socket: std::path::PathBuf) -> Vec<Outcome> {
    common::trigger_and_serve(config, socket, Duration::from_millis(500), HANG_LIMIT)
}

#[test]
fn a_camera_missing_at_the_trigger_is_waited_for_and_used_when_it_appears() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = config(dir.path(), "latecamera");
    config.trigger.gesture = false;
    config.calibration.max_views = 1;
    let script = HeadScript::still_at(0.0, 18.0);
    let truth = SimTruth {
        body_error_deg: [0.0; 2],
        ..SimTruth::draw(5)
    };
    let robot = SimRobot::start(
        &config,
        SimWorld::new(&config, truth, 5).unwrap(),
        script,
        5,
    )
    .unwrap();
    // The daemon looks for its camera where there is none yet; it appears 1.5 s later.
    let served = config.camera.sim_socket.clone();
    let late = dir.path().join("late-camera.sock");
    config.camera.sim_socket = late.clone();
    let appear = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(1500));
        std::os::unix::fs::symlink(&served, &late).unwrap();
    });
    let outcomes = trigger_and_serve(config.clone(), dir.path().join("trigger.sock"));
    appear.join().unwrap();
    robot.stop();
    let Outcome::Written { calibration, .. } = &outcomes[0] else {
        panic!("no calibration once the camera appeared: {:?}", outcomes[0]);
    };
    let error = angle_between(&calibration.offset, &truth.offset);
    assert!(error < 0.2, "off by {error:.3}°");
    assert!(
        calibration.body.is_none(),
        "one head pose: no body correction"
    );
}

#[test]
fn a_head_that_never_stands_still_gives_a_clear_failure_and_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = config(dir.path(), "moving");
    config.trigger.gesture = false;
    config.calibration.collect_s = 3.0;
    // Sweeping between two poses without holding: never still.
    let script = HeadScript {
        poses: (0..40)
            .map(|i| [if i % 2 == 0 { -30.0 } else { 30.0 }, 18.0])
            .collect(),
        hold_s: 0.0,
        speed_deg_s: 40.0,
        gesture: false,
        period_s: None,
    };
    let robot = SimRobot::start(
        &config,
        SimWorld::new(&config, SimTruth::draw(9), 9).unwrap(),
        script,
        9,
    )
    .unwrap();
    let outcomes = trigger_and_serve(config.clone(), dir.path().join("trigger.sock"));
    robot.stop();
    let Outcome::Failed(why) = &outcomes[0] else {
        panic!("calibrated from a moving head: {:?}", outcomes[0]);
    };
    assert!(why.contains("never stood still"), "{why}");
    assert!(!config.output.path.exists());
}

/// A hand over the lens: the head stands still at its pose, but every frame is black. The
/// failure names the frame's problem (not a missing line match) and writes nothing.
#[test]
fn a_covered_lens_gives_a_clear_failure_and_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = config(dir.path(), "covered");
    config.trigger.gesture = false;
    config.calibration.max_views = 1;
    config.calibration.collect_s = 3.0;
    let script = HeadScript::still_at(0.0, 18.0);
    let mut world = SimWorld::new(&config, SimTruth::draw(6), 6).unwrap();
    world.lens_covered = true;
    let robot = SimRobot::start(&config, world, script, 6).unwrap();
    let outcomes = trigger_and_serve(config.clone(), dir.path().join("trigger.sock"));
    robot.stop();
    let Outcome::Failed(why) = &outcomes[0] else {
        panic!("calibrated through a covered lens: {:?}", outcomes[0]);
    };
    assert!(why.contains("frame is black"), "{why}");
    assert!(why.contains("lens covered"), "{why}");
    assert!(!config.output.path.exists());
}
