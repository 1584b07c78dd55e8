//! The scene file: mutations of the bundled sample and of a rendered kinematic scene, and raw
//! text. A scene that parses must also build its field model in bounded time.

use super::mutate::{apply, config, mutations, one_line, timed};
use nao_camcal::field::FieldModel;
use nao_camcal::scene::Scene;
use proptest::prelude::*;
use std::path::Path;

const SAMPLE: &str = include_str!("../../../samples/penalty-area/scene.toml");

/// A scene of every table and key form: the kinematic pose with leg joints, a placement
/// with its uncertainties, field overrides, the gate and the fit.
const FULL: &str = r#"
[camera]
width = 640
height = 480
fx = 618.0
fy = 616.0
cx = 320.0
cy = 240.0
distortion = [0.01, -0.02, 0.0, 0.0, 0.001]

[field]
preset = "spl2020"
line_width_mm = 50.0
center_circle_diameter_mm = 1500

[fit]
translation = "free"
placement = "free"
heading = "free"
body = "free"

[placement]
sigma_mm = 40.0
sigma_heading_deg = 1.0
sigma_height_mm = 0
sigma_tilt_deg = 0.3

[gate]
max_rms_px = 0.9
max_sigma_rotation_deg = 0.2

[[view]]
image = "a.png"
[view.robot]
x_mm = -3000.0
y_mm = 0.0
theta_deg = 180.0
torso_roll_deg = 0.2
torso_pitch_deg = -0.3
[view.joints]
head_yaw_deg = 10.0
head_pitch_deg = 15.0
l_hip_pitch_deg = -25.0
l_knee_pitch_deg = 50.0
l_ankle_pitch_deg = -25.0
r_hip_pitch_deg = -25.0
r_knee_pitch_deg = 50.0
r_ankle_pitch_deg = -25.0

[[view]]
image = "b.jpg"
[view.pose]
x_mm = -3059.4
y_mm = 334.9
z_mm = 487.8
yaw_deg = -135.8
pitch_deg = 15.4
roll_deg = 0.0
"#;

fn check(bytes: &[u8]) -> Result<(), TestCaseError> {
    let text = String::from_utf8_lossy(bytes);
    let parsed = timed("Scene::parse", || {
        Scene::parse(&text, Path::new("fuzz.toml"))
    })?;
    match parsed {
        Ok(scene) => {
            prop_assert!(!scene.views.is_empty());
            prop_assert!(scene.views.len() <= nao_camcal::calibration::MAX_VIEWS);
            timed("FieldModel::new", || FieldModel::new(scene.field))?;
        }
        Err(e) => one_line(&format!("error: {e}"))?,
    }
    Ok(())
}

#[test]
fn the_seeds_parse() {
    for seed in [SAMPLE, FULL] {
        Scene::parse(seed, Path::new("seed.toml")).unwrap();
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn a_mutated_sample_scene_parses_or_is_refused_in_one_line(m in mutations()) {
        check(&apply(SAMPLE.as_bytes(), &m))?;
    }

    #[test]
    fn a_mutated_full_scene_parses_or_is_refused_in_one_line(m in mutations()) {
        check(&apply(FULL.as_bytes(), &m))?;
    }

    #[test]
    fn raw_bytes_are_refused_in_one_line(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        check(&bytes)?;
    }
}
