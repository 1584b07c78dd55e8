//! What the store's unit tests share: a calibration record, and the offsets each team
//! format's mapping is checked with.

use super::{CalibrationRecord, OutputConfig, OutputFormat};
use crate::calibration::{BodyCorrection, Calibration, OffsetSigma, Quality};
use crate::geometry::Offset;
use crate::kinematics::{head_from_camera, torso_from_head, BodyState, CameraName};
use nalgebra::UnitQuaternion;
use std::path::Path;
use std::time::{Duration, UNIX_EPOCH};

/// An accepted calibration of `offset`, with `body` when fitted.
pub(super) fn record_of(offset: Offset, body: Option<BodyCorrection>) -> CalibrationRecord {
    let sigma = OffsetSigma {
        yaw_deg: 0.02,
        pitch_deg: 0.01,
        roll_deg: 0.03,
        translation_mm: [0.0; 3],
    };
    CalibrationRecord {
        calibration: Calibration {
            offset,
            sigma,
            sigma_frames: sigma,
            placement_mm: None,
            placement_sigma_mm: None,
            placement_heading_deg: None,
            placement_heading_sigma_deg: None,
            placement_height_mm: None,
            body,
            quality: Quality {
                reprojection_rms_px: 0.3,
                points: 40,
                views_used: 2,
            },
            views: Vec::new(),
        },
        head_id: None,
        body_id: None,
        at: UNIX_EPOCH + Duration::from_secs(1_752_485_412),
        source: "sim".into(),
    }
}

/// A rotation offset.
pub(super) fn offset(yaw_deg: f64, pitch_deg: f64, roll_deg: f64) -> Offset {
    Offset {
        yaw_deg,
        pitch_deg,
        roll_deg,
        ..Offset::ZERO
    }
}

/// The offsets a mapping must reproduce: none, one axis at a time, the mixed yaw 2.5°,
/// pitch −1.3°, roll 0.7°, and 20 spread over ±5° (a fixed xorshift sequence).
pub(super) fn offsets_to_check() -> Vec<Offset> {
    let mut cases = vec![
        offset(0.0, 0.0, 0.0),
        offset(2.5, 0.0, 0.0),
        offset(0.0, -1.3, 0.0),
        offset(0.0, 0.0, 0.7),
        offset(2.5, -1.3, 0.7),
    ];
    let mut state: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 10.0 - 5.0
    };
    cases.extend((0..20).map(|_| offset(next(), next(), next())));
    cases
}

/// The head (yaw, pitch) joint angles (deg) each team's camera pose is compared at.
const HEAD_POSES: [(f64, f64); 3] = [(0.0, 0.0), (35.0, -20.0), (-60.0, 25.0)];

/// The largest angle (deg) between our top camera in the torso, the nominal chain of
/// src/kinematics turned by `o`, and `theirs(head_yaw_deg, head_pitch_deg)`, over
/// [`HEAD_POSES`].
pub(super) fn worst_over_head_poses(
    o: &Offset,
    theirs: impl Fn(f64, f64) -> UnitQuaternion<f64>,
) -> f64 {
    HEAD_POSES
        .iter()
        .map(|&(yaw, pitch)| {
            let body = BodyState::standing(yaw, pitch);
            let ours =
                (torso_from_head(&body) * head_from_camera(CameraName::Top) * o.to_isometry())
                    .inner
                    .rotation;
            ours.angle_to(&theirs(yaw, pitch)).to_degrees()
        })
        .fold(0.0, f64::max)
}

/// Asserts that `error_deg` (the angle between our camera pose and the one `team`'s code
/// builds from the written file) is below 1e-6° for every one of [`offsets_to_check`], and
/// prints the worst (`--nocapture`).
pub(super) fn assert_reproduced(team: &str, error_deg: impl Fn(&Offset) -> f64) {
    let cases = offsets_to_check();
    let errors: Vec<f64> = cases.iter().map(&error_deg).collect();
    let worst = errors.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "{team}: worst disagreement {worst:e}° over {} offsets",
        cases.len()
    );
    for (o, e) in cases.iter().zip(errors) {
        assert!(e < 1e-6, "{team} {o:?}: {e}°");
    }
}

/// `[output]` for the file `name` in `dir`, backups on, the default history.
pub(super) fn output_in(dir: &Path, name: &str, format: OutputFormat) -> OutputConfig {
    OutputConfig {
        path: dir.join(name),
        format,
        backup: true,
        history: None,
    }
}
