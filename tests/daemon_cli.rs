//! The daemon's commands as a person at the field runs them: a broken config stops `run` with
//! file, line and key; `joints`, `trigger` and `doctor` say what is missing and how to fix
//! it; `joints` prints a fresh sample of a running (simulated) robot.

use nao_camcal::daemon::config::{DaemonConfig, FrameSourceKind};
use nao_camcal::sim::robot::{HeadScript, SimRobot, SimTruth, SimWorld};
use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_nao-camcal");

fn run(args: &[&str], home: &Path) -> Output {
    Command::new(BIN)
        .args(args)
        .env("HOME", home)
        .env_remove("RUST_LOG")
        .env_remove("NOTIFY_SOCKET")
        .env_remove("RUNTIME_DIRECTORY")
        .env_remove("XDG_RUNTIME_DIR")
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn run_with_a_broken_config_names_file_line_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nao-camcal.toml");
    std::fs::write(&path, "[camera]\nfps = 30\nwidth = 800\n").unwrap();
    let out = run(&["run", "--config", path.to_str().unwrap()], dir.path());
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let err = stderr(&out);
    let line = err
        .lines()
        .find(|l| l.starts_with("error: "))
        .unwrap_or_else(|| panic!("no error line in {err}"));
    assert!(line.contains("nao-camcal.toml:3"), "{line}");
    assert!(line.contains("width"), "{line}");
}

#[test]
fn joints_without_memory_fails_with_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.toml");
    std::fs::write(&path, "[joints]\nshm_name = \"/nao_camcal_cli_absent\"\n").unwrap();
    let out = run(&["joints", "--config", path.to_str().unwrap()], dir.path());
    assert_eq!(out.status.code(), Some(1));
    let err = stderr(&out);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("/nao_camcal_cli_absent") && err.contains("running"),
        "{err}"
    );
}

#[test]
fn joints_prints_a_fresh_sample_of_the_simulated_robot() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = DaemonConfig::default();
    config.camera.source = FrameSourceKind::Sim;
    config.camera.sim_socket = dir.path().join("frames.sock");
    let name = format!("/nao_camcal_cli_{}", std::process::id());
    config.joints.shm_name = Some(name.clone());
    let script = HeadScript::still_at(12.0, 18.0);
    let world = SimWorld::new(&config, SimTruth::draw(1), 1).unwrap();
    let robot = SimRobot::start(&config, world, script, 1).unwrap();
    let path = dir.path().join("c.toml");
    std::fs::write(&path, format!("[joints]\nshm_name = \"{name}\"\n")).unwrap();
    let out = run(
        &["joints", "--config", path.to_str().unwrap(), "--json"],
        dir.path(),
    );
    robot.stop();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_str(stdout(&out).trim()).unwrap();
    let text = v.to_string();
    assert!(text.contains("12"), "head yaw 12° somewhere in {text}");
    assert!(text.contains("nao-camcal"), "backend named in {text}");
}

#[test]
fn trigger_without_a_daemon_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.toml");
    let socket = dir.path().join("t.sock");
    std::fs::write(
        &path,
        format!("[trigger]\nsocket_path = \"{}\"\n", socket.display()),
    )
    .unwrap();
    let out = run(&["trigger", "--config", path.to_str().unwrap()], dir.path());
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("is nao-camcal running"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn doctor_lists_each_check_with_pass_or_fail_and_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.toml");
    std::fs::write(
        &path,
        format!(
            "[camera]\ndevice = \"/dev/video-nonexistent\"\n[joints]\nshm_name = \"/nao_camcal_doctor_absent\"\n[output]\npath = \"{}\"\n",
            dir.path().join("offsets.toml").display()
        ),
    )
    .unwrap();
    let out = run(&["doctor", "--config", path.to_str().unwrap()], dir.path());
    assert_eq!(out.status.code(), Some(1));
    let text = stdout(&out);
    let line = |what: &str| {
        text.lines()
            .find(|l| l.split_whitespace().nth(1) == Some(what))
            .unwrap_or_else(|| panic!("no {what} line in {text}"))
            .to_string()
    };
    assert!(line("config").starts_with("pass"), "{text}");
    assert!(
        line("camera").starts_with("FAIL") && line("camera").contains("/dev/video-nonexistent")
    );
    assert!(line("joints").starts_with("FAIL"));
    assert!(line("output").starts_with("pass"), "{text}");
    assert!(
        line("unit").contains("systemd/nao-camcal.service") || line("unit").starts_with("pass")
    );
}
