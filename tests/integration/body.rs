//! The body (torso) roll and pitch correction: rendered 4-view scenes whose true torso is
//! tilted against what the IMU reports, calibrated with `body = "free"`. The correction and
//! the camera offset must both come back, within their reported σ.

use nao_camcal::calibration::{calibrate, Freedom};
use nao_camcal::debug::NoDebug;
use nao_camcal::sim::{render_scenario, ScenarioParams};

fn params() -> ScenarioParams {
    ScenarioParams {
        views: 4,
        max_body_error_deg: 1.5,
        max_rotation_deg: 3.0,
        ..ScenarioParams::default()
    }
}

#[test]
fn torso_tilt_and_camera_offset_are_told_apart_over_four_head_yaws() {
    let mut checked = 0;
    for seed in [11u64, 12, 13, 14] {
        let scenario = render_scenario(seed, &params()).unwrap();
        let input = scenario.calibration_input().unwrap();
        assert_eq!(input.fit.body, Freedom::Free);
        let c = match calibrate(&input, &mut NoDebug) {
            Ok(c) => c,
            Err(e) => {
                eprintln!("seed {seed}: {e}");
                continue;
            }
        };
        let body = c.body.expect("body correction reported when fitted");
        let [true_roll, true_pitch] = scenario.body_error_deg;
        let (roll_err, pitch_err) = (body.roll_deg - true_roll, body.pitch_deg - true_pitch);
        let rot_err = (c.offset.to_isometry().inner.rotation.inverse()
            * scenario.offset.to_isometry().inner.rotation)
            .angle()
            .to_degrees();
        eprintln!(
            "seed {seed}: body roll {:+.3} (true {true_roll:+.3}, σ {:.3}), pitch {:+.3} (true {true_pitch:+.3}, σ {:.3}); camera error {rot_err:.3}°",
            body.roll_deg, body.sigma_roll_deg, body.pitch_deg, body.sigma_pitch_deg
        );
        assert!(
            roll_err.abs() <= 3.0 * body.sigma_roll_deg.max(0.02),
            "seed {seed}: body roll off by {roll_err:.3}° (σ {:.3}°)",
            body.sigma_roll_deg
        );
        assert!(
            pitch_err.abs() <= 3.0 * body.sigma_pitch_deg.max(0.02),
            "seed {seed}: body pitch off by {pitch_err:.3}° (σ {:.3}°)",
            body.sigma_pitch_deg
        );
        assert!(roll_err.abs() < 0.3 && pitch_err.abs() < 0.3);
        assert!(
            rot_err < 0.3,
            "seed {seed}: camera offset off by {rot_err:.3}°"
        );
        checked += 1;
    }
    assert!(checked >= 3, "only {checked} of 4 body scenes calibrated");
}

#[test]
fn a_body_correction_needs_poses_from_the_kinematics() {
    let scenario = render_scenario(11, &params()).unwrap();
    let mut input = scenario.calibration_input().unwrap();
    for v in &mut input.views {
        v.torso = None;
    }
    let err = calibrate(&input, &mut NoDebug).unwrap_err().to_string();
    assert!(err.contains("[view.robot]"), "{err}");
}
