//! The offsets store on a real file system: files, backups and history after writes, nothing
//! changed after failed writes, B-Human's format read back by an independent parser, and
//! writers killed with SIGKILL at random moments never leaving a torn offsets file (in each
//! format).

use nao_camcal::calibration::{BodyCorrection, Calibration, OffsetSigma, Quality};
use nao_camcal::geometry::Offset;
use nao_camcal::store::{
    self, bhuman::upper_correction_deg, naoth, CalibrationRecord, HulksParameters, NaothOffsets,
    StoreError, WriteStep,
};
use nao_camcal::store::{OutputConfig, OutputFormat};
use std::collections::BTreeMap;
use std::fs;
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

fn calibration(offset: Offset, points: usize) -> Calibration {
    let sigma = OffsetSigma {
        yaw_deg: 0.02,
        pitch_deg: 0.01,
        roll_deg: 0.03,
        translation_mm: [0.0; 3],
    };
    Calibration {
        offset,
        sigma,
        sigma_frames: sigma,
        placement_height_mm: None,
        placement_mm: Some([12.0, -3.0]),
        placement_sigma_mm: Some([2.0, 2.5]),
        placement_heading_deg: Some(-4.5),
        placement_heading_sigma_deg: Some(0.25),
        body: None,
        quality: Quality {
            reprojection_rms_px: 0.31,
            points,
            views_used: 3,
        },
        views: Vec::new(),
    }
}

fn record(yaw_deg: f64, body: Option<BodyCorrection>) -> CalibrationRecord {
    CalibrationRecord {
        calibration: Calibration {
            body,
            ..calibration(
                Offset {
                    yaw_deg,
                    pitch_deg: -1.2,
                    roll_deg: 0.3,
                    ..Offset::ZERO
                },
                48,
            )
        },
        head_id: Some("HEAD-7".into()),
        body_id: None,
        at: UNIX_EPOCH + Duration::from_secs(1_752_485_412),
        source: "/dev/video-top".into(),
    }
}

fn output(dir: &Path, format: OutputFormat) -> OutputConfig {
    // HULKs reads only the file of the robot's own head.
    let name = match format {
        OutputFormat::Hulks => "head.HEAD-7.json",
        _ => "offsets",
    };
    OutputConfig {
        path: dir.join(name),
        format,
        backup: true,
        history: None,
    }
}

fn history_lines(path: &Path) -> Vec<String> {
    match fs::read_to_string(path) {
        Ok(text) => text.lines().map(str::to_string).collect(),
        Err(_) => Vec::new(),
    }
}

fn temporaries(dir: &Path) -> Vec<String> {
    fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect()
}

fn toml_of(path: &Path) -> toml::Table {
    toml::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn the_cli_write_replaces_the_file_and_leaves_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("offsets.toml");
    let c = |yaw_deg| {
        calibration(
            Offset {
                yaw_deg,
                ..Offset::ZERO
            },
            48,
        )
    };
    store::write_offsets(&path, &c(0.9), Path::new("scene.toml"), UNIX_EPOCH).unwrap();
    let parsed = toml_of(&path);
    assert_eq!(parsed["offsets"]["yaw_deg"].as_float(), Some(0.9));
    assert_eq!(parsed["sigma"]["pitch_deg"].as_float(), Some(0.01));
    assert_eq!(parsed["quality"]["points"].as_integer(), Some(48));
    assert_eq!(parsed["source"].as_str(), Some("scene.toml"));
    assert_eq!(
        parsed["calibrated_at"].as_str(),
        Some("1970-01-01T00:00:00Z")
    );
    assert_eq!(parsed["placement"]["sigma_mm"][1].as_float(), Some(2.5));
    assert_eq!(parsed["placement"]["heading_deg"].as_float(), Some(-4.5));
    assert_eq!(
        parsed["placement"]["sigma_heading_deg"].as_float(),
        Some(0.25)
    );
    assert!(parsed.get("head_id").is_none() && parsed.get("body").is_none());
    store::write_offsets(&path, &c(-0.4), Path::new("scene.toml"), UNIX_EPOCH).unwrap();
    assert_eq!(toml_of(&path)["offsets"]["yaw_deg"].as_float(), Some(-0.4));
    assert!(temporaries(dir.path()).is_empty());
    assert!(
        !store::backup_path(&path).exists(),
        "the CLI keeps no backup"
    );
}

#[test]
fn a_write_creates_the_file_keeps_the_previous_as_backup_and_appends_history() {
    let dir = tempfile::tempdir().unwrap();
    let out = output(dir.path(), OutputFormat::Toml);
    let body = BodyCorrection {
        roll_deg: 0.2,
        pitch_deg: -0.4,
        sigma_roll_deg: 0.05,
        sigma_pitch_deg: 0.06,
    };
    let first = store::write_calibration(&out, &record(0.9, None)).unwrap();
    assert_eq!(first.offsets, out.path);
    assert_eq!(first.backup, None, "nothing to back up yet");
    assert_eq!(first.history, dir.path().join("offsets.history"));
    let second = store::write_calibration(&out, &record(-0.5, Some(body))).unwrap();
    assert_eq!(second.backup, Some(dir.path().join("offsets.bak")));

    let now = toml_of(&out.path);
    assert_eq!(now["offsets"]["yaw_deg"].as_float(), Some(-0.5));
    assert_eq!(now["calibrated_at"].as_str(), Some("2025-07-14T09:30:12Z"));
    assert_eq!(now["source"].as_str(), Some("/dev/video-top"));
    assert_eq!(now["head_id"].as_str(), Some("HEAD-7"));
    assert!(now.get("body_id").is_none(), "unknown ids are left out");
    assert_eq!(now["body"]["pitch_deg"].as_float(), Some(-0.4));
    assert_eq!(now["body"]["sigma_pitch_deg"].as_float(), Some(0.06));
    let before = toml_of(&dir.path().join("offsets.bak"));
    assert_eq!(before["offsets"]["yaw_deg"].as_float(), Some(0.9));
    assert!(before.get("body").is_none());

    let lines = history_lines(&second.history);
    assert_eq!(lines.len(), 2, "{lines:?}");
    let entries: Vec<serde_json::Value> = lines
        .iter()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(entries[0]["offsets"]["yaw_deg"], 0.9);
    assert_eq!(entries[1]["offsets"]["yaw_deg"], -0.5);
    let e = &entries[1];
    // Issue 22 #15: each line names its file's bytes, and says the file got in place.
    assert_eq!(e["state"], "written");
    assert_eq!(
        e["sha256"],
        store::sha256_hex(&fs::read(&out.path).unwrap())
    );
    assert_eq!(e["time"], "2025-07-14T09:30:12Z");
    assert_eq!(e["head_id"], "HEAD-7");
    assert!(e["body_id"].is_null());
    assert_eq!(e["format"], "toml");
    assert_eq!(e["file"], out.path.display().to_string());
    assert_eq!(e["sigma"]["roll_deg"], 0.03);
    assert_eq!(e["quality"]["reprojection_rms_px"], 0.31);
    assert_eq!(e["quality"]["points"], 48);
    assert_eq!(e["quality"]["views_used"], 3);
    assert_eq!(e["body"]["sigma_roll_deg"], 0.05);
    assert_eq!(e["placement"]["correction_mm"][0], 12.0);
    assert!(temporaries(dir.path()).is_empty());
}

#[test]
fn backups_off_and_a_configured_history() {
    let dir = tempfile::tempdir().unwrap();
    let out = OutputConfig {
        backup: false,
        history: Some(dir.path().join("log").join("calibrations.jsonl")),
        ..output(dir.path(), OutputFormat::Toml)
    };
    fs::create_dir(dir.path().join("log")).unwrap();
    store::write_calibration(&out, &record(0.1, None)).unwrap();
    let w = store::write_calibration(&out, &record(0.2, None)).unwrap();
    assert_eq!(w.backup, None);
    assert!(!dir.path().join("offsets.bak").exists());
    assert_eq!(history_lines(out.history.as_ref().unwrap()).len(), 2);
}

#[test]
fn a_history_line_torn_by_a_crash_does_not_swallow_the_next() {
    let dir = tempfile::tempdir().unwrap();
    let out = output(dir.path(), OutputFormat::Toml);
    let history = store::history_path(&out);
    fs::write(&history, "{\"time\":\"2025-07-1").unwrap();
    store::write_calibration(&out, &record(0.7, None)).unwrap();
    let lines = history_lines(&history);
    assert_eq!(lines.len(), 2);
    let last: serde_json::Value = serde_json::from_str(&lines[1]).unwrap();
    assert_eq!(last["offsets"]["yaw_deg"], 0.7);
}

#[test]
fn failed_writes_leave_the_old_file_untouched_and_write_no_history() {
    let dir = tempfile::tempdir().unwrap();
    let out = output(dir.path(), OutputFormat::Toml);
    store::write_calibration(&out, &record(0.9, None)).unwrap();
    let snapshot = || -> BTreeMap<String, Vec<u8>> {
        fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap())
            .filter(|e| e.file_type().unwrap().is_file())
            .map(|e| {
                (
                    e.file_name().to_string_lossy().into_owned(),
                    fs::read(e.path()).unwrap(),
                )
            })
            .collect()
    };
    let before = snapshot();

    // The history's directory is missing: refused before the offsets are touched.
    let no_history_dir = OutputConfig {
        history: Some(dir.path().join("missing").join("h.jsonl")),
        ..out.clone()
    };
    let e = store::write_calibration(&no_history_dir, &record(5.0, None))
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("cannot write offsets: the history "), "{e}");
    assert!(
        e.ends_with("missing does not exist: create it, or set [output] history"),
        "{e}"
    );
    assert_eq!(snapshot(), before);

    // A directory in the backup's way: refused before anything is written (issue 22 #3:
    // it was found only when the old file was already being copied).
    fs::create_dir(dir.path().join("offsets.bak")).unwrap();
    fs::write(dir.path().join("offsets.bak").join("x"), "").unwrap();
    let e = store::write_calibration(&out, &record(5.0, None))
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        format!(
            "cannot write offsets: the backup {}/offsets.bak is a directory, not a regular \
             file: move it away, or set [output] backup = false",
            dir.path().display()
        )
    );
    assert_eq!(snapshot(), before);
    assert!(temporaries(dir.path()).is_empty());
    fs::remove_dir_all(dir.path().join("offsets.bak")).unwrap();

    // The offsets' directory is missing.
    let elsewhere = OutputConfig {
        path: dir.path().join("gone").join("offsets"),
        history: None,
        ..out.clone()
    };
    let e = store::write_calibration(&elsewhere, &record(5.0, None)).unwrap_err();
    assert!(matches!(e, StoreError::NoDirectory { .. }), "{e}");
    assert!(!dir.path().join("gone").exists());
    assert_eq!(snapshot(), before);

    // Directory not writable: only meaningful without root (root ignores permissions).
    use std::os::unix::fs::PermissionsExt;
    fs::set_permissions(dir.path(), fs::Permissions::from_mode(0o555)).unwrap();
    let privileged = fs::write(dir.path().join("probe"), "").is_ok();
    let result = store::write_calibration(&out, &record(5.0, None));
    fs::set_permissions(dir.path(), fs::Permissions::from_mode(0o755)).unwrap();
    if privileged {
        let _ = fs::remove_file(dir.path().join("probe"));
    } else {
        let e = result.unwrap_err().to_string();
        assert!(e.contains("creating the temporary file"), "{e}");
        assert_eq!(snapshot(), before);
    }
}

/// B-Human's config syntax, read independently of the store: `name = value;` where a value
/// is `{ ... }` or a token; flattened to dotted paths.
fn bhuman_entries(text: &str) -> BTreeMap<String, String> {
    let compact: String = text.chars().filter(|c| !c.is_whitespace()).collect();
    let mut entries = BTreeMap::new();
    let mut path: Vec<String> = Vec::new();
    let mut rest = compact.as_str();
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("};") {
            path.pop().expect("balanced braces");
            rest = r;
            continue;
        }
        let (name, r) = rest.split_once('=').expect("name = value");
        if let Some(r) = r.strip_prefix('{') {
            path.push(name.to_string());
            rest = r;
        } else {
            let (value, r) = r.split_once(';').expect("value;");
            let key = path
                .iter()
                .chain([&name.to_string()])
                .cloned()
                .collect::<Vec<_>>()
                .join(".");
            entries.insert(key, value.to_string());
            rest = r;
        }
    }
    assert!(path.is_empty(), "unclosed record in {text}");
    entries
}

fn degrees(value: &str) -> f64 {
    value
        .strip_suffix("deg")
        .expect("angles in deg")
        .parse()
        .unwrap()
}

#[test]
fn the_bhuman_file_holds_the_offset_keeps_the_lower_camera_and_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let mut out = output(dir.path(), OutputFormat::Bhuman);
    out.path = dir.path().join("cameraCalibration.cfg");
    fs::write(
        &out.path,
        "cameraRotationCorrections = {\n  upper = {x = 0deg; y = -3.5deg; z = 0deg;};\n  \
         lower = {x = 0.6707deg; y = -3.08001deg; z = 0.25deg;};\n};\n\
         bodyRotationCorrection = {x = 0.1deg; y = 0.2deg;};\n",
    )
    .unwrap();
    let body = BodyCorrection {
        roll_deg: 0.35,
        pitch_deg: -0.45,
        sigma_roll_deg: 0.1,
        sigma_pitch_deg: 0.1,
    };
    let r = record(0.9, Some(body));
    let written = store::write_calibration(&out, &r).unwrap();
    let text = fs::read_to_string(&out.path).unwrap();
    let e = bhuman_entries(&text);
    let keys: Vec<&str> = e.keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        [
            "bodyRotationCorrection.x",
            "bodyRotationCorrection.y",
            "cameraRotationCorrections.lower.x",
            "cameraRotationCorrections.lower.y",
            "cameraRotationCorrections.lower.z",
            "cameraRotationCorrections.upper.x",
            "cameraRotationCorrections.upper.y",
            "cameraRotationCorrections.upper.z",
        ]
    );
    let expected = upper_correction_deg(&r.calibration.offset);
    for (axis, want) in ["x", "y", "z"].iter().zip(expected) {
        let got = degrees(&e[&format!("cameraRotationCorrections.upper.{axis}")]);
        assert!((got - want).abs() <= 5e-7, "upper {axis}: {got} vs {want}");
    }
    // Small angles: x ≈ roll, y ≈ pitch, z ≈ yaw.
    assert!((degrees(&e["cameraRotationCorrections.upper.y"]) - (-1.2)).abs() < 0.01);
    assert_eq!(e["cameraRotationCorrections.lower.x"], "0.6707deg");
    assert_eq!(e["cameraRotationCorrections.lower.y"], "-3.08001deg");
    assert_eq!(e["cameraRotationCorrections.lower.z"], "0.25deg");
    assert_eq!(e["bodyRotationCorrection.x"], "0.35deg");
    assert_eq!(e["bodyRotationCorrection.y"], "-0.45deg");
    // The previous file is the backup, word for word; the history has the full record.
    assert!(fs::read_to_string(written.backup.unwrap())
        .unwrap()
        .contains("upper = {x = 0deg; y = -3.5deg"));
    let line: serde_json::Value =
        serde_json::from_str(&history_lines(&written.history)[0]).unwrap();
    assert_eq!(line["format"], "bhuman");
    assert_eq!(line["offsets"]["yaw_deg"], 0.9);

    // Without a fitted body the body entry is zero (the offset was measured without one).
    store::write_calibration(&out, &record(0.9, None)).unwrap();
    let e = bhuman_entries(&fs::read_to_string(&out.path).unwrap());
    assert_eq!(e["bodyRotationCorrection.x"], "0deg");
    assert_eq!(e["cameraRotationCorrections.lower.y"], "-3.08001deg");
}

#[test]
fn an_unreadable_bhuman_file_is_not_replaced() {
    let dir = tempfile::tempdir().unwrap();
    let out = output(dir.path(), OutputFormat::Bhuman);
    fs::write(&out.path, "cameraRotationCorrections = {\n").unwrap();
    let e = store::write_calibration(&out, &record(0.9, None))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(
            "the existing file's entries cannot be read (line 1: expected '}' before the end)"
        ),
        "{e}"
    );
    assert!(
        e.ends_with("fix it or move it away to start from zero"),
        "{e}"
    );
    assert_eq!(
        fs::read_to_string(&out.path).unwrap(),
        "cameraRotationCorrections = {\n"
    );
    assert!(!store::history_path(&out).exists());
}

/// Issue 22 #2: `1e308rad` was read as an infinite angle and written back as `infdeg`, which
/// every later calibration then refused to read. Now the file is refused, with its line.
#[test]
fn a_bhuman_file_with_an_angle_beyond_any_correction_is_refused_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = output(dir.path(), OutputFormat::Bhuman);
    let text = "cameraRotationCorrections = {\n  upper = {x = 0deg; y = 0deg; z = 0deg;};\n  \
                lower = {x = 1e308rad; y = -2.5deg; z = 0deg;};\n};\n\
                bodyRotationCorrection = {x = 0deg; y = 0deg;};\n";
    fs::write(&out.path, text).unwrap();
    let e = store::write_calibration(&out, &record(0.9, None))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(
            "(line 3: cameraRotationCorrections.lower.x = 1e308rad: expected a finite angle \
             within ±180deg, like 1.5deg); fix it or move it away"
        ),
        "{e}"
    );
    assert!(e.chars().count() < 300, "{e}");
    assert_eq!(fs::read_to_string(&out.path).unwrap(), text);
    assert!(!store::history_path(&out).exists());
}

// --- SIGKILL during writes -------------------------------------------------------------

const CHILD_DIR: &str = "NAO_CAMCAL_STORE_CHILD_DIR";
const CHILD_FORMAT: &str = "NAO_CAMCAL_STORE_CHILD_FORMAT";
const CHILD_START: &str = "NAO_CAMCAL_STORE_CHILD_START";
/// Each child numbers its records from its own start, this far apart.
const PER_CHILD: u64 = 1_000_000;

fn looped_record(seq: u64, format: OutputFormat) -> CalibrationRecord {
    match format {
        // yaw, points and source all carry the sequence number: a mixed file shows.
        OutputFormat::Toml => CalibrationRecord {
            calibration: calibration(
                Offset {
                    yaw_deg: seq as f64,
                    ..Offset::ZERO
                },
                seq as usize,
            ),
            head_id: None,
            body_id: None,
            at: SystemTime::now(),
            source: format!("loop {seq}"),
        },
        // upper roll and body roll carry it.
        OutputFormat::Bhuman | OutputFormat::Hulks | OutputFormat::Naoth => {
            let r = (seq % 5000) as f64 * 0.001;
            CalibrationRecord {
                calibration: Calibration {
                    body: Some(BodyCorrection {
                        roll_deg: r,
                        pitch_deg: -r,
                        sigma_roll_deg: 0.0,
                        sigma_pitch_deg: 0.0,
                    }),
                    ..calibration(
                        Offset {
                            roll_deg: r,
                            ..Offset::ZERO
                        },
                        1,
                    )
                },
                head_id: Some("HEAD-7".into()),
                body_id: None,
                at: SystemTime::now(),
                source: "loop".into(),
            }
        }
    }
}

/// Not a test by itself: the writer that [`killed_writers_never_leave_a_torn_file`] starts
/// as a child process and kills. Without its environment it returns at once.
#[test]
#[ignore = "run as a child process by the SIGKILL tests"]
fn child_writes_in_a_loop() {
    let Ok(dir) = std::env::var(CHILD_DIR) else {
        return;
    };
    let format = format_named(&std::env::var(CHILD_FORMAT).unwrap());
    let start: u64 = std::env::var(CHILD_START).unwrap().parse().unwrap();
    let out = output(Path::new(&dir), format);
    for seq in start.. {
        store::write_calibration(&out, &looped_record(seq, format)).unwrap();
    }
}

const FORMATS: [OutputFormat; 4] = [
    OutputFormat::Toml,
    OutputFormat::Bhuman,
    OutputFormat::Hulks,
    OutputFormat::Naoth,
];

fn format_named(name: &str) -> OutputFormat {
    FORMATS
        .into_iter()
        .find(|f| f.name() == name)
        .unwrap_or_else(|| panic!("no format {name}"))
}

/// A team's file already in place before the first write: what must be kept.
fn seed_team_file(out: &OutputConfig) {
    let text = match out.format {
        OutputFormat::Toml => return,
        OutputFormat::Bhuman => {
            "cameraRotationCorrections = {\n  upper = {x = 0deg; y = 0deg; z = 0deg;};\n  \
             lower = {x = 1.25deg; y = -2.5deg; z = 0deg;};\n};\n\
             bodyRotationCorrection = {x = 0deg; y = 0deg;};\n"
        }
        OutputFormat::Hulks => {
            "{\"camera_matrix_parameters\": {\"vision_top\": {\"extrinsic_rotations\": [0, 0, 0]}},\
             \"player_number\": \"One\"}\n"
        }
        OutputFormat::Naoth => {
            "[CameraMatrixOffset]\nbody_rot.x=0\ncam_rotnaoth::CameraInfo::Bottom.y=-0.044533\n\
             cam_rotnaoth::CameraInfo::Top.x=0\n"
        }
    };
    fs::write(&out.path, text).unwrap();
}

/// The sequence number of a whole offsets file; panics on a torn or mixed one.
fn sequence_of(path: &Path, format: OutputFormat) -> Option<u64> {
    let text = fs::read_to_string(path).ok()?;
    match format {
        OutputFormat::Toml => {
            let t: toml::Table =
                toml::from_str(&text).unwrap_or_else(|e| panic!("torn file: {e}\n{text}"));
            let yaw = t["offsets"]["yaw_deg"].as_float().expect("yaw");
            let points = t["quality"]["points"].as_integer().expect("points");
            let source = t["source"].as_str().expect("source");
            assert!(t["sigma"]["roll_deg"].as_float().is_some(), "{text}");
            assert_eq!(source, format!("loop {points}"), "{text}");
            assert_eq!(yaw, points as f64, "{text}");
            Some(points as u64)
        }
        OutputFormat::Bhuman => {
            let e = bhuman_entries(&text);
            assert_eq!(e.len(), 8, "{text}");
            let upper = degrees(&e["cameraRotationCorrections.upper.x"]);
            assert_eq!(degrees(&e["bodyRotationCorrection.x"]), upper, "{text}");
            assert_eq!(degrees(&e["bodyRotationCorrection.y"]), -upper, "{text}");
            assert_eq!(
                e["cameraRotationCorrections.lower.x"], "1.25deg",
                "lower kept: {text}"
            );
            assert_eq!(
                e["cameraRotationCorrections.lower.y"], "-2.5deg",
                "lower kept: {text}"
            );
            Some((upper * 1000.0).round() as u64)
        }
        // A pure roll is HULKs' -z; the body is not in their file.
        OutputFormat::Hulks => {
            let file =
                HulksParameters::parse(&text).unwrap_or_else(|e| panic!("torn file: {e}\n{text}"));
            let v: serde_json::Value = serde_json::from_str(&text).unwrap();
            assert_eq!(v["player_number"], "One", "kept: {text}");
            let [x, y, z] = file.top_rotations_deg().expect("the top camera's angles");
            assert!(x.abs() < 1e-12 && y.abs() < 1e-12, "{text}");
            Some((-z * 1000.0).round() as u64)
        }
        // A pure roll is NaoTH's x, and the body's x the same angle.
        OutputFormat::Naoth => {
            let file =
                NaothOffsets::parse(&text).unwrap_or_else(|e| panic!("torn file: {e}\n{text}"));
            let rad = |k: &str| -> f64 { file.value(k).expect(k).parse().unwrap() };
            let roll = rad(naoth::TOP_KEYS[0]).to_degrees();
            assert!(
                (rad(naoth::BODY_KEYS[0]).to_degrees() - roll).abs() < 1e-9,
                "{text}"
            );
            assert_eq!(
                file.value("cam_rotnaoth::CameraInfo::Bottom.y"),
                Some("-0.044533"),
                "bottom kept: {text}"
            );
            Some((roll * 1000.0).round() as u64)
        }
    }
}

/// A small deterministic generator for the kill moments (xorshift64).
struct Moments(u64);

impl Moments {
    fn next_us(&mut self, below: u64) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0 % below
    }
}

fn kill_writers_repeatedly(format: OutputFormat, kills: u64) {
    let dir = tempfile::tempdir().unwrap();
    let out = output(dir.path(), format);
    let history = store::history_path(&out);
    seed_team_file(&out);
    if out.format != OutputFormat::Toml {
        // Through one write, so that the file a child may be killed before replacing has
        // its history line like every later one.
        store::write_calibration(&out, &looped_record(0, format)).unwrap();
    }
    let mut moments = Moments(0x9e37_79b9_7f4a_7c15);
    let mut previous = sequence_of(&out.path, format);
    let exe = std::env::current_exe().unwrap();
    for round in 0..kills {
        let start = (round + 1) * PER_CHILD;
        let lines_before = history_lines(&history).len();
        let mut child = Command::new(&exe)
            .arg(crate::harness_name(
                module_path!(),
                "child_writes_in_a_loop",
            ))
            .args(["--exact", "--ignored", "--test-threads=1"])
            .env(CHILD_DIR, dir.path())
            .env(CHILD_FORMAT, format.name())
            .env(CHILD_START, start.to_string())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // Wait until the child has written once, so that it is in its loop; then kill it
        // at a random moment of the next few milliseconds, i.e. somewhere in a write.
        let deadline = Instant::now() + Duration::from_secs(60);
        while history_lines(&history).len() <= lines_before {
            assert!(
                child.try_wait().unwrap().is_none(),
                "the child writer exited"
            );
            assert!(Instant::now() < deadline, "the child writer wrote nothing");
            std::thread::sleep(Duration::from_micros(200));
        }
        std::thread::sleep(Duration::from_micros(moments.next_us(4000)));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();

        let Some(now) = sequence_of(&out.path, format) else {
            // Killed inside the first write ever, after its pending line and before its
            // rename: there was no file, and there is none now.
            assert!(
                previous.is_none(),
                "round {round}: the offsets file vanished"
            );
            continue;
        };
        if format == OutputFormat::Toml {
            let old = previous == Some(now);
            let new = (start..start + PER_CHILD).contains(&now);
            assert!(
                old || new,
                "round {round}: {now} is neither the old {previous:?} nor this child's"
            );
            if let Some(backup) = sequence_of(&store::backup_path(&out.path), format) {
                assert!(
                    backup <= now,
                    "round {round}: backup {backup} newer than {now}"
                );
            }
        } else {
            sequence_of(&store::backup_path(&out.path), format);
        }
        file_has_its_line(&out).unwrap_or_else(|e| panic!("round {round}: {e}"));
        previous = Some(now);
    }
    // Killed writers may leave temporaries and at most one torn history line each; the
    // next write removes the temporaries, and every other history line reads.
    let lines = history_lines(&history);
    let torn = lines
        .iter()
        .filter(|l| serde_json::from_str::<serde_json::Value>(l).is_err())
        .count();
    assert!(
        torn as u64 <= kills,
        "{torn} torn history lines after {kills} kills"
    );
    store::write_calibration(&out, &looped_record(0, format)).unwrap();
    assert!(
        temporaries(dir.path()).is_empty(),
        "{:?}",
        temporaries(dir.path())
    );
    assert_eq!(sequence_of(&out.path, format), Some(0));
}

#[test]
fn killed_writers_never_leave_a_torn_file() {
    kill_writers_repeatedly(OutputFormat::Toml, 50);
}

#[test]
fn killed_bhuman_writers_never_leave_a_torn_file_nor_lose_the_lower_camera() {
    kill_writers_repeatedly(OutputFormat::Bhuman, 25);
}

#[test]
fn killed_hulks_and_naoth_writers_never_leave_a_torn_file_nor_lose_other_keys() {
    kill_writers_repeatedly(OutputFormat::Hulks, 10);
    kill_writers_repeatedly(OutputFormat::Naoth, 10);
}

/// Issue 22 #15: the offsets file on disk has a history line with its SHA-256 (what
/// `sha256sum` prints) that is not aborted.
fn file_has_its_line(out: &OutputConfig) -> Result<(), String> {
    let digest = store::sha256_hex(&fs::read(&out.path).map_err(|e| e.to_string())?);
    let lines = history_lines(&store::history_path(out));
    // The newest line with the file's bytes describes it: the same bytes may have been
    // written before by a writer killed before its rename (that line aborted).
    let line = lines
        .iter()
        .rev()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find(|v| v["sha256"] == digest.as_str());
    match line {
        Some(v) if v["state"] != "aborted" => Ok(()),
        Some(_) => Err(format!(
            "the file on disk has only an aborted line: {lines:?}"
        )),
        None => Err(format!(
            "the file on disk ({digest}) has no history line: {lines:?}"
        )),
    }
}

fn states(out: &OutputConfig) -> Vec<String> {
    history_lines(&store::history_path(out))
        .iter()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            v["state"].as_str().unwrap().to_string()
        })
        .collect()
}

const CHILD_STEP: &str = "NAO_CAMCAL_STORE_CHILD_STEP";
const STOPPED: &str = "nao-camcal store child: stopped, kill me";

fn step_named(name: &str) -> WriteStep {
    match name {
        "pending" => WriteStep::Pending,
        "backed-up" => WriteStep::BackedUp,
        "replaced" => WriteStep::Replaced,
        _ => WriteStep::Settled,
    }
}

/// Not a test by itself: the writer that
/// [`a_writer_killed_at_each_step_leaves_no_calibration_without_its_line`] starts, which
/// stops after the step it is told and waits there to be killed.
#[test]
#[ignore = "run as a child process by the SIGKILL tests"]
fn child_stops_after_a_step() {
    let Ok(dir) = std::env::var(CHILD_DIR) else {
        return;
    };
    let format = format_named(&std::env::var(CHILD_FORMAT).unwrap());
    let step = step_named(&std::env::var(CHILD_STEP).unwrap());
    let out = output(Path::new(&dir), format);
    let _ = store::write_calibration_observed(&out, &record(2.0, None), |s| {
        if s == step {
            println!("{STOPPED}");
            std::io::stdout().flush().unwrap();
            loop {
                std::thread::sleep(Duration::from_secs(1));
            }
        }
    });
}

/// Issue 22 #15: a writer killed (SIGKILL, a real child process) right after each step of a
/// write, e.g. after the offsets' rename and before its history line is settled, never
/// leaves a calibration on disk without its history line; the next write settles the
/// killed one's line by what is on disk (written if its file got in place, else aborted).
#[test]
fn a_writer_killed_at_each_step_leaves_no_calibration_without_its_line() {
    let exe = std::env::current_exe().unwrap();
    for format in FORMATS {
        for (step, then) in [
            ("pending", "aborted"),
            ("backed-up", "aborted"),
            ("replaced", "written"),
            ("settled", "written"),
        ] {
            let dir = tempfile::tempdir().unwrap();
            let out = output(dir.path(), format);
            store::write_calibration(&out, &record(1.0, None)).unwrap();
            let mut child = Command::new(&exe)
                .arg(crate::harness_name(
                    module_path!(),
                    "child_stops_after_a_step",
                ))
                .args(["--exact", "--ignored", "--nocapture"])
                .env(CHILD_DIR, dir.path())
                .env(CHILD_FORMAT, format.name())
                .env(CHILD_STEP, step)
                .stdout(Stdio::piped())
                .stderr(Stdio::null())
                .spawn()
                .unwrap();
            let stdout = BufReader::new(child.stdout.take().unwrap());
            let stopped = stdout.lines().any(|l| l.is_ok_and(|l| l == STOPPED));
            child.kill().unwrap(); // SIGKILL
            child.wait().unwrap();
            assert!(
                stopped,
                "{format:?} {step}: the child never reached the step"
            );

            let case = format!("{format:?} killed after {step}");
            file_has_its_line(&out).unwrap_or_else(|e| panic!("{case}: {e}"));
            let last = if step == "settled" {
                "written"
            } else {
                "pending"
            };
            assert_eq!(states(&out), ["written", last], "{case}");
            if step_named(step) != WriteStep::Settled {
                assert!(temporaries(dir.path()).len() <= 1, "{case}");
            }
            store::write_calibration(&out, &record(3.0, None)).unwrap();
            assert_eq!(states(&out), ["written", then, "written"], "{case}");
            file_has_its_line(&out).unwrap_or_else(|e| panic!("{case}: {e}"));
            assert!(temporaries(dir.path()).is_empty(), "{case}");
        }
    }
}
