//! The `calibrate` command's front door, run as a person at a tournament would: every bad
//! input gives a non-zero exit, exactly one `error:` line on stderr naming the problem, a
//! parsable `{"error": ...}` with `--json`, no panic, and an existing offsets file left
//! byte-identical.

use image::{GrayImage, Luma, Rgb, RgbImage};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_nao-camcal");

const SCENE: &str = r#"# a scene of one view
[camera]
width = 640
height = 480
fx = 608.0
fy = 609.6
cx = 320.0
cy = 240.0
distortion = [0.0, 0.0, 0.0, 0.0, 0.0]

[field]
preset = "spl2020"

[[view]]
image = "frame.png"
[view.pose]
x_mm = -1500.0
y_mm = 0.0
z_mm = 480.0
yaw_deg = 180.0
pitch_deg = 20.0
roll_deg = 0.0
"#;

const OLD_OFFSETS: &str = "# a good calibration from this morning\n[offsets]\nyaw_deg = 0.5\n";

/// Mid-grey carpet with a few white bands: passes the frame checks.
fn plausible_frame(width: u32, height: u32) -> GrayImage {
    GrayImage::from_fn(width, height, |x, y| {
        let band = (300..318).contains(&y) || (x + y / 3) % 160 < 10;
        Luma([if band { 215 } else { 90 }])
    })
}

struct Fixture {
    dir: tempfile::TempDir,
}

impl Fixture {
    /// A folder with `scene.toml`, a plausible `frame.png` and a good `offsets.toml`.
    fn new(scene: &str) -> Self {
        let dir = tempfile::tempdir().expect("temp dir");
        let f = Self { dir };
        f.write("scene.toml", scene.as_bytes());
        plausible_frame(640, 480)
            .save(f.path("frame.png"))
            .expect("write frame");
        f.write("offsets.toml", OLD_OFFSETS.as_bytes());
        f
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn write(&self, name: &str, bytes: &[u8]) {
        std::fs::write(self.path(name), bytes).expect("write fixture file");
    }

    fn run(&self, extra: &[&str]) -> Output {
        Command::new(BIN)
            .current_dir(self.dir.path())
            .arg("calibrate")
            .arg("scene.toml")
            .arg("--out")
            .arg("offsets.toml")
            .args(extra)
            .env_remove("RUST_LOG")
            .output()
            .expect("run nao-camcal")
    }

    /// Runs with and without `--json` and checks everything a bad input must give; returns
    /// the stderr line.
    fn assert_rejected(&self, exit_code: i32, needle: &str) -> String {
        let human = self.run(&[]);
        let line = assert_one_error_line(&human, exit_code, needle);
        assert!(human.stdout.is_empty(), "stdout: {}", text(&human.stdout));

        let json = self.run(&["--json"]);
        let json_line = assert_one_error_line(&json, exit_code, needle);
        assert_eq!(json_line, line);
        let v: serde_json::Value = serde_json::from_slice(&json.stdout)
            .unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {}", text(&json.stdout)));
        let error = v["error"].as_str().expect("\"error\" is a string");
        assert_eq!(format!("error: {error}"), line);

        let offsets = std::fs::read_to_string(self.path("offsets.toml")).unwrap();
        assert_eq!(offsets, OLD_OFFSETS, "the old offsets file was touched");
        line
    }
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn assert_one_error_line(out: &Output, exit_code: i32, needle: &str) -> String {
    let stderr = text(&out.stderr);
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    assert_eq!(out.status.code(), Some(exit_code), "stderr: {stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "expected one stderr line, got: {stderr}");
    assert!(lines[0].starts_with("error: "), "{stderr}");
    assert!(
        lines[0].contains(needle),
        "expected {needle:?} in: {stderr}"
    );
    lines[0].to_string()
}

#[test]
fn a_missing_scene_file_is_named_with_where_it_was_looked_for() {
    let f = Fixture::new(SCENE);
    std::fs::remove_file(f.path("scene.toml")).unwrap();
    let line = f.assert_rejected(2, "scene.toml: scene file not found (looked in ");
    assert!(
        line.contains(&f.path("scene.toml").display().to_string()),
        "{line}"
    );
}

#[test]
fn a_toml_syntax_error_gives_the_line_number() {
    let f = Fixture::new(&SCENE.replace("fy = 609.6", "fy = = 609.6"));
    f.assert_rejected(2, "scene.toml:6: [camera] ");
}

#[test]
fn nan_and_negative_numbers_name_the_key_and_the_valid_range() {
    let f = Fixture::new(&SCENE.replace("fx = 608.0", "fx = -608"));
    let line = f.assert_rejected(2, "scene.toml:5:");
    assert_eq!(
        line,
        "error: scene.toml:5: [camera] fx = -608: expected a focal length > 0 px"
    );
    let f = Fixture::new(&SCENE.replace("z_mm = 480.0", "z_mm = nan"));
    f.assert_rejected(2, "scene.toml:19: view 1 [view.pose] z_mm = nan: expected");
    let f = Fixture::new(&SCENE.replace("preset = \"spl2020\"", "width_mm = -6000"));
    f.assert_rejected(
        2,
        "scene.toml:12: [field] width_mm = -6000: expected a length from 0 to 30000 mm",
    );
    let f = Fixture::new(&format!("{SCENE}\n[gate]\nmin_model_support = 1.5\n"));
    f.assert_rejected(
        2,
        "[gate] min_model_support = 1.5: expected a share from 0 to 1",
    );
}

#[test]
fn an_unknown_key_is_named_with_the_keys_allowed() {
    let f = Fixture::new(&SCENE.replace("roll_deg = 0.0", "roll_deg = 0.0\nrol_deg = 1.0"));
    f.assert_rejected(
        2,
        "scene.toml:23: [view.pose] unknown key `rol_deg`, expected one of",
    );
}

#[test]
fn a_missing_image_says_where_it_was_looked_for() {
    let f = Fixture::new(&SCENE.replace("frame.png", "frame-1.png"));
    let line = f.assert_rejected(
        2,
        "scene.toml:15: view 1 image \"frame-1.png\": file not found",
    );
    assert!(
        line.contains(&f.path("frame-1.png").display().to_string()),
        "{line}"
    );
}

#[test]
fn a_corrupt_image_is_not_read_as_a_frame() {
    let f = Fixture::new(SCENE);
    let mut state = 0x2545_f491_u32;
    let noise: Vec<u8> = (0..4096)
        .map(|_| {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (state >> 24) as u8
        })
        .collect();
    f.write("frame.png", &noise);
    f.assert_rejected(
        2,
        "view 1 image \"frame.png\": not a readable PNG or JPEG image",
    );
}

#[test]
fn an_image_of_the_wrong_size_names_both_sizes() {
    let f = Fixture::new(SCENE);
    plausible_frame(320, 240).save(f.path("frame.png")).unwrap();
    f.assert_rejected(2, "image is 320×240 px, expected 640×480 px");
}

#[test]
fn a_black_frame_is_rejected_with_its_mean_luma() {
    let f = Fixture::new(SCENE);
    GrayImage::from_pixel(640, 480, Luma([2]))
        .save(f.path("frame.png"))
        .unwrap();
    f.assert_rejected(2, "frame is black: mean luma 2.0 of 255");
}

#[test]
fn a_flat_grey_frame_is_rejected_for_lack_of_contrast() {
    let f = Fixture::new(SCENE);
    GrayImage::from_pixel(640, 480, Luma([110]))
        .save(f.path("frame.png"))
        .unwrap();
    f.assert_rejected(2, "frame is flat: luma standard deviation 0.0");
}

#[test]
fn a_pose_looking_at_the_sky_is_rejected_before_any_work() {
    let f = Fixture::new(&SCENE.replace("pitch_deg = 20.0", "pitch_deg = -35.0"));
    f.assert_rejected(2, "view 1 nominal pose: the camera sees no ground");
}

#[test]
fn a_view_with_two_pose_forms_is_rejected() {
    let both = format!("{SCENE}[view.robot]\nx_mm = 0.0\ny_mm = 0.0\ntheta_deg = 0.0\n");
    let f = Fixture::new(&both);
    f.assert_rejected(2, "view 1: it has both [view.pose] and [view.robot]");
}

#[test]
fn an_out_file_in_a_missing_folder_fails_before_the_work_and_creates_nothing() {
    let f = Fixture::new(SCENE);
    let out = Command::new(BIN)
        .current_dir(f.dir.path())
        .args([
            "calibrate",
            "scene.toml",
            "--json",
            "--out",
            "nope/offsets.toml",
        ])
        .output()
        .unwrap();
    assert_one_error_line(&out, 1, "directory nope does not exist");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["error"].is_string());
    assert!(!f.path("nope").exists());
}

#[test]
fn a_failed_run_creates_no_offsets_file_and_no_temporary() {
    let f = Fixture::new(&SCENE.replace("frame.png", "missing.png"));
    let out = Command::new(BIN)
        .current_dir(f.dir.path())
        .args(["calibrate", "scene.toml", "--out", "fresh.toml"])
        .output()
        .unwrap();
    assert_ne!(out.status.code(), Some(0));
    assert!(!f.path("fresh.toml").exists());
    let leftovers: Vec<_> = std::fs::read_dir(f.dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

/// Colour frames (as a phone or a team tool may save them) are read as luma.
#[test]
fn a_colour_jpeg_frame_is_loaded_as_luma() {
    let f = Fixture::new(&SCENE.replace("frame.png", "frame.jpg"));
    let grey = plausible_frame(640, 480);
    let colour = RgbImage::from_fn(640, 480, |x, y| {
        let v = grey.get_pixel(x, y).0[0];
        if v > 128 {
            Rgb([v, v, v])
        } else {
            Rgb([40, v + 30, 40])
        }
    });
    colour.save(f.path("frame.jpg")).unwrap();
    let scene = nao_camcal::scene::Scene::from_file(&f.path("scene.toml")).unwrap();
    let input = scene
        .load_input()
        .expect("a colour JPEG passes the input checks");
    assert_eq!(input.views[0].frame.dimensions(), (640, 480));
    assert_eq!(input.views[0].name, "frame.jpg");
}

/// A frame the renderer makes of a real view passes the frame checks: catches thresholds
/// set so strictly that good frames are refused.
#[test]
fn a_rendered_penalty_area_view_passes_the_frame_checks() {
    use nao_camcal::field::{FieldDimensions, FieldModel};
    use nao_camcal::geometry::{CameraView, Intrinsics, PoseRecord};
    let model = FieldModel::new(FieldDimensions::preset("spl2020").unwrap());
    let pose = PoseRecord {
        x_mm: -2500.0,
        y_mm: 300.0,
        z_mm: 500.0,
        yaw_deg: 180.0,
        pitch_deg: 18.0,
        roll_deg: 0.0,
    };
    let intrinsics = Intrinsics::nao_v6_upper(640, 480);
    let view = CameraView::new(intrinsics, pose.to_isometry());
    let frame = nao_camcal::sim::render_field(&model, &view, &Default::default());
    assert_eq!(nao_camcal::calibration::check_frame(&frame), Ok(()));
    assert_eq!(
        nao_camcal::calibration::check_sees_ground(&intrinsics, &pose.to_isometry()),
        Ok(())
    );
}

#[test]
fn the_scene_path_may_be_given_from_another_folder() {
    let f = Fixture::new(&SCENE.replace("frame.png", "frame-2.png"));
    let scene: &Path = &f.path("scene.toml");
    let out = Command::new(BIN)
        .args(["calibrate", "--json"])
        .arg(scene)
        .output()
        .unwrap();
    let line = assert_one_error_line(&out, 2, "view 1 image \"frame-2.png\": file not found");
    assert!(
        line.contains(&f.path("frame-2.png").display().to_string()),
        "{line}"
    );
}

/// Whatever the calibration makes of a synthetic frame, the contract holds: success writes a
/// parsable offsets file and JSON with the keys of docs/conventions.md; failure (exit 3)
/// writes nothing.
#[test]
fn a_run_that_reaches_the_calibration_writes_offsets_only_on_success() {
    let f = Fixture::new(SCENE);
    let out = Command::new(BIN)
        .current_dir(f.dir.path())
        .args(["calibrate", "scene.toml", "--json", "--out", "fresh.toml"])
        .output()
        .unwrap();
    let stderr = text(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {}", text(&out.stdout)));
    match out.status.code() {
        Some(0) => {
            for key in ["offsets", "sigma", "quality", "views"] {
                assert!(v.get(key).is_some(), "missing {key}: {v}");
            }
            let written = std::fs::read_to_string(f.path("fresh.toml")).unwrap();
            let t: toml::Table = toml::from_str(&written).unwrap();
            assert!(t["offsets"]["yaw_deg"].is_float());
        }
        Some(3) => {
            assert!(v["error"].is_string(), "{v}");
            assert_one_error_line(&out, 3, "error: ");
            assert!(!f.path("fresh.toml").exists());
        }
        other => panic!("unexpected exit {other:?}: {stderr}"),
    }
}

#[test]
fn a_usage_error_with_json_still_prints_a_json_error() {
    let out = Command::new(BIN)
        .args(["calibrate", "--json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["error"].as_str().unwrap().contains("<SCENE>"), "{v}");
}

#[test]
fn lines_finds_the_painted_lines_of_the_sample_and_writes_its_overlay() {
    let dir = tempfile::tempdir().unwrap();
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("samples/penalty-area/frame.png");
    let out = Command::new(BIN)
        .arg("lines")
        .arg(&sample)
        .arg("--debug-dir")
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let px: usize = stdout
        .split(": ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no line-edge count in {stdout}"));
    assert!(px > 500, "{stdout}");
    let overlay = image::open(dir.path().join("frame.png.line-edges.png")).unwrap();
    assert_eq!((overlay.width(), overlay.height()), (640, 480));
}

#[test]
fn lines_names_a_frame_it_cannot_read() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nothing.png");
    let out = Command::new(BIN)
        .arg("lines")
        .arg(&missing)
        .output()
        .unwrap();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.starts_with("error: cannot read frame ") && stderr.contains("nothing.png"));
}
