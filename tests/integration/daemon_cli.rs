//! The daemon's commands as a person at the field runs them: a broken config stops `run` with
//! file, line and key; `joints`, `trigger` and `doctor` say what is missing and how to fix
//! it; `joints` prints a fresh sample of a running (simulated) robot.

use nao_camcal::daemon::config::DaemonConfig;
use nao_camcal::robot::camera::FrameSourceKind;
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

/// A `nao-camcal sim` child, stdout and stderr in files of `dir`.
struct Sim {
    child: std::process::Child,
    stdout: std::path::PathBuf,
    stderr: std::path::PathBuf,
}

impl Sim {
    fn spawn(config: &Path, dir: &Path, tag: &str) -> Self {
        let (stdout, stderr) = (
            dir.join(format!("{tag}.out")),
            dir.join(format!("{tag}.err")),
        );
        let child = Command::new(BIN)
            .args(["sim", "--no-gesture", "--config"])
            .arg(config)
            .env_remove("RUST_LOG")
            .stdin(std::process::Stdio::null())
            .stdout(std::fs::File::create(&stdout).unwrap())
            .stderr(std::fs::File::create(&stderr).unwrap())
            .spawn()
            .unwrap();
        Self {
            child,
            stdout,
            stderr,
        }
    }

    /// Waits (up to 10 s) for its "simulated robot:" line.
    fn wait_running(&self) {
        let until = std::time::Instant::now() + std::time::Duration::from_secs(10);
        while !std::fs::read_to_string(&self.stdout)
            .unwrap_or_default()
            .contains("simulated robot:")
        {
            assert!(
                std::time::Instant::now() < until,
                "the sim did not start: {}",
                std::fs::read_to_string(&self.stderr).unwrap_or_default()
            );
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    }

    fn wait_exit(&mut self, limit: std::time::Duration) -> std::process::ExitStatus {
        let until = std::time::Instant::now() + limit;
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return status;
            }
            assert!(
                std::time::Instant::now() < until,
                "no exit within {limit:?}"
            );
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    }

    fn signal(&self, signal: libc::c_int) {
        // SAFETY: kill on our own child's pid.
        assert_eq!(unsafe { libc::kill(self.child.id() as i32, signal) }, 0);
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Two simulated robots on one config: the second is refused within 5 s with one error line
/// naming the lock and the first's pid, and the first keeps its joint memory and frame
/// socket (it used to lose both, replaced and then deleted by the second). After the first
/// is SIGKILLed a new one starts: the locks die with their process; a SIGHUP ends it cleanly.
#[test]
fn a_second_sim_on_one_config_is_refused_and_the_first_keeps_its_memory() {
    let dir = tempfile::tempdir().unwrap();
    let name = format!("nao_camcal_cli_two_sims_{}", std::process::id());
    let socket = dir.path().join("frames.sock");
    let config = dir.path().join("c.toml");
    std::fs::write(
        &config,
        format!(
            "[camera]\nsim_socket = \"{}\"\n[joints]\nshm_name = \"/{name}\"\n",
            socket.display()
        ),
    )
    .unwrap();
    let shm = Path::new("/dev/shm").join(&name);
    let first = Sim::spawn(&config, dir.path(), "first");
    first.wait_running();
    let identity = |p: &Path| {
        use std::os::unix::fs::MetadataExt;
        std::fs::symlink_metadata(p)
            .map(|m| (m.dev(), m.ino()))
            .ok()
    };
    let (shm_before, socket_before) = (identity(&shm), identity(&socket));
    assert!(shm_before.is_some() && socket_before.is_some());

    let mut second = Sim::spawn(&config, dir.path(), "second");
    let status = second.wait_exit(std::time::Duration::from_secs(5));
    assert_eq!(status.code(), Some(1));
    let err = std::fs::read_to_string(&second.stderr).unwrap();
    let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error: ")).collect();
    assert_eq!(errors.len(), 1, "{err}");
    assert!(
        errors[0].contains(&format!("/dev/shm/{name}.lock"))
            && errors[0].contains(&format!("pid {}", first.child.id()))
            && errors[0].len() < 300,
        "{}",
        errors[0]
    );
    assert_eq!(identity(&shm), shm_before, "the first one's memory is kept");
    assert_eq!(
        identity(&socket),
        socket_before,
        "the first one's socket is kept"
    );
    let joints = run(
        &["joints", "--config", config.to_str().unwrap()],
        dir.path(),
    );
    assert_eq!(joints.status.code(), Some(0), "{}", stderr(&joints));

    first.signal(libc::SIGKILL);
    drop(first);
    let mut third = Sim::spawn(&config, dir.path(), "third");
    third.wait_running();
    let joints = run(
        &["joints", "--config", config.to_str().unwrap()],
        dir.path(),
    );
    assert_eq!(joints.status.code(), Some(0), "{}", stderr(&joints));
    // SIGHUP (a closed terminal) ends it cleanly too, memory and socket removed.
    third.signal(libc::SIGHUP);
    assert_eq!(
        third.wait_exit(std::time::Duration::from_secs(5)).code(),
        Some(0)
    );
    assert!(
        !shm.exists() && !socket.exists(),
        "a clean exit removes both"
    );
    assert!(!Path::new(&format!("/dev/shm/{name}.lock")).exists());
}

/// A time flag of `sim` out of range is one error line naming the flag, before anything is
/// made; `--duration-s 1e300` used to panic converting to a Duration after the memory and
/// socket were up (and left them behind).
#[test]
fn sim_time_flags_out_of_range_are_refused_before_anything_starts() {
    let dir = tempfile::tempdir().unwrap();
    let name = format!("nao_camcal_cli_sim_flags_{}", std::process::id());
    let config = dir.path().join("c.toml");
    std::fs::write(
        &config,
        format!(
            "[camera]\nsim_socket = \"{}\"\n[joints]\nshm_name = \"/{name}\"\n",
            dir.path().join("frames.sock").display()
        ),
    )
    .unwrap();
    for (flag, value) in [
        ("--duration-s", "1e300"),
        ("--duration-s", "inf"),
        ("--duration-s", "NaN"),
        ("--duration-s", "0"),
        ("--repeat-s", "-5"),
        ("--repeat-s", "1e300"),
        ("--hold-s", "-1"),
    ] {
        let out = run(
            &["sim", "--config", config.to_str().unwrap(), flag, value],
            dir.path(),
        );
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{flag} {value}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.starts_with("error: ") && err.contains(flag), "{err}");
        assert!(err.len() < 300 && !err.contains("panicked"), "{err}");
        assert!(!Path::new("/dev/shm").join(&name).exists(), "nothing made");
    }
}

/// Runs the binary with a stdout whose reader has gone (the read end of its pipe closed
/// before the child writes), as `nao-camcal ... | head -0` does.
fn run_with_closed_stdout(args: &[&str], home: &Path) -> (std::process::ExitStatus, String) {
    use std::os::fd::{FromRawFd, OwnedFd};
    let mut fds = [0; 2];
    // SAFETY: pipe2 fills two descriptors we then own.
    assert_eq!(unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) }, 0);
    // SAFETY: both descriptors are fresh and owned here only.
    let (read, write) = unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) };
    drop(read);
    let out = Command::new(BIN)
        .args(args)
        .env("HOME", home)
        .env_remove("RUST_LOG")
        .stdout(std::process::Stdio::from(write))
        .output()
        .unwrap();
    (out.status, stderr(&out))
}

/// A closed stdout ends a printing command as it ends `cat`: killed by SIGPIPE (the shell's
/// 141), nothing on stderr. It used to panic: "failed printing to stdout: Broken pipe".
#[test]
fn printing_commands_end_quietly_when_stdout_is_closed() {
    use std::os::unix::process::ExitStatusExt;
    let dir = tempfile::tempdir().unwrap();
    let sample = concat!(env!("CARGO_MANIFEST_DIR"), "/samples/penalty-area");
    let mut config = DaemonConfig::default();
    config.camera.source = FrameSourceKind::Sim;
    config.camera.sim_socket = dir.path().join("frames.sock");
    let name = format!("/nao_camcal_cli_pipe_{}", std::process::id());
    config.joints.shm_name = Some(name.clone());
    let world = SimWorld::new(&config, SimTruth::draw(1), 1).unwrap();
    let robot = SimRobot::start(&config, world, HeadScript::still_at(0.0, 18.0), 1).unwrap();
    let path = dir.path().join("c.toml");
    std::fs::write(
        &path,
        format!(
            "[joints]\nshm_name = \"{name}\"\n[output]\npath = \"{}\"\n",
            dir.path().join("offsets.toml").display()
        ),
    )
    .unwrap();
    let config_arg = path.to_str().unwrap();
    let frame = format!("{sample}/frame.png");
    let scene = format!("{sample}/scene.toml");
    for args in [
        vec!["lines", frame.as_str()],
        vec!["calibrate", scene.as_str()],
        vec!["joints", "--config", config_arg],
        vec!["doctor", "--config", config_arg],
    ] {
        let (status, err) = run_with_closed_stdout(&args, dir.path());
        assert!(
            !err.contains("panicked") && !err.contains("Broken pipe"),
            "{args:?}: {err}"
        );
        assert_eq!(
            status.signal(),
            Some(libc::SIGPIPE),
            "{args:?}: {status} {err}"
        );
    }
    robot.stop();
}
