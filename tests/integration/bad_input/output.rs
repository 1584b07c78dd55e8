//! Where offsets go: `--out`, `[output] path`, the backup and the history.
//!
//! Issue 22 #1 and #3: only a regular file (or none) is replaced; a device node, FIFO, socket
//! or directory is refused before any work, by `calibrate`, by the config's validation (so
//! `run` and `doctor`) and by every write. A link is followed and kept: the file it names is
//! replaced. The replaced file's mode is kept. (#2, a B-Human file holding `1e308rad`, needs a
//! daemon's calibration to reach; tests/integration/store.rs and store::bhuman test it.)

use super::fixtures::{config, good_offsets_kept, sample_scene, GOOD_OFFSETS};
use super::harness::{Expect, Row, Sandbox, BIN, HANG_LIMIT, MAX_LINE};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

/// What every refusal of a path says (the fixed wording; before issue 22 there was none):
/// by a write, and by the config's validation.
const NOT_A_FILE: &str = "not a regular file";
const EXPECTED_A_FILE: &str = "expected a regular file (or none), found";

fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() == 0 }
}

fn mkfifo(path: &Path) {
    let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a valid C string; mkfifo only creates the node.
    assert_eq!(
        unsafe { libc::mkfifo(c.as_ptr(), 0o644) },
        0,
        "mkfifo {path:?}"
    );
}

/// A character device like /dev/null (1, 3), made in the sandbox (root only).
fn mknod_null(path: &Path) {
    let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a valid C string; mknod only creates the node.
    let made = unsafe { libc::mknod(c.as_ptr(), libc::S_IFCHR | 0o666, libc::makedev(1, 3)) };
    assert_eq!(
        made,
        0,
        "mknod {path:?}: {}",
        std::io::Error::last_os_error()
    );
}

fn mode_of(sb: &Sandbox, name: &str) -> u32 {
    std::fs::metadata(sb.path(name)).unwrap().mode() & 0o7777
}

/// The new offsets are at `name`: our TOML with an `[offsets]` table, not [`GOOD_OFFSETS`].
fn new_offsets_at(sb: &Sandbox, name: &str) -> Result<(), String> {
    let text = std::fs::read_to_string(sb.path(name)).map_err(|e| format!("{name}: {e}"))?;
    let table: toml::Table = toml::from_str(&text).map_err(|e| format!("{name}: {e}"))?;
    match (text == GOOD_OFFSETS, table.get("offsets")) {
        (false, Some(_)) if table.get("calibrated_at").is_some() => Ok(()),
        _ => Err(format!("{name} holds no new offsets: {text}")),
    }
}

fn no_temporaries(sb: &Sandbox, dir: &str) -> Result<(), String> {
    let left: Vec<String> = std::fs::read_dir(sb.path(dir))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect();
    match left.is_empty() {
        true => Ok(()),
        false => Err(format!("temporaries left in {dir}: {left:?}")),
    }
}

/// `calibrate scene.toml --out <out>` refused with every needle (the path, what it is and
/// that it is not a regular file), with `out` kept as it was (`kept` is `[out]`).
fn calibrate_out_refused(
    name: &'static str,
    setup: impl Fn(&Sandbox) + 'static,
    out: &'static str,
    needles: &'static [&'static str],
    kept: &'static [&'static str],
) -> Row {
    Row::new(
        name,
        move |sb| {
            sample_scene(sb);
            setup(sb);
        },
        &["calibrate", "scene.toml", "--out", out],
        Expect::Refused {
            code: None,
            needles,
        },
    )
    .not_ours(kept)
}

/// `run --config config.toml` with `[output]` spoiled by `setup`: refused at start, naming
/// the key, before any frame is looked at (the simulated camera would otherwise start it).
fn run_refused(
    name: &'static str,
    setup: impl Fn(&Sandbox) + 'static,
    needles: &'static [&'static str],
    not_ours: &'static [&'static str],
) -> Row {
    Row::new(
        name,
        setup,
        &["run", "--config", "config.toml"],
        Expect::Refused {
            code: None,
            needles,
        },
    )
    .not_ours(not_ours)
}

pub fn rows() -> Vec<Row> {
    let mut rows = vec![
        Row::new(
            "an --out in a folder that does not exist",
            sample_scene,
            &["calibrate", "scene.toml", "--out", "nope/offsets.toml"],
            Expect::Refused {
                code: None,
                needles: &["nope", "does not exist"],
            },
        )
        .after(|sb| match sb.path("nope").exists() {
            false => Ok(()),
            true => Err("the missing folder was created".into()),
        }),
        calibrate_out_refused(
            "an --out that is a FIFO (must not hang either)",
            |sb| mkfifo(&sb.path("fifo")),
            "fifo",
            &["fifo", "a FIFO", NOT_A_FILE],
            &["fifo"],
        ),
        calibrate_out_refused(
            "an --out that is a directory",
            |sb| {
                sb.write("outdir/keep.txt", "a team's file");
            },
            "outdir",
            &["outdir", "a directory", NOT_A_FILE],
            &["outdir"],
        )
        .after(
            |sb| match std::fs::read_to_string(sb.path("outdir/keep.txt")) {
                Ok(t) if t == "a team's file" => Ok(()),
                other => Err(format!("outdir/keep.txt changed: {other:?}")),
            },
        ),
        calibrate_out_refused(
            "an --out that is a link to /dev/null",
            |sb| std::os::unix::fs::symlink("/dev/null", sb.path("null-link")).unwrap(),
            "null-link",
            &[
                "null-link",
                "a link to /dev/null, which is a character device",
                NOT_A_FILE,
            ],
            &["null-link", "/dev/null"],
        ),
        // A link is kept, and the file it names replaced, keeping its mode.
        Row::new(
            "an --out that is a link to a 0600 file in another folder",
            |sb| {
                sample_scene(sb);
                sb.write("framework/offsets.toml", GOOD_OFFSETS);
                let real = sb.path("framework/offsets.toml");
                std::fs::set_permissions(&real, std::fs::Permissions::from_mode(0o600)).unwrap();
                std::os::unix::fs::symlink("framework/offsets.toml", sb.path("link.toml")).unwrap();
            },
            &["calibrate", "scene.toml", "--out", "link.toml"],
            Expect::Succeeds,
        )
        .not_ours(&["link.toml"])
        .after(|sb| {
            new_offsets_at(sb, "framework/offsets.toml")?;
            no_temporaries(sb, "framework")?;
            no_temporaries(sb, ".")?;
            match mode_of(sb, "framework/offsets.toml") {
                0o600 => Ok(()),
                m => Err(format!("the link's file has mode {m:o}, was 600")),
            }
        }),
        Row::new(
            "a 0600 offsets file keeps 0600",
            |sb| {
                sample_scene(sb);
                sb.write("offsets.toml", GOOD_OFFSETS);
                let path = sb.path("offsets.toml");
                std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
            },
            &["calibrate", "scene.toml", "--out", "offsets.toml"],
            Expect::Succeeds,
        )
        .after(|sb| {
            new_offsets_at(sb, "offsets.toml")?;
            match mode_of(sb, "offsets.toml") {
                0o600 => Ok(()),
                m => Err(format!("offsets.toml has mode {m:o}, was 600")),
            }
        }),
        run_refused(
            "run with [output] path a directory",
            |sb| {
                sb.write("outdir/keep.txt", "x");
                config(
                    sb,
                    &format!("[output]\npath = \"{}\"\n", sb.path("outdir").display()),
                );
            },
            &[
                "config.toml:",
                "[output] path",
                "a directory",
                "outdir",
                EXPECTED_A_FILE,
            ],
            &["outdir"],
        ),
        run_refused(
            "run with the history a FIFO (its open would block)",
            |sb| {
                mkfifo(&sb.path("offsets.toml.history"));
                sb.write("offsets.toml", GOOD_OFFSETS);
                config(sb, "");
            },
            &[
                "[output] history",
                "a FIFO",
                "offsets.toml.history",
                EXPECTED_A_FILE,
            ],
            &["offsets.toml.history"],
        )
        .after(good_offsets_kept),
        run_refused(
            "run with the backup a directory",
            |sb| {
                sb.write("offsets.toml.bak/keep.txt", "x");
                sb.write("offsets.toml", GOOD_OFFSETS);
                config(sb, "");
            },
            &[
                "[output] backup",
                "a directory",
                "backup = false",
                EXPECTED_A_FILE,
            ],
            &["offsets.toml.bak"],
        )
        .after(good_offsets_kept),
    ];
    if is_root() {
        rows.push(calibrate_out_refused(
            "an --out that is a character device made with mknod",
            |sb| mknod_null(&sb.path("dev")),
            "dev",
            &["dev", "a character device", NOT_A_FILE],
            &["dev"],
        ));
        // Root may rename over /dev/null itself; it must stay the device.
        rows.push(
            Row::new(
                "an --out of /dev/null, as root",
                sample_scene,
                &["calibrate", "scene.toml", "--out", "/dev/null"],
                Expect::Refused {
                    code: None,
                    needles: &["/dev/null", "a character device", NOT_A_FILE],
                },
            )
            .not_ours(&["/dev/null"]),
        );
        rows.push(run_refused(
            "run with [output] path a character device made with mknod",
            |sb| {
                mknod_null(&sb.path("dev"));
                config(
                    sb,
                    &format!("[output]\npath = \"{}\"\n", sb.path("dev").display()),
                );
            },
            &["[output] path", "a character device", EXPECTED_A_FILE],
            &["dev"],
        ));
    } else {
        eprintln!("not root: the mknod and /dev/null rows of output.rs are skipped");
    }
    rows
}

/// `doctor --config` prints one line per check on stdout by design (and exits 1 when one
/// fails), so the table's one-stderr-line rule does not fit it: this checks its FAIL line.
/// `make` puts something at the output path `out` in a fresh folder.
fn doctor_fails(out: &str, make: fn(&Path), needles: &[&str]) -> Result<(), String> {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().display();
    make(&dir.path().join(out));
    std::fs::write(
        dir.path().join("config.toml"),
        format!(
            "[camera]\nsource = \"sim\"\nsim_socket = \"{root}/frames.sock\"\n\n\
             [trigger]\nsocket_path = \"{root}/trigger.sock\"\n\n\
             [output]\npath = \"{root}/{out}\"\n"
        ),
    )
    .unwrap();
    let started = Instant::now();
    let mut child = Command::new(BIN)
        .current_dir(dir.path())
        .args(["doctor", "--config", "config.toml"])
        .env_remove("RUST_LOG")
        .env("XDG_RUNTIME_DIR", dir.path())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| e.to_string())?;
    while child.try_wait().map_err(|e| e.to_string())?.is_none() {
        if started.elapsed() > HANG_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("doctor with {out} hung past {HANG_LIMIT:?}"));
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let output = child.wait_with_output().map_err(|e| e.to_string())?;
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    let show = format!(
        "doctor with {out}: exit {:?}\nstdout: {stdout}\nstderr: {stderr}",
        output.status.code()
    );
    if output.status.code() != Some(1) || stderr.contains("panicked") {
        return Err(format!("expected exit 1 and no panic: {show}"));
    }
    let fails: Vec<&str> = stdout.lines().filter(|l| l.starts_with("FAIL")).collect();
    match fails.as_slice() {
        [line] if line.chars().count() < MAX_LINE && needles.iter().all(|n| line.contains(n)) => {
            Ok(())
        }
        _ => Err(format!("expected one FAIL line with {needles:?}: {show}")),
    }
}

/// Issue 22 #1, #3: doctor said the output passes; the write then replaced the node or
/// failed after the work.
#[test]
fn doctor_refuses_an_output_that_is_a_directory_or_a_device() {
    let mut failures = Vec::new();
    let dir = |p: &Path| std::fs::create_dir(p).unwrap();
    let needles = ["[output] path", "a directory", "outdir", EXPECTED_A_FILE];
    failures.extend(doctor_fails("outdir", dir, &needles).err());
    let needles = ["[output] path", "a FIFO", EXPECTED_A_FILE];
    failures.extend(doctor_fails("fifo", mkfifo, &needles).err());
    if is_root() {
        let needles = ["[output] path", "a character device", EXPECTED_A_FILE];
        failures.extend(doctor_fails("dev", mknod_null, &needles).err());
    } else {
        eprintln!("not root: doctor's mknod case is skipped");
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}
