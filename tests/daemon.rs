//! The daemon end to end against the simulated robot: the robot plays the SPL calibration
//! gesture and a head motion through five poses; the service reads its joints from shared
//! memory and its frames from the frame socket, calibrates, and writes the offsets, backup
//! and history. The offsets must match the robot's hidden truth.

use nao_camcal::daemon::config::DaemonConfig;
use nao_camcal::daemon::notify::Notifier;
use nao_camcal::daemon::service::{serve, Context, Outcome, RunLimits};
use nao_camcal::daemon::trigger::send_trigger;
use nao_camcal::sim::robot::{HeadScript, SimRobot, SimTruth, SimWorld};
use std::path::Path;
use std::time::Duration;

fn config(dir: &Path, tag: &str) -> DaemonConfig {
    let mut c = DaemonConfig::default();
    c.camera.source = nao_camcal::daemon::config::FrameSourceKind::Sim;
    c.camera.sim_socket = dir.join("frames.sock");
    c.joints.shm_name = Some(format!("/nao_camcal_test_{tag}_{}", std::process::id()));
    c.trigger.signal = false;
    c.trigger.socket_path = Some(dir.join("trigger.sock"));
    c.output.path = dir.join("offsets.toml");
    c.calibration.max_views = 5;
    c.calibration.collect_s = 20.0;
    c
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

fn angle_between(a: &nao_camcal::geometry::Offset, b: &nao_camcal::geometry::Offset) -> f64 {
    (a.to_isometry().inner.rotation.inverse() * b.to_isometry().inner.rotation)
        .angle()
        .to_degrees()
}

#[test]
fn gesture_views_offsets_backup_and_history() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path(), "gesture");
    let truth = SimTruth::draw(7);
    let world = SimWorld::new(&config, truth, 7).unwrap();
    let robot = SimRobot::start(&config, world, HeadScript::default(), 7).unwrap();
    // An old calibration in place: it must become the backup.
    std::fs::write(&config.output.path, "# the previous calibration\n").unwrap();
    let context = Context::new(config.clone()).unwrap();
    let outcomes = runtime()
        .block_on(serve(
            context,
            Notifier::disabled(),
            RunLimits {
                calibrations: Some(1),
            },
        ))
        .unwrap();
    robot.stop();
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
    assert!(error < 0.1, "camera offset off by {error:.3}°");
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
    let context = Context::new(config.clone()).unwrap();
    let socket = dir.path().join("trigger.sock");
    let rt = runtime();
    let outcomes = rt.block_on(async move {
        let service = tokio::spawn(serve(
            context,
            Notifier::disabled(),
            RunLimits {
                calibrations: Some(1),
            },
        ));
        // Wait for the socket, then trigger as `nao-camcal trigger` does.
        let reply = tokio::task::spawn_blocking(move || {
            for _ in 0..100 {
                if socket.exists() {
                    return send_trigger(&socket);
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            send_trigger(&socket)
        })
        .await
        .unwrap()
        .unwrap();
        assert_eq!(reply, "accepted");
        service.await.unwrap().unwrap()
    });
    let Outcome::Failed(why) = &outcomes[0] else {
        panic!("calibrated without joints: {:?}", outcomes[0]);
    };
    assert!(why.contains("joint"), "{why}");
    assert!(!config.output.path.exists(), "nothing may be written");
}
