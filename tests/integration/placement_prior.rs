//! What the scene (or the daemon's config) says of how well the robot's placement is known
//! enters the fit as priors and the reported σ as uncertainty: rendered scenes with a known
//! posture or placement error, calibrated with and without that statement.

use nao_camcal::calibration::{calibrate, Calibration, CalibrationInput, Freedom, PlacementPrior};
use nao_camcal::debug::NoDebug;
use nao_camcal::geometry::Offset;
use nao_camcal::sim::{render_scenario, Scenario, ScenarioParams};

/// A robot crouching 90 mm below the ready stance, as the real NAO V6 of
/// `shared/data/real-posed/dnt-red1` stood (`render --height-error-mm -90`).
fn crouching() -> ScenarioParams {
    ScenarioParams {
        height_error_mm: -90.0,
        ..ScenarioParams::default()
    }
}

fn scene(seed: u64, params: &ScenarioParams) -> (Scenario, CalibrationInput) {
    let scenario = render_scenario(seed, params).expect("preset exists");
    let input = scenario.calibration_input().expect("preset exists");
    (scenario, input)
}

/// Rotation error of an answer against the scene's truth (deg).
fn error_deg(c: &Calibration, truth: &Offset) -> f64 {
    (c.offset.to_isometry().inner.rotation.inverse() * truth.to_isometry().inner.rotation)
        .angle()
        .to_degrees()
}

/// Catches a posture nothing states taken as the ready stance's (a wrong answer or none:
/// the old behaviour on real frames), coarse stages that are not started from the robot
/// lowered, and a height fitted without its prior: the scene leaves the posture unknown, and
/// the calibration finds the camera 90 mm lower, within 3σ of the true offset.
#[test]
fn a_crouching_robot_whose_posture_is_unknown_calibrates_at_its_true_height() {
    for seed in [62101, 62103, 62106] {
        let (scenario, input) = scene(seed, &crouching());
        assert_eq!(
            input.fit.prior.height_mm,
            Some(PlacementPrior::UNKNOWN_POSTURE_MM)
        );
        let c = calibrate(&input, &mut NoDebug).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        let error = error_deg(&c, &scenario.offset);
        let sigma = c.sigma.rotation_deg();
        assert!(
            error < 0.15 && error < 3.0 * sigma,
            "seed {seed}: {error:.3}° off at σ {sigma:.3}°"
        );
        let [height, height_sigma] = c.placement_height_mm.expect("the height was fitted");
        assert!(
            (height + 90.0).abs() < 15.0 && (height + 90.0).abs() < 3.0 * height_sigma + 5.0,
            "seed {seed}: height {height:.1} ± {height_sigma:.1} mm, truly -90 mm"
        );
    }
}

/// Catches the test above passing for want of frames that need it: the same frames with the
/// height taken as the ready stance's are refused or answered beyond 3σ: at that height the
/// crouching robot's near lines match the wrong model lines.
#[test]
fn the_same_crouching_robot_taken_at_the_ready_height_is_not_answered_right() {
    let (scenario, mut input) = scene(62103, &crouching());
    input.fit.prior.height_mm = None;
    if let Ok(c) = calibrate(&input, &mut NoDebug) {
        let error = error_deg(&c, &scenario.offset);
        assert!(
            error > 3.0 * c.sigma.rotation_deg(),
            "{error:.3}° off at σ {:.3}°: the frames did not need the height",
            c.sigma.rotation_deg()
        );
    }
}

/// Catches a stated placement uncertainty that does not reach the reported σ, or one that
/// the gate counts against the frames: one view at one head pitch, the robot set down
/// 0.5-1° off its heading, which one head pitch cannot tell from a camera yaw. Stated as
/// known to 1°, the heading is no reason to refuse (the frames determine the rest), and the
/// answer, off in yaw by the heading, lies within the σ it reports.
#[test]
fn a_stated_heading_uncertainty_is_reported_in_sigma_and_not_held_against_the_frames() {
    let params = ScenarioParams {
        placement: Freedom::Free,
        max_placement_error_mm: 30.0,
        max_heading_error_deg: 1.0,
        ..ScenarioParams::default()
    };
    let mut checked = 0;
    for seed in 64000..64006 {
        let (scenario, mut input) = scene(seed, &params);
        if scenario.heading_error_deg.abs() < 0.5 {
            continue;
        }
        // Without the statement the heading is free and one pitch leaves it open: refused.
        let open = calibrate(&input, &mut NoDebug);
        assert!(open.is_err(), "seed {seed}: {:?}", open.map(|c| c.offset));
        input.fit.prior = PlacementPrior {
            position_mm: Some(40.0),
            heading_deg: Some(1.0),
            ..PlacementPrior::NONE
        };
        let c = calibrate(&input, &mut NoDebug).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        let yaw_error = (c.offset.yaw_deg - scenario.offset.yaw_deg).abs();
        assert!(
            yaw_error > 0.3,
            "seed {seed}: the heading error {:.2}° did not show in the yaw",
            scenario.heading_error_deg
        );
        assert!(
            yaw_error < 3.0 * c.sigma.yaw_deg && c.sigma.yaw_deg >= 0.9,
            "seed {seed}: yaw {yaw_error:.3}° off, σ {:.3}°",
            c.sigma.yaw_deg
        );
        assert!(
            c.sigma_frames.yaw_deg < 0.2,
            "seed {seed}: the frames' σ {:.3}° holds the prior",
            c.sigma_frames.yaw_deg
        );
        checked += 1;
    }
    assert!(checked >= 2, "only {checked} scenes with a heading error");
}
