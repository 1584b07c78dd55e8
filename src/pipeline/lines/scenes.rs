//! Rendered test scenes for the line stages: a frame from a true pose, warped with a nominal
//! pose, and the truth of where each model edge lands in that bird's-eye view.

use crate::field::{FieldDimensions, FieldModel};
use crate::geometry::{CameraView, Intrinsics, Point, PoseRecord};
use crate::pipeline::expected::{edges_seen_by, expected_edges, ExpectedEdge};
use crate::pipeline::warp::{warp_to_birds_eye, BirdsEye, BirdsEyeParams};
use crate::sim::{render_field, Materials};
use nalgebra::Point2;

/// One rendered view and what it should show.
pub struct Scene {
    /// The field.
    pub model: FieldModel,
    /// The bird's-eye view made with the nominal pose.
    pub birds_eye: BirdsEye,
    /// What the nominal pose expects.
    pub expected: Vec<ExpectedEdge>,
    /// Where the edges really are in the bird's-eye view (true pose).
    pub truth: Vec<ExpectedEdge>,
}

/// The pose of the camera standing near the own penalty area, looking at the own goal.
pub fn pose(x_mm: f64, y_mm: f64, yaw_deg: f64, pitch_deg: f64) -> PoseRecord {
    PoseRecord {
        x_mm,
        y_mm,
        z_mm: 480.0,
        yaw_deg,
        pitch_deg,
        roll_deg: 0.0,
    }
}

/// Renders from `truth`, warps with `nominal`.
pub fn scene(preset: &str, truth: PoseRecord, nominal: PoseRecord) -> Scene {
    let model = FieldModel::new(FieldDimensions::preset(preset).unwrap());
    let intrinsics = Intrinsics::nao_v6_upper(640, 480);
    let true_view = CameraView::new(intrinsics, truth.to_isometry());
    let nominal_view = CameraView::new(intrinsics, nominal.to_isometry());
    let frame = render_field(&model, &true_view, &Materials::default());
    let params = BirdsEyeParams {
        ground_limit: Some([-5200.0, 5200.0, -3700.0, 3700.0]),
        ..BirdsEyeParams::default()
    };
    let birds_eye = warp_to_birds_eye(&frame, &nominal_view, &params).unwrap();
    let expected = expected_edges(&model, &birds_eye);
    // The truth: a ground point goes through the true camera, then back through the nominal.
    let through_truth = |g: &Point2<f64>| -> Option<Point2<f64>> {
        let px = true_view.project(&Point::new(g.x, g.y, 0.0))?;
        let back = nominal_view.ground_point(&px, 1e6)?;
        Some(birds_eye.px_of(&back))
    };
    let truth = edges_seen_by(&model, &birds_eye, &true_view, through_truth);
    Scene {
        model,
        birds_eye,
        expected,
        truth,
    }
}

/// The default scene: spl2020, 2.7 m in front of the own goal, looking at it.
pub fn own_goal() -> Scene {
    let p = pose(-1800.0, 300.0, 175.0, 18.0);
    scene("spl2020", p, p)
}

/// Realistic calibration views: (label, preset, pose).
pub fn views() -> Vec<(&'static str, &'static str, PoseRecord)> {
    vec![
        (
            "spl2020 2.7 m before the own goal",
            "spl2020",
            pose(-1800.0, 300.0, 175.0, 18.0),
        ),
        (
            "spl2020 penalty-area corner",
            "spl2020",
            pose(-2700.0, -1400.0, 155.0, 21.0),
        ),
        (
            "spl2020 left, turned right",
            "spl2020",
            pose(-2300.0, 1300.0, 200.0, 16.0),
        ),
        (
            "spl2019 before the own goal",
            "spl2019",
            pose(-2300.0, 0.0, 180.0, 22.0),
        ),
        (
            "spl2019 off-centre",
            "spl2019",
            pose(-2600.0, -700.0, 168.0, 24.0),
        ),
    ]
}

/// The pose turned by small angles (deg).
pub fn perturbed(p: PoseRecord, yaw: f64, pitch: f64, roll: f64) -> PoseRecord {
    PoseRecord {
        yaw_deg: p.yaw_deg + yaw,
        pitch_deg: p.pitch_deg + pitch,
        roll_deg: p.roll_deg + roll,
        ..p
    }
}
