//! Joint memory a `joints`, `doctor` or `run` reads: missing, foreign, stale or malformed.
//!
//! The names these rows plant in /dev/shm are unique to the test process and removed when
//! the row is dropped (a [`Planted`] guard each row's closures own), however the row ended.
//! `doctor` prints one `pass`/`FAIL` line per check on stdout by design, so its rows are not
//! table rows but [`doctor_names_the_joint_memory_problem_on_its_joints_line`] below.

use super::fixtures::config;
use super::harness::{Expect, Row, HANG_LIMIT, MAX_LINE};
use nao_camcal::robot::joints::{monotonic_now, CamcalShmWriter, JointSample};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

pub fn rows() -> Vec<Row> {
    let mut rows = vec![Row::new(
        "a joint memory that does not exist",
        |sb| {
            config(
                sb,
                "[joints]\nshm_name = \"/nao_camcal_bad_input_absent\"\n",
            )
        },
        &["joints", "--config", "config.toml"],
        Expect::Refused {
            code: None,
            needles: &["/nao_camcal_bad_input_absent"],
        },
    )];
    for case in cases() {
        rows.push(case.row());
    }
    rows
}

/// A joint memory spoiled one way: what is planted under the name, the [joints] table that
/// names it, and what the refusal must say.
struct Case {
    name: &'static str,
    planted: Arc<Planted>,
    joints_table: String,
    needles: &'static [&'static str],
}

impl Case {
    fn row(self) -> Row {
        let Case {
            name,
            planted,
            joints_table,
            needles,
        } = self;
        let shm_name = planted.shm_name.clone();
        let needles: &'static [&'static str] = leak_needles(needles, &shm_name);
        let keep = planted.clone();
        Row::new(
            name,
            move |sb| {
                planted.plant();
                config(sb, &joints_table);
            },
            &["joints", "--config", "config.toml"],
            Expect::Refused {
                code: None,
                needles,
            },
        )
        // Owning the guard here ties its removal to the row's; the check itself is that
        // nothing we did not make was replaced.
        .after(move |_| keep.still_planted())
    }
}

/// The needles plus the memory's own name (rows live for the whole test, so leaking the few
/// strings is harmless).
fn leak_needles(needles: &[&'static str], shm_name: &str) -> &'static [&'static str] {
    let mut all = needles.to_vec();
    all.push(Box::leak(shm_name.to_string().into_boxed_str()));
    Box::leak(all.into_boxed_slice())
}

fn unique(tag: &str) -> String {
    format!("/nao_camcal_bad_input_{tag}_{}", std::process::id())
}

fn joints_table(source: &str, shm_name: &str) -> String {
    format!("[joints]\nsource = \"{source}\"\nshm_name = \"{shm_name}\"\n")
}

/// Every spoiled memory, each with a name of its own (so `joints` rows and `doctor` checks
/// can run at the same time).
fn cases_tagged(tag: &str) -> Vec<Case> {
    let fifo = Planted::new(&unique(&format!("{tag}_fifo")), What::Fifo);
    let link = Planted::new(&unique(&format!("{tag}_zero")), What::LinkToDevZero);
    let dir = Planted::new(&unique(&format!("{tag}_dir")), What::Directory);
    let old = Planted::new(&unique(&format!("{tag}_lbh2017")), What::Sized(5160));
    let nan = Planted::new(&unique(&format!("{tag}_nan")), What::NanPublisher);
    let stale = Planted::new(&unique(&format!("{tag}_stale")), What::StaleSample);
    let mut cases = vec![
        Case {
            name: "a joint memory name that is a FIFO (open blocked for ever)",
            joints_table: joints_table("nao-camcal", &fifo.shm_name),
            planted: fifo,
            needles: &["is a FIFO", "remove it", "[joints] shm_name"],
        },
        Case {
            name: "a joint memory name that is a symlink to /dev/zero",
            joints_table: joints_table("nao-camcal", &link.shm_name),
            planted: link,
            needles: &["is a symbolic link", "[joints] shm_name"],
        },
        Case {
            name: "a joint memory name that is a directory",
            joints_table: joints_table("nao-camcal", &dir.shm_name),
            planted: dir,
            needles: &["is a directory", "[joints] shm_name"],
        },
        Case {
            name: "B-Human 2017's 5160-byte /bhuman_mem read as CodeRelease 2018's LBHData",
            joints_table: joints_table("bhuman-lbh", &old.shm_name),
            planted: old,
            needles: &[
                "5160 bytes",
                "exactly 3596 bytes",
                "CodeRelease 2018",
                "since CodeRelease 2019",
            ],
        },
        Case {
            name: "a publisher writing NaN head yaw every cycle",
            joints_table: joints_table("nao-camcal", &nan.shm_name),
            planted: nan,
            needles: &[
                "head_yaw = NaN",
                "not a finite number",
                "backend nao-camcal",
            ],
        },
        Case {
            name: "a memory whose one sample is 5 s old (the CLI waits twice the limit)",
            joints_table: joints_table("nao-camcal", &stale.shm_name),
            planted: stale,
            needles: &[
                "is stale",
                "over the 100 ms of [joints] max_age_ms",
                "ms of reading",
            ],
        },
    ];
    if unsafe { libc::geteuid() } == 0 {
        let device = Planted::new(&unique(&format!("{tag}_chr")), What::CharDevice);
        cases.push(Case {
            name: "a joint memory name that is a character device",
            joints_table: joints_table("naodevils", &device.shm_name),
            planted: device,
            needles: &["is a character device", "backend naodevils"],
        });
    } else {
        eprintln!("not root: the character-device row is not run");
    }
    cases
}

fn cases() -> Vec<Case> {
    cases_tagged("joints")
}

/// What a row plants under the memory's name.
#[derive(Clone, Copy)]
enum What {
    Fifo,
    LinkToDevZero,
    Directory,
    CharDevice,
    /// A regular object of this many zero bytes.
    Sized(u64),
    /// Our layout, published at 83 Hz with a NaN head yaw and fresh timestamps.
    NanPublisher,
    /// Our layout holding one good sample published 5 s ago by a writer that stays.
    StaleSample,
}

/// A name planted in /dev/shm; removed (and its publisher stopped) on drop.
struct Planted {
    shm_name: String,
    path: PathBuf,
    what: What,
    publisher: Mutex<Option<(Arc<AtomicBool>, JoinHandle<()>)>>,
    writer: Mutex<Option<CamcalShmWriter>>,
}

impl Planted {
    fn new(shm_name: &str, what: What) -> Arc<Self> {
        Arc::new(Self {
            shm_name: shm_name.to_string(),
            path: PathBuf::from(format!("/dev/shm{shm_name}")),
            what,
            publisher: Mutex::new(None),
            writer: Mutex::new(None),
        })
    }

    fn plant(&self) {
        self.remove();
        let c_path = || std::ffi::CString::new(self.path.to_str().unwrap()).unwrap();
        match self.what {
            What::Fifo => {
                assert_eq!(unsafe { libc::mkfifo(c_path().as_ptr(), 0o666) }, 0);
            }
            What::LinkToDevZero => std::os::unix::fs::symlink("/dev/zero", &self.path).unwrap(),
            What::Directory => std::fs::create_dir(&self.path).unwrap(),
            What::CharDevice => {
                let node = libc::makedev(1, 3); // as /dev/null
                let made = unsafe { libc::mknod(c_path().as_ptr(), libc::S_IFCHR | 0o666, node) };
                assert_eq!(made, 0, "mknod {}", self.path.display());
            }
            What::Sized(len) => {
                let file = std::fs::File::create(&self.path).unwrap();
                file.set_len(len).unwrap();
            }
            What::NanPublisher => self.start_nan_publisher(),
            What::StaleSample => {
                let mut writer = CamcalShmWriter::create(&self.shm_name).expect("create");
                writer.publish(&JointSample {
                    timestamp: monotonic_now().saturating_sub(Duration::from_secs(5)),
                    positions_rad: [0.0; 25],
                    imu_angles_rad: None,
                    touch: [0.0; 14],
                    head_id: None,
                    body_id: None,
                });
                *self.writer.lock().unwrap() = Some(writer);
            }
        }
    }

    /// A publisher as a broken framework would be: alive, fresh, and NaN in every sample.
    fn start_nan_publisher(&self) {
        let mut writer = CamcalShmWriter::create(&self.shm_name).expect("create the memory");
        let mut positions = [0.0f32; 25];
        positions[0] = f32::NAN;
        positions[1] = 0.3;
        let mut sample = JointSample {
            timestamp: monotonic_now(),
            positions_rad: positions,
            imu_angles_rad: Some([0.0, 0.0]),
            touch: [0.0; 14],
            head_id: None,
            body_id: None,
        };
        writer.publish(&sample);
        let stop = Arc::new(AtomicBool::new(false));
        let running = stop.clone();
        let handle = std::thread::spawn(move || {
            while !running.load(Ordering::Relaxed) {
                sample.timestamp = monotonic_now();
                writer.publish(&sample);
                std::thread::sleep(Duration::from_millis(12));
            }
        });
        *self.publisher.lock().unwrap() = Some((stop, handle));
    }

    /// The planted thing is still what was planted (nothing replaced it with a file of ours).
    fn still_planted(&self) -> Result<(), String> {
        let meta = std::fs::symlink_metadata(&self.path)
            .map_err(|e| format!("{} is gone: {e}", self.path.display()))?;
        let t = meta.file_type();
        use std::os::unix::fs::FileTypeExt;
        let kept = match self.what {
            What::Fifo => t.is_fifo(),
            What::LinkToDevZero => t.is_symlink(),
            What::Directory => t.is_dir(),
            What::CharDevice => t.is_char_device(),
            What::Sized(len) => t.is_file() && meta.len() == len,
            What::NanPublisher | What::StaleSample => t.is_file(),
        };
        kept.then_some(())
            .ok_or_else(|| format!("{} was replaced", self.path.display()))
    }

    fn remove(&self) {
        if let Some((stop, handle)) = self.publisher.lock().unwrap().take() {
            stop.store(true, Ordering::Relaxed);
            let _ = handle.join();
        }
        drop(self.writer.lock().unwrap().take());
        if std::fs::remove_file(&self.path).is_err() {
            let _ = std::fs::remove_dir(&self.path);
        }
    }
}

impl Drop for Planted {
    fn drop(&mut self) {
        self.remove();
    }
}

/// `doctor` on each spoiled memory: a non-zero exit within the hang limit, no panic, and its
/// `FAIL joints` line naming the problem (under the line limit). Catches `doctor` hanging on
/// a FIFO and passing a memory of the wrong layout or with NaN values.
#[test]
fn doctor_names_the_joint_memory_problem_on_its_joints_line() {
    let failures: Vec<String> = cases_tagged("doctor")
        .into_iter()
        .filter_map(|case| check_doctor(&case).err())
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

fn check_doctor(case: &Case) -> Result<(), String> {
    let dir = tempfile::tempdir().unwrap();
    case.planted.plant();
    write_config(dir.path(), &case.joints_table);
    let started = Instant::now();
    let mut child = Command::new(super::harness::BIN)
        .current_dir(dir.path())
        .args(["doctor", "--config", "config.toml"])
        .env_remove("RUST_LOG")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if started.elapsed() > HANG_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("{}: doctor hung for {HANG_LIMIT:?}", case.name));
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let output = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    let show = |what: &str| {
        format!(
            "{} (doctor): {what}\n  exit: {:?}\n  stdout: {stdout}\n  stderr: {stderr}",
            case.name,
            status.code()
        )
    };
    if status.code() == Some(101) || stderr.contains("panicked") {
        return Err(show("panicked"));
    }
    if status.success() {
        return Err(show("expected a non-zero exit"));
    }
    let Some(line) = stdout.lines().find(|l| l.starts_with("FAIL joints")) else {
        return Err(show("no FAIL joints line"));
    };
    if line.chars().count() >= MAX_LINE {
        return Err(show(&format!(
            "the joints line has {} characters",
            line.chars().count()
        )));
    }
    for needle in case
        .needles
        .iter()
        .copied()
        .chain([case.planted.shm_name.as_str()])
    {
        if !line.contains(needle) {
            return Err(show(&format!("expected {needle:?} in the joints line")));
        }
    }
    case.planted.still_planted().map_err(|e| show(&e))
}

/// The table's daemon config (fixtures::config) for a folder outside a sandbox.
fn write_config(dir: &Path, joints_table: &str) {
    let root = dir.display();
    std::fs::write(
        dir.join("config.toml"),
        format!(
            "[camera]\nsource = \"sim\"\nsim_socket = \"{root}/frames.sock\"\n\n\
             [trigger]\nsocket_path = \"{root}/trigger.sock\"\n\n\
             [output]\npath = \"{root}/offsets.toml\"\n\n{joints_table}"
        ),
    )
    .unwrap();
}
