//! The daemon's configuration file: the shipped file is the defaults, and each class of
//! mistake (syntax, unknown key, wrong type, bad value, keys that disagree) stops the load
//! with one line naming the file, the line and the key.

use nao_camcal::calibration::Freedom;
use nao_camcal::daemon::config::{load, parse, BodyFit, ConfigError, DaemonConfig};
use nao_camcal::robot::camera::FlipMode;
use nao_camcal::store::OutputFormat;
use std::path::{Path, PathBuf};

const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/config/nao-camcal.toml");

fn path() -> &'static Path {
    Path::new("config/nao-camcal.toml")
}

/// The error of `text`, checked to be one line naming the file.
fn error(text: &str) -> ConfigError {
    let e = parse(text, path()).expect_err(text);
    let message = e.to_string();
    assert!(!message.contains('\n'), "one line: {message}");
    assert!(message.starts_with("config/nao-camcal.toml"), "{message}");
    e
}

fn line_and_key(e: &ConfigError) -> (Option<usize>, &str) {
    match e {
        ConfigError::Invalid { line, key, .. } => (*line, key.as_str()),
        other => panic!("not an Invalid error: {other}"),
    }
}

#[test]
fn the_shipped_file_is_exactly_the_defaults() {
    let text = std::fs::read_to_string(SHIPPED).unwrap();
    let parsed = parse(&text, Path::new(SHIPPED)).unwrap();
    assert_eq!(parsed, DaemonConfig::default());
    // And the file shows every key with a default: a key left out of it would leave the
    // defaults undocumented. Each table's keys are listed in serde's unknown-key message.
    for table in [
        "camera",
        "field",
        "placement",
        "joints",
        "trigger",
        "calibration",
        "gate",
        "output",
        "standalone",
    ] {
        let e = error(&format!("[{table}]\nno_such_key = 1\n"));
        let ConfigError::Invalid { problem, .. } = &e else {
            panic!("{e}")
        };
        let keys = problem
            .split("expected one of ")
            .nth(1)
            .or_else(|| problem.split("expected ").nth(1))
            .unwrap_or_else(|| panic!("{problem}"));
        for key in keys
            .split([',', ' '])
            .filter(|k| !k.is_empty() && *k != "or")
        {
            let shown = format!("\n{key} = ");
            let commented = format!("\n# {key} = ");
            assert!(
                text.contains(&shown) || text.contains(&commented) || key == "controls",
                "[{table}] {key} is not shown in {SHIPPED}"
            );
        }
    }
}

#[test]
fn an_empty_file_is_the_defaults_and_values_are_read() {
    assert_eq!(parse("", path()).unwrap(), DaemonConfig::default());
    let c = parse(
        "[camera]\nwidth = 1280\nheight = 960\nflip = \"driver\"\n[camera.controls]\ngain = 160\n\
         [calibration]\nbody = \"free\"\ntranslation = \"free\"\ncollect_s = 30\n\
         [output]\nformat = \"bhuman\"\nhistory = \"/tmp/h.jsonl\"\n\
         [intrinsics]\nfx = 1200.0\nfy = 1200.0\ncx = 640.0\ncy = 480.0\n",
        path(),
    )
    .unwrap();
    assert_eq!((c.camera.width, c.camera.height), (1280, 960));
    assert_eq!(c.camera.flip, FlipMode::Driver);
    assert_eq!(c.camera.controls.get("gain"), Some(&160));
    assert_eq!(c.calibration.body, BodyFit::Free);
    assert_eq!(c.calibration.translation, Freedom::Free);
    assert_eq!(c.calibration.collect_s, 30.0, "an integer is a number");
    assert_eq!(c.output.format, OutputFormat::Bhuman);
    assert_eq!(c.output.history, Some(PathBuf::from("/tmp/h.jsonl")));
    assert_eq!(c.intrinsics.unwrap().distortion, [0.0; 5]);
}

#[test]
fn a_missing_file_names_it_and_the_fix() {
    let e = load(Path::new("/nonexistent/nao-camcal.toml")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "cannot read config /nonexistent/nao-camcal.toml: No such file or directory \
         (give --config PATH or create it from config/nao-camcal.toml)"
    );
}

#[test]
fn load_reads_the_file_and_names_it_in_errors() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("c.toml");
    std::fs::write(&file, "[gate]\nmax_rms_px = 0.5\n").unwrap();
    assert_eq!(load(&file).unwrap().gate.max_rms_px, 0.5);
    std::fs::write(&file, "[gate]\n\nmax_rms_px = -1.0\n").unwrap();
    assert_eq!(
        load(&file).unwrap_err().to_string(),
        format!(
            "{}:3: [gate] max_rms_px: expected a bound > 0 px, found -1",
            file.display()
        )
    );
}

#[test]
fn a_syntax_error_names_its_line() {
    let e = error("[camera]\nwidth = 640\nheight = \n");
    assert_eq!(line_and_key(&e).0, Some(3), "{e}");
    let e = error("[camera]\nwidth = 640\n[camera]\nfps = 1\n");
    assert_eq!(line_and_key(&e).0, Some(3), "{e}");
    assert!(e.to_string().contains("duplicate key"), "{e}");
}

#[test]
fn an_unknown_key_names_its_line_table_and_the_known_keys() {
    let e = error("# comment\n[camera]\nwidth = 640\nwidht = 640\n");
    assert_eq!(line_and_key(&e), (Some(4), "[camera] widht"));
    let message = e.to_string();
    assert!(
        message.starts_with("config/nao-camcal.toml:4: [camera] widht: unknown key, expected one of source, device, width,"),
        "{message}"
    );
    let e = error("[camra]\nwidth = 640\n");
    assert_eq!(line_and_key(&e), (Some(1), "camra"));
    assert!(
        e.to_string().contains("expected one of camera, intrinsics"),
        "{e}"
    );
    let e = error("[output]\npath = \"/x/o.toml\"\nbakup = false\n");
    assert_eq!(line_and_key(&e), (Some(3), "[output] bakup"));
}

#[test]
fn a_wrong_type_names_its_line_key_and_the_expected_type() {
    let e = error("[camera]\nsource = \"v4l2\"\nwidth = \"640\"\n");
    assert_eq!(
        e.to_string(),
        "config/nao-camcal.toml:3: [camera] width: expected a whole number >= 0, found string \"640\""
    );
    let e = error("[trigger]\ngesture = 1\n");
    assert_eq!(line_and_key(&e), (Some(2), "[trigger] gesture"));
    assert!(
        e.to_string()
            .ends_with("expected true or false, found integer 1"),
        "{e}"
    );
    let e = error("[camera]\nflip = \"upside-down\"\n");
    assert!(
        e.to_string().ends_with(
            "[camera] flip: expected \"software\", \"driver\" or \"none\", found \"upside-down\""
        ),
        "{e}"
    );
    let e = error("\n\n[intrinsics]\nfx = 1.0\nfy = 1.0\ncx = 1.0\ncy = 1.0\ndistortion = [0.1]\n");
    assert_eq!(line_and_key(&e), (Some(8), "[intrinsics] distortion"));
    let e = error("[camera.controls]\ngain = \"high\"\n");
    assert_eq!(line_and_key(&e), (Some(2), "[camera.controls] gain"));
    let e = error("gate = 5\n");
    assert_eq!(line_and_key(&e), (Some(1), "gate"));
    assert!(
        e.to_string().ends_with("expected a table, found integer 5"),
        "{e}"
    );
}

#[test]
fn bad_values_name_their_line_and_key() {
    // (file, line, key, end of the message)
    let cases: &[(&str, usize, &str, &str)] = &[
        (
            "[camera]\nwidth = 800\nheight = 600\n",
            2,
            "[camera] width",
            "expected 640 or 1280, found 800",
        ),
        (
            "[camera]\nwidth = 1280\n",
            1,
            "[camera] height",
            "expected 960 with width 1280, found 480",
        ),
        (
            "[camera]\nfps = 0\n",
            2,
            "[camera] fps",
            "expected 1 to 60, found 0",
        ),
        (
            "[camera]\nbuffers = 1\n",
            2,
            "[camera] buffers",
            "expected 2 to 32, found 1",
        ),
        (
            "[camera]\nstall_timeout_ms = 20\n",
            2,
            "[camera] stall_timeout_ms",
            "found 20",
        ),
        (
            "[camera]\ndevice = \"video0\"\n",
            2,
            "[camera] device",
            "found \"video0\"",
        ),
        (
            "[camera.controls]\nGain = 1\n",
            2,
            "[camera.controls] Gain",
            "like auto_exposure",
        ),
        (
            "[intrinsics]\nfx = 600.0\nfy = 600.0\ncx = 700.0\ncy = 240.0\n",
            4,
            "[intrinsics] cx",
            "found 700",
        ),
        (
            "[intrinsics]\nfx = nan\nfy = 600.0\ncx = 320.0\ncy = 240.0\n",
            2,
            "[intrinsics] fx",
            "found NaN",
        ),
        (
            "[field]\npreset = \"spl2030\"\n",
            2,
            "[field] preset",
            "unknown preset \"spl2030\": expected \"spl2020\" or \"spl2019\"",
        ),
        (
            "[placement]\nx_mm = 6000.0\n",
            2,
            "[placement] x_mm",
            "(-5200 to 5200 mm), found 6000",
        ),
        (
            "[placement]\ny_mm = inf\n",
            2,
            "[placement] y_mm",
            "found inf",
        ),
        (
            "[joints]\nshm_name = \"nao_camcal\"\n",
            2,
            "[joints] shm_name",
            "found \"nao_camcal\"",
        ),
        (
            "[joints]\nshm_name = \"/a/b\"\n",
            2,
            "[joints] shm_name",
            "found \"/a/b\"",
        ),
        (
            "[joints]\nmax_age_ms = 0\n",
            2,
            "[joints] max_age_ms",
            "expected a time above 0 and at most 10000 ms, found 0",
        ),
        (
            "[trigger]\ngesture = false\nsignal = false\nsocket = false\n",
            1,
            "[trigger]",
            "found all false (nothing could start a calibration)",
        ),
        (
            "[calibration]\nmin_views = 0\n",
            2,
            "[calibration] min_views",
            "expected at least 1, found 0",
        ),
        (
            "[calibration]\nmin_views = 4\nmax_views = 3\n",
            3,
            "[calibration] max_views",
            "expected at least min_views (4), found 3",
        ),
        (
            "[calibration]\nmax_views = 1\nbody = \"free\"\n",
            3,
            "[calibration] body",
            "found \"free\"",
        ),
        (
            "[calibration]\nplacement = \"fixed\"\nheading = \"free\"\n",
            3,
            "[calibration] heading",
            "with placement = \"fixed\" (the heading turns the placement), found \"free\"",
        ),
        (
            "[placement]\nsigma_mm = 0.0\n",
            2,
            "[placement] sigma_mm",
            "expected a 1σ above 0 and at most 1000 mm, found 0",
        ),
        (
            "[calibration]\nplacement = \"fixed\"\n[placement]\nsigma_heading_deg = 1.0\n",
            4,
            "[placement] sigma_heading_deg",
            "with [calibration] placement = \"fixed\" (a stated uncertainty is fitted), found one",
        ),
        (
            "[calibration]\nheading = \"fixed\"\n[placement]\nsigma_heading_deg = 1.0\n",
            4,
            "[placement] sigma_heading_deg",
            "with [calibration] heading = \"fixed\" (a stated uncertainty is fitted), found one",
        ),
        (
            "[calibration]\ncollect_s = 0.0\n",
            2,
            "[calibration] collect_s",
            "expected a time above 0 and at most 600 s, found 0",
        ),
        (
            "[gate]\nmax_sigma_rotation_deg = nan\n",
            2,
            "[gate] max_sigma_rotation_deg",
            "found NaN",
        ),
        (
            "[gate]\nmin_points_per_direction = 0\n",
            2,
            "[gate] min_points_per_direction",
            "expected at least 1, found 0",
        ),
        (
            "[gate]\nmin_model_support = 1.5\n",
            2,
            "[gate] min_model_support",
            "expected a share from 0 to 1, found 1.5",
        ),
        (
            "[output]\npath = \"/var/lib/nao-camcal/\"\n",
            2,
            "[output] path",
            "expected a path with a file name, found \"/var/lib/nao-camcal/\"",
        ),
        (
            "[output]\npath = \"/a/o.toml\"\nhistory = \"/a/o.toml\"\n",
            3,
            "[output] history",
            "found the same file",
        ),
    ];
    for (text, line, key, end) in cases {
        let e = error(text);
        assert_eq!(line_and_key(&e), (Some(*line), *key), "{text:?}: {e}");
        let message = e.to_string();
        assert!(message.ends_with(end), "{text:?}: {message}");
        assert!(
            message.starts_with(&format!("config/nao-camcal.toml:{line}: {key}: ")),
            "{message}"
        );
    }
}

#[test]
fn a_rule_broken_by_a_default_is_reported_on_the_table_or_the_key_present() {
    // min_views is the default (1) here; the rule breaks on max_views, which the file has.
    let e = error("[calibration]\n\n\nmax_views = 0\n");
    assert_eq!(line_and_key(&e), (Some(4), "[calibration] max_views"));
    // height is absent: the line is the one that opens its table, here a dotted key.
    let e = error("\ncamera.width = 1280\n");
    assert_eq!(line_and_key(&e), (Some(2), "[camera] height"));
}

#[test]
fn standalone_poses_and_drive_are_bounded_to_what_a_head_can_do_safely() {
    let c = parse(
        "[joints]\nsource = \"lola\"\nlola_socket = \"/tmp/x\"\n\
         [standalone]\nyaws_deg = [-30.0, 30.0]\npitches_deg = [5.0, 18.0]\n",
        path(),
    )
    .unwrap();
    assert_eq!(
        c.standalone.poses(),
        vec![[-30.0, 5.0], [30.0, 5.0], [30.0, 18.0], [-30.0, 18.0]]
    );
    for (text, key, words) in [
        ("yaws_deg = [-70.0]", "yaws_deg", "within ±60°, found -70"),
        (
            "yaws_deg = []",
            "yaws_deg",
            "expected 1 to 10 angles, found 0",
        ),
        (
            "pitches_deg = [10.0, 25.0]",
            "pitches_deg",
            "from -20° to 20° at head yaw 40°",
        ),
        (
            "head_stiffness = 0.9",
            "head_stiffness",
            "a hand must overrule the head",
        ),
        ("head_stiffness = 0.0", "head_stiffness", "above 0"),
        ("head_speed_deg_s = 400.0", "head_speed_deg_s", "5 to 120"),
        ("watchdog_ms = 50", "watchdog_ms", "at least 100 ms"),
        ("reach_ms = 0", "reach_ms", "above 0"),
        ("ramp_ms = 20", "ramp_ms", "at least 100 ms"),
    ] {
        let e = error(&format!("[standalone]\n{text}\n"));
        assert_eq!(
            line_and_key(&e),
            (Some(2), format!("[standalone] {key}").as_str())
        );
        assert!(e.to_string().contains(words), "{text}: {e}");
    }
    // The poses must give the views: checked with source = "lola" only.
    let many = "[standalone]\nyaws_deg = [-40.0, -30.0, -20.0, -10.0, 0.0, 10.0]\n";
    assert!(parse(many, path()).is_ok());
    let e = error(&format!("[joints]\nsource = \"lola\"\n{many}"));
    assert!(
        e.to_string()
            .contains("to max_views = 10 poses (yaws × pitches: one view each), found 12"),
        "{e}"
    );
    let e = error("[joints]\nsource = \"lola\"\n[calibration]\nmin_views = 3\n[standalone]\nyaws_deg = [0.0]\npitches_deg = [10.0]\n");
    assert!(
        e.to_string().contains("from [calibration] min_views = 3"),
        "{e}"
    );
    let e = error("[output]\nformat = \"hulks\"\npath = \"/tmp/offsets.json\"\n");
    assert_eq!(line_and_key(&e).1, "[output] path");
    assert!(e.to_string().contains("head.<head id>.json"), "{e}");
}
