//! The daemon's V4L2 code against a real kernel driver: a Debian kernel booted under qemu
//! (software emulation, KVM does not work on these machines) with the host's root file
//! system shared read-only (virtme-ng), the `vivid` virtual video driver loaded, and this
//! same test binary run inside the guest, where it
//!
//! 1. captures YUYV at 640×480 and 1280×960 from vivid's HDMI capture node with the
//!    daemon's `V4l2Source` (≥ 100 frames each, rising CLOCK_MONOTONIC timestamps);
//! 2. keeps streaming through `ReopeningSource` while the driver is unbound, removed and
//!    loaded again (`rmmod` is refused while the node is open, so: sysfs unbind, rmmod once
//!    the daemon let go of the node, modprobe);
//! 3. checks the one-line errors for a node that does not exist and for vivid's touch node,
//!    which captures but offers no YUYV;
//! 4. loops vivid's HDMI output to its capture: `nao-camcal sim --frames-to <output node>`
//!    writes the simulated robot's frames, the daemon (`serve`, with `source = "v4l2"` on the
//!    capture node) is triggered, takes its views, calibrates, and writes the offsets.
//!
//! The guest writes its findings as JSON into a folder shared read-write with the host; the
//! host asserts them. Without vng, qemu or a kernel with vivid the test prints why it skips
//! (`.ci/check-vivid` installs them). See docs/v4l2-vm.md.
//!
//! Runs as a plain program (`harness = false`): one VM boot for all of it.

use nao_camcal::daemon::config::DaemonConfig;
use nao_camcal::daemon::service::Outcome;
use nao_camcal::robot::camera::{open, Backoff, CameraError, ReopeningSource};
use nao_camcal::robot::camera::{FlipMode, FrameSourceKind};
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

mod common;

/// Set in the guest: the folder results go to.
const GUEST_ENV: &str = "NAO_CAMCAL_VIVID_GUEST";
/// vivid with one instance: HDMI capture (/dev/videoN), HDMI output, touch capture. Loopback
/// only works HDMI to HDMI (or S-Video to S-Video).
const VIVID_OPTIONS: &[&str] = &[
    "n_devs=1",
    "node_types=0x80101",
    "num_inputs=1",
    "input_types=0x03",
    "num_outputs=1",
    "output_types=0x01",
];
/// The whole VM run; a run that takes longer has hung.
const VM_TIMEOUT: Duration = Duration::from_secs(540);
/// The hidden truth of the loopback calibration: the seed whose single view at head pose
/// (0°, 18°) tests/integration/daemon.rs calibrates too (with seed 7 that view sees too few
/// lines along the field for the gate).
const SEED: u64 = 5;

fn main() {
    if let Some(out) = std::env::var_os(GUEST_ENV) {
        return guest(Path::new(&out));
    }
    // Without libtest: answer `--list`, and stay out of the way of a filter that names
    // other tests (`cargo test --release NAME` runs every test binary with NAME).
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "--list") {
        println!("vivid_vm: test");
        return;
    }
    let filters: Vec<&String> = args.iter().filter(|a| !a.starts_with('-')).collect();
    if !filters.is_empty() && !filters.iter().any(|f| "vivid_vm".contains(f.as_str())) {
        println!("vivid_vm: filtered out");
        return;
    }
    host();
}

// ---------------------------------------------------------------------------------------
// Host: find the tools, boot the VM, assert what the guest found.

fn cache_dir() -> PathBuf {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| Path::new(&h).join(".cache")))
        .unwrap_or_else(|| PathBuf::from("/tmp"));
    base.join("nao-camcal")
}

fn on_path(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|dir| dir.join(name))
            .find(|p| p.is_file())
    })
}

/// vng from `.ci/check-vivid`'s venv, else from PATH.
fn find_vng() -> Option<PathBuf> {
    let venv = cache_dir().join("vng-venv/bin/vng");
    venv.is_file().then_some(venv).or_else(|| on_path("vng"))
}

/// The newest /boot/vmlinuz-* whose modules have vivid.
fn find_kernel() -> Option<PathBuf> {
    let mut kernels: Vec<PathBuf> = std::fs::read_dir("/boot")
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let Some(version) = p
                .file_name()
                .and_then(|n| n.to_str())
                .and_then(|n| n.strip_prefix("vmlinuz-"))
            else {
                return false;
            };
            let modules = Path::new("/lib/modules").join(version);
            ["vivid.ko", "vivid.ko.xz", "vivid.ko.zst"].iter().any(|f| {
                modules
                    .join("kernel/drivers/media/test-drivers/vivid")
                    .join(f)
                    .exists()
            })
        })
        .collect();
    kernels.sort();
    kernels.pop()
}

fn host() {
    let missing = |what: &str| {
        println!("SKIP vivid VM test: {what} (install with `bash .ci/check-vivid`)");
    };
    let Some(vng) = find_vng() else {
        return missing("no vng (virtme-ng) in the cache venv or on PATH");
    };
    let Some(qemu) = on_path("qemu-system-x86_64") else {
        return missing("no qemu-system-x86_64 on PATH");
    };
    let Some(kernel) = find_kernel() else {
        return missing("no /boot/vmlinuz-* with the vivid module");
    };
    let Some(v4l2_ctl) = on_path("v4l2-ctl") else {
        return missing("no v4l2-ctl (v4l-utils)");
    };
    println!(
        "vivid VM test: {} with {}, {}, {}",
        kernel.display(),
        vng.display(),
        qemu.display(),
        v4l2_ctl.display()
    );
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("vivid-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    let exe = std::env::current_exe().unwrap();
    let script = out.join("guest.sh");
    // The first guest line is sometimes lost on the console: say something first.
    std::fs::write(
        &script,
        format!(
            "#!/bin/sh\necho guest up\nexport {GUEST_ENV}={out}\nexec {exe} > {out}/guest.log 2>&1\n",
            out = out.display(),
            exe = exe.display()
        ),
    )
    .unwrap();
    let cpus = std::env::var("NAO_CAMCAL_VIVID_CPUS").unwrap_or_else(|_| "1".into());
    let started = Instant::now();
    let mut vm = Command::new("sh");
    // `< /dev/null`: vng wires its stdin into the guest. --disable-kvm: KVM hangs here.
    vm.arg("-c")
        .arg(format!(
            "exec {vng} --run {kernel} --disable-kvm --force-9p --memory 1G --cpus {cpus} --rwdir {out} --exec 'sh {script}' < /dev/null > {out}/vng.log 2>&1",
            vng = vng.display(),
            kernel = kernel.display(),
            out = out.display(),
            script = script.display()
        ))
        .env(
            "PATH",
            format!(
                "{}:{}",
                vng.parent().unwrap().display(),
                std::env::var("PATH").unwrap_or_default()
            ),
        );
    std::os::unix::process::CommandExt::process_group(&mut vm, 0);
    let mut child = vm.spawn().expect("cannot start vng");
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break Some(status);
        }
        if started.elapsed() > VM_TIMEOUT {
            // SAFETY: kill(2) of the process group we created for vng and qemu.
            unsafe { libc::kill(-(child.id() as i32), libc::SIGKILL) };
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let wall = started.elapsed();
    let log = |name: &str| std::fs::read_to_string(out.join(name)).unwrap_or_default();
    let results: Map<String, Value> =
        serde_json::from_str(&log("results.json")).unwrap_or_default();
    let show_logs = || {
        eprintln!("--- vng.log (tail)\n{}", tail(&log("vng.log"), 40));
        eprintln!("--- guest.log (tail)\n{}", tail(&log("guest.log"), 60));
        eprintln!(
            "--- results.json\n{}",
            serde_json::to_string_pretty(&results).unwrap()
        );
    };
    if status.is_none() {
        show_logs();
        panic!("the VM did not finish within {} s", VM_TIMEOUT.as_secs());
    }
    println!(
        "VM finished in {:.1} s ({} vCPUs)",
        wall.as_secs_f64(),
        cpus
    );
    let checked = std::panic::catch_unwind(|| check(&results, &log("guest-trace.log")));
    if checked.is_err() {
        show_logs();
        std::process::exit(101);
    }
    println!(
        "{}",
        serde_json::to_string_pretty(&results).unwrap_or_default()
    );
    println!(
        "vivid VM test passed in {:.1} s (results in {})",
        wall.as_secs_f64(),
        out.display()
    );
}

fn tail(text: &str, lines: usize) -> String {
    let all: Vec<&str> = text.lines().collect();
    all[all.len().saturating_sub(lines)..].join("\n")
}

fn number(v: &Value, key: &str) -> f64 {
    v.get(key)
        .and_then(Value::as_f64)
        .unwrap_or_else(|| panic!("no number {key} in {v}"))
}

/// What the guest found must be what the daemon needs.
fn check(results: &Map<String, Value>, trace: &str) {
    let step = |name: &str| {
        results
            .get(name)
            .unwrap_or_else(|| panic!("the guest did not get to step {name}"))
            .clone()
    };
    assert!(
        results.get("failed").is_none(),
        "the guest failed: {}",
        results["failed"]
    );
    for size in ["640x480", "1280x960"] {
        let c = step(&format!("capture_{size}"));
        assert_eq!(c["negotiated"], json!(size), "{c}");
        assert!(number(&c, "frames") >= 100.0, "{c}");
        assert_eq!(c["timestamps_rising"], json!(true), "{c}");
        assert!(number(&c, "luma_spread") > 50.0, "a flat picture: {c}");
        println!(
            "capture {size}: {} frames at {:.1} fps ({})",
            c["frames"], c["fps"], c["described"]
        );
    }
    let e = step("errors");
    let missing = e["missing"].as_str().unwrap();
    assert!(
        missing.contains("/dev/video99 not found") && !missing.contains('\n'),
        "{missing}"
    );
    let no_yuyv = e["no_yuyv"].as_str().unwrap();
    assert!(
        no_yuyv.contains("offers no YUYV format") && no_yuyv.contains("TD16"),
        "{no_yuyv}"
    );
    let r = step("reopen");
    assert!(number(&r, "frames_before") >= 20.0, "{r}");
    assert!(number(&r, "frames_after") >= 20.0, "{r}");
    assert_eq!(r["timestamps_rising"], json!(true), "{r}");
    assert!(number(&r, "reopen_delay_ms") < 10_000.0, "{r}");
    assert!(
        trace.contains("lost") && trace.contains("reopening in"),
        "the loss is not logged:\n{}",
        tail(trace, 30)
    );
    assert!(
        trace.matches("open: V4L2 camera").count() >= 2,
        "the reopening is not logged:\n{}",
        tail(trace, 30)
    );
    let l = step("loopback");
    assert_eq!(l["outcome"], json!("written"), "{l}");
    assert_eq!(number(&l, "views_used"), 1.0, "{l}");
    // The core's bar for a rotation-only fit from a single view: 0.1° (p95).
    assert!(number(&l, "rotation_error_deg") < 0.1, "{l}");
    println!(
        "loopback calibration: rotation error {:.3}° over {} views in {:.1} s",
        number(&l, "rotation_error_deg"),
        l["views_used"],
        number(&l, "calibration_s")
    );
}

// ---------------------------------------------------------------------------------------
// Guest: run each step, write what happened to results.json after each.

struct Results {
    path: PathBuf,
    map: Map<String, Value>,
}

impl Results {
    fn put(&mut self, key: &str, value: Value) {
        self.map.insert(key.to_string(), value);
        let text = serde_json::to_string_pretty(&self.map).unwrap();
        std::fs::write(&self.path, text).unwrap();
    }
}

fn guest(out: &Path) {
    let trace = std::fs::File::create(out.join("guest-trace.log")).unwrap();
    tracing_subscriber::fmt()
        .with_writer(Mutex::new(trace))
        .with_ansi(false)
        .with_env_filter("nao_camcal=debug")
        .init();
    let mut results = Results {
        path: out.join("results.json"),
        map: Map::new(),
    };
    let booted = std::fs::read_to_string("/proc/uptime").unwrap_or_default();
    results.put(
        "guest_uptime_at_start_s",
        json!(booted
            .split_whitespace()
            .next()
            .unwrap_or("?")
            .parse::<f64>()
            .ok()),
    );
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        guest_steps(out, &mut results)
    }));
    if let Err(e) = outcome {
        let why = e
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default();
        results.put("failed", json!(why));
    }
}

fn sh(command: &str) -> (bool, String) {
    let output = Command::new("sh")
        .arg("-c")
        .arg(command)
        .output()
        .expect("sh");
    let text = String::from_utf8_lossy(&output.stdout).into_owned()
        + &String::from_utf8_lossy(&output.stderr);
    (output.status.success(), text.trim().to_string())
}

fn must(command: &str) -> String {
    let (ok, text) = sh(command);
    assert!(ok, "`{command}` failed: {text}");
    text
}

fn load_vivid() -> f64 {
    let clock = Instant::now();
    must(&format!("modprobe vivid {}", VIVID_OPTIONS.join(" ")));
    clock.elapsed().as_secs_f64()
}

/// vivid's nodes by their sysfs names.
struct Nodes {
    capture: PathBuf,
    output: PathBuf,
    touch: PathBuf,
}

fn nodes() -> Nodes {
    let mut found = std::collections::HashMap::new();
    for entry in std::fs::read_dir("/sys/class/video4linux").unwrap() {
        let entry = entry.unwrap();
        let name = std::fs::read_to_string(entry.path().join("name")).unwrap_or_default();
        found.insert(
            name.trim().to_string(),
            Path::new("/dev").join(entry.file_name()),
        );
    }
    let node = |suffix: &str| {
        found
            .iter()
            .find(|(name, _)| name.ends_with(suffix))
            .map(|(_, path)| path.clone())
            .unwrap_or_else(|| panic!("no vivid {suffix} node in {found:?}"))
    };
    Nodes {
        capture: node("vid-cap"),
        output: node("vid-out"),
        touch: node("touch-cap"),
    }
}

fn camera(device: &Path, width: u32, height: u32) -> nao_camcal::robot::camera::CameraConfig {
    let mut c = DaemonConfig::default().camera;
    c.source = FrameSourceKind::V4l2;
    c.device = device.to_owned();
    (c.width, c.height) = (width, height);
    c.flip = FlipMode::None;
    c.stall_timeout_ms = 2000;
    c
}

fn guest_steps(out: &Path, results: &mut Results) {
    let modprobe_s = load_vivid();
    let n = nodes();
    results.put(
        "vivid",
        json!({
            "modprobe_s": modprobe_s,
            "options": VIVID_OPTIONS.join(" "),
            "capture": n.capture, "output": n.output, "touch": n.touch,
        }),
    );

    // 1. Capture at both NAO sizes. vivid's HDMI input runs 1280x720p60 timings; its scaler
    // gives either size from them.
    for (width, height) in [(640, 480), (1280, 960)] {
        let config = camera(&n.capture, width, height);
        let mut source = open(&config).unwrap_or_else(|e| panic!("{e}"));
        let described = source.describe();
        let (mut stamps, mut sequences) = (Vec::new(), Vec::new());
        let mut spread = 0u8;
        let clock = Instant::now();
        for _ in 0..110 {
            let frame = source.next_frame().unwrap_or_else(|e| panic!("{e}"));
            assert_eq!((frame.luma.width(), frame.luma.height()), (width, height));
            let (lo, hi) = frame
                .luma
                .as_raw()
                .iter()
                .fold((255u8, 0u8), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            spread = spread.max(hi - lo);
            stamps.push(frame.timestamp);
            sequences.push(frame.sequence);
        }
        let seconds = clock.elapsed().as_secs_f64();
        drop(source);
        let rising = stamps.windows(2).all(|w| w[1] > w[0]);
        let span = (*stamps.last().unwrap() - stamps[0]).as_secs_f64();
        results.put(
            &format!("capture_{width}x{height}"),
            json!({
                "described": described,
                "negotiated": format!("{width}x{height}"),
                "frames": stamps.len(),
                "timestamps_rising": rising,
                "fps": (stamps.len() - 1) as f64 / span,
                "wall_s": seconds,
                "sequence_first_last": [sequences[0], *sequences.last().unwrap()],
                "luma_spread": spread,
            }),
        );
    }

    // 3. Errors a person must understand.
    let message = |device: &Path| match open(&camera(device, 640, 480)) {
        Ok(s) => format!("opened: {}", s.describe()),
        Err(e) => e.to_string(),
    };
    results.put(
        "errors",
        json!({
            "missing": message(Path::new("/dev/video99")),
            "no_yuyv": message(&n.touch),
            "not_v4l2": message(Path::new("/dev/null")),
        }),
    );

    // 2. The driver removed and loaded again mid-stream.
    reopen_step(&n, results);

    // 4. Loopback: the simulated robot writes to the output node, the daemon calibrates from
    // the capture node.
    loopback_step(out, results);
}

fn reopen_step(n: &Nodes, results: &mut Results) {
    let config = camera(&n.capture, 640, 480);
    // rmmod is refused while a node is open: say so, then unbind instead.
    let mut held = open(&config).unwrap_or_else(|e| panic!("{e}"));
    held.next_frame().unwrap_or_else(|e| panic!("{e}"));
    let (rmmod_ok, rmmod_said) = sh("rmmod vivid");
    drop(held);
    assert!(
        !rmmod_ok,
        "rmmod vivid worked while the capture node was open"
    );
    type Stamped = (Instant, Duration);
    let frames: Arc<Mutex<Vec<Stamped>>> = Arc::default();
    let stop = Arc::new(AtomicBool::new(false));
    let streamer = {
        let (frames, stop) = (frames.clone(), stop.clone());
        let backoff = Backoff::new(Duration::from_millis(100), Duration::from_secs(1));
        let mut source = ReopeningSource::new(&config).with_backoff(backoff);
        std::thread::spawn(move || -> Result<(), CameraError> {
            while !stop.load(Ordering::Relaxed) {
                let frame = source.next_frame_until(Instant::now() + Duration::from_secs(60))?;
                frames
                    .lock()
                    .unwrap()
                    .push((Instant::now(), frame.timestamp));
            }
            Ok(())
        })
    };
    let count = || frames.lock().unwrap().len();
    let wait_for = |n: usize, what: &str| {
        let until = Instant::now() + Duration::from_secs(60);
        while count() < n {
            assert!(Instant::now() < until, "no {what} within 60 s");
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    wait_for(30, "first 30 frames");
    let unbound_at = Instant::now();
    must("echo vivid.0 > /sys/bus/platform/drivers/vivid/unbind");
    let frames_before = count();
    // The daemon's source closes the node once it sees it gone; then the module is free.
    let until = Instant::now() + Duration::from_secs(20);
    loop {
        if sh("rmmod vivid").0 {
            break;
        }
        assert!(
            Instant::now() < until,
            "vivid still in use 20 s after unbinding"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let removed_after_ms = unbound_at.elapsed().as_millis();
    std::thread::sleep(Duration::from_millis(1000));
    let modprobe_s = load_vivid();
    let loaded_at = Instant::now();
    wait_for(frames_before + 30, "30 frames after the reload");
    stop.store(true, Ordering::Relaxed);
    let streamed = streamer.join().unwrap();
    let frames = frames.lock().unwrap().clone();
    let first_after = frames
        .iter()
        .find(|(at, _)| *at > loaded_at)
        .expect("a frame after the reload");
    let after = frames.iter().filter(|(at, _)| *at > loaded_at).count();
    results.put(
        "reopen",
        json!({
            "rmmod_while_open": rmmod_said,
            "how": "sysfs unbind of vivid.0, rmmod vivid once the node was closed, modprobe vivid",
            "frames_before": frames_before,
            "frames_after": after,
            "rmmod_possible_after_unbind_ms": removed_after_ms,
            "modprobe_s": modprobe_s,
            "reopen_delay_ms": first_after.0.duration_since(loaded_at).as_millis(),
            "timestamps_rising": frames.windows(2).all(|w| w[1].1 > w[0].1),
            "streamer": format!("{streamed:?}"),
        }),
    );
}

/// The index of a DV timing with this active size at 60 Hz, from `v4l2-ctl --list-dv-timings`.
fn timing_index(device: &Path, width: u32, height: u32) -> u32 {
    let list = must(&format!(
        "v4l2-ctl -d {} --list-dv-timings",
        device.display()
    ));
    let (mut index, mut w, mut h) = (None, 0, 0);
    for line in list.lines().map(str::trim) {
        let value = |l: &str| l.rsplit(':').next().unwrap().trim().parse::<u32>().ok();
        if line.starts_with("Index:") {
            index = value(line);
        } else if line.starts_with("Active width:") {
            w = value(line).unwrap_or(0);
        } else if line.starts_with("Active height:") {
            h = value(line).unwrap_or(0);
        } else if line.starts_with("Pixelclock:")
            && (w, h) == (width, height)
            && (line.contains("(59.9") || line.contains("(60.0"))
        {
            return index.unwrap();
        }
    }
    panic!("no {width}x{height} 60 Hz DV timing in:\n{list}")
}

fn loopback_step(out: &Path, results: &mut Results) {
    let n = nodes();
    let (width, height) = (640, 480);
    let index = timing_index(&n.capture, width, height);
    let (cap, outp) = (n.capture.display(), n.output.display());
    // The loop control first, then the same timings and format on both nodes.
    must(&format!(
        "v4l2-ctl -d {cap} -c loop_video=1 -c osd_text_mode=2"
    ));
    must(&format!(
        "v4l2-ctl -d {cap} --set-dv-bt-timings index={index}"
    ));
    must(&format!(
        "v4l2-ctl -d {outp} --set-dv-bt-timings index={index}"
    ));
    must(&format!(
        "v4l2-ctl -d {cap} --set-fmt-video=width={width},height={height},pixelformat=YUYV"
    ));
    must(&format!(
        "v4l2-ctl -d {outp} --set-fmt-video-out=width={width},height={height},pixelformat=YUYV"
    ));

    let mut config = DaemonConfig {
        camera: camera(&n.capture, width, height),
        ..DaemonConfig::default()
    };
    // Upside down on the output, turned upright by the daemon: as on the robot.
    config.camera.flip = FlipMode::Software;
    config.joints.shm_name = Some("/nao_camcal_vivid".into());
    config.trigger.gesture = false;
    config.trigger.signal = false;
    // Sockets cannot live on the 9p share: the guest's own /tmp.
    let private = Path::new("/tmp/nao-camcal-vivid");
    std::fs::create_dir_all(private).unwrap();
    config.trigger.socket_path = Some(private.join("trigger.sock"));
    config.output.path = private.join("offsets.toml");
    // One view: under emulation a frame takes ~13 s to render and a view ~30 s to fit, so the
    // five-pose flow of tests/integration/daemon.rs would take many minutes (docs/v4l2-vm.md).
    config.calibration.max_views = 1;
    config.calibration.collect_s = 60.0;
    let sim_config = out.join("sim.toml");
    std::fs::write(
        &sim_config,
        format!(
            "[camera]\nwidth = {width}\nheight = {height}\nfps = 5\n[joints]\nshm_name = \"/nao_camcal_vivid\"\n"
        ),
    )
    .unwrap();
    let truth_path = out.join("truth.toml");
    let clock = Instant::now();
    let sim_log = std::fs::File::create(out.join("sim.log")).unwrap();
    let mut sim = Command::new(env!("CARGO_BIN_EXE_nao-camcal"))
        .args([
            "-vv",
            "sim",
            "--no-gesture",
            "--pose",
            "0,18",
            "--level-torso",
            "--seed",
        ])
        .arg(SEED.to_string())
        .arg("--config")
        .arg(&sim_config)
        .arg("--frames-to")
        .arg(&n.output)
        .arg("--truth-out")
        .arg(&truth_path)
        .stdout(sim_log.try_clone().unwrap())
        .stderr(sim_log)
        .spawn()
        .unwrap();
    let until = Instant::now() + Duration::from_secs(30);
    while !truth_path.exists() {
        assert!(Instant::now() < until, "the simulated robot did not start");
        assert!(
            sim.try_wait().unwrap().is_none(),
            "the simulated robot ended"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let sim_up_s = clock.elapsed().as_secs_f64();
    let truth: nao_camcal::sim::robot::SimTruth =
        toml::from_str(&std::fs::read_to_string(&truth_path).unwrap()).unwrap();
    let socket = private.join("trigger.sock");
    let triggered = Instant::now();
    let outcomes = common::trigger_and_serve(
        config.clone(),
        socket,
        Duration::from_millis(1000),
        Duration::from_secs(240),
    );
    let calibration_s = triggered.elapsed().as_secs_f64();
    // SAFETY: kill(2) of the child we started.
    unsafe { libc::kill(sim.id() as i32, libc::SIGTERM) };
    let sim_status = sim.wait().unwrap();
    let mut record = json!({
        "size": format!("{width}x{height}"),
        "dv_timing_index": index,
        "sim_up_s": sim_up_s,
        "calibration_s": calibration_s,
        "sim_exit": sim_status.code(),
        "truth": format!("{:?}", truth.offset),
    });
    match &outcomes[0] {
        Outcome::Written { calibration, .. } => {
            let error = (calibration.offset.to_isometry().inner.rotation.inverse()
                * truth.offset.to_isometry().inner.rotation)
                .angle()
                .to_degrees();
            record["outcome"] = json!("written");
            record["rotation_error_deg"] = json!(error);
            record["views_used"] = json!(calibration.quality.views_used);
            record["rms_px"] = json!(calibration.quality.reprojection_rms_px);
            record["measured"] = json!(format!("{:?}", calibration.offset));
        }
        Outcome::Failed(why) => {
            record["outcome"] = json!("failed");
            record["why"] = json!(why);
        }
    }
    results.put("loopback", record);
}
