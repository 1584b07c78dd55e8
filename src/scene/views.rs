//! The views of a scene: image name, the nominal pose (given, or from the NAO V6 kinematics
//! with head and leg joints) and the check that the camera sees the ground.

use super::raw::{RawJoints, RawPose, RawRobot, RawView};
use super::validate::Ctx;
use super::{PoseSource, SceneError, SceneProblem, SceneView};
use crate::calibration::check_sees_ground;
use crate::geometry::{Intrinsics, PoseRecord};
use crate::kinematics::{world_from_camera, BodyState, LegJoints, LegPosture, Placement};
use std::path::Path;
use toml::Spanned;

/// HeadYaw joint limits (deg), docs/nao-facts.md#kinematics.
const HEAD_YAW_LIMIT_DEG: f64 = 119.5;
/// HeadPitch joint limits (deg).
const HEAD_PITCH_MIN_DEG: f64 = -38.5;
/// HeadPitch joint limits (deg).
const HEAD_PITCH_MAX_DEG: f64 = 29.5;
/// A torso tilted more than this is falling, not standing for a calibration (deg).
const MAX_TORSO_TILT_DEG: f64 = 45.0;

impl Ctx<'_> {
    pub(super) fn view(
        &self,
        n: usize,
        v: &RawView,
        intrinsics: &Intrinsics,
        base: &Path,
    ) -> Result<SceneView, SceneError> {
        let image = v.image.get_ref().clone();
        if image.trim().is_empty() {
            let expected = "an image file name relative to the scene file";
            let key = format!("view {n} image");
            return Err(self.invalid(v.image.span(), &key, "\"\"".to_string(), expected));
        }
        let at_view = |problem| self.error(Some(v.image.span()), problem);
        let form = |found| at_view(SceneProblem::PoseForm { view: n, found });
        let (nominal, source) = match (&v.pose, &v.robot, &v.joints) {
            (Some(p), None, None) => (self.pose(n, p)?, PoseSource::Pose),
            (None, Some(r), Some(j)) => self.kinematics(n, r, j)?,
            (Some(_), _, _) => {
                return Err(form(
                    "it has both [view.pose] and [view.robot]/[view.joints]",
                ))
            }
            (None, Some(_), None) => return Err(form("it has [view.robot] but no [view.joints]")),
            (None, None, Some(_)) => return Err(form("it has [view.joints] but no [view.robot]")),
            (None, None, None) => return Err(form("it has no pose")),
        };
        check_sees_ground(intrinsics, &nominal.to_isometry())
            .map_err(|problem| at_view(SceneProblem::Pose { view: n, problem }))?;
        Ok(SceneView {
            image_path: base.join(&image),
            image,
            line: self.line_of(v.image.span().start),
            nominal,
            source,
        })
    }

    fn pose(&self, n: usize, p: &RawPose) -> Result<PoseRecord, SceneError> {
        let key = |k: &str| format!("view {n} [view.pose] {k}");
        let position = "a position in mm";
        Ok(PoseRecord {
            x_mm: self.finite(&key("x_mm"), &p.x_mm, position)?,
            y_mm: self.finite(&key("y_mm"), &p.y_mm, position)?,
            z_mm: self.number(
                &key("z_mm"),
                &p.z_mm,
                |z| z > 0.0,
                "a camera height above the ground > 0 mm",
            )?,
            yaw_deg: self.finite(&key("yaw_deg"), &p.yaw_deg, "an angle in deg")?,
            pitch_deg: self.number(
                &key("pitch_deg"),
                &p.pitch_deg,
                |a| (-90.0..=90.0).contains(&a),
                "a pitch from -90 to 90 deg (positive looks down)",
            )?,
            roll_deg: self.number(
                &key("roll_deg"),
                &p.roll_deg,
                |a| (-180.0..=180.0).contains(&a),
                "a roll from -180 to 180 deg",
            )?,
        })
    }

    fn kinematics(
        &self,
        n: usize,
        r: &RawRobot,
        j: &RawJoints,
    ) -> Result<(PoseRecord, PoseSource), SceneError> {
        let rkey = |k: &str| format!("view {n} [view.robot] {k}");
        let jkey = |k: &str| format!("view {n} [view.joints] {k}");
        let placement = Placement {
            x_mm: self.finite(&rkey("x_mm"), &r.x_mm, "a position in mm")?,
            y_mm: self.finite(&rkey("y_mm"), &r.y_mm, "a position in mm")?,
            theta_deg: self.finite(&rkey("theta_deg"), &r.theta_deg, "a heading in deg")?,
        };
        let tilt_expected = format!(
            "an IMU angle within ±{MAX_TORSO_TILT_DEG} deg (a robot leaning more is falling)"
        );
        let tilt = |k: &str, v: &Option<Spanned<f64>>| {
            v.as_ref()
                .map(|v| {
                    self.number(
                        &rkey(k),
                        v,
                        |a| a.abs() <= MAX_TORSO_TILT_DEG,
                        &tilt_expected,
                    )
                })
                .transpose()
        };
        let imu_roll = tilt("torso_roll_deg", &r.torso_roll_deg)?;
        let imu_pitch = tilt("torso_pitch_deg", &r.torso_pitch_deg)?;
        let head_yaw_deg = self.number(
            &jkey("head_yaw_deg"),
            &j.head_yaw_deg,
            |a| a.abs() <= HEAD_YAW_LIMIT_DEG,
            &format!("HeadYaw within its joint limits ±{HEAD_YAW_LIMIT_DEG} deg"),
        )?;
        let head_pitch_deg = self.number(
            &jkey("head_pitch_deg"),
            &j.head_pitch_deg,
            |a| (HEAD_PITCH_MIN_DEG..=HEAD_PITCH_MAX_DEG).contains(&a),
            &format!(
                "HeadPitch within its joint limits {HEAD_PITCH_MIN_DEG} to {HEAD_PITCH_MAX_DEG} \
                 deg (positive looks down)"
            ),
        )?;
        let legs = self.legs(n, j)?;
        let posture = legs
            .map(|(l, r)| LegPosture::from_legs(&l, &r))
            .unwrap_or(LegPosture::DEFAULT);
        let body = BodyState {
            torso_roll_deg: imu_roll.unwrap_or(posture.torso_roll_deg),
            torso_pitch_deg: imu_pitch.unwrap_or(posture.torso_pitch_deg),
            head_yaw_deg,
            head_pitch_deg,
            hip_height_mm: posture.hip_height_mm,
        };
        let pose = PoseRecord::of(&world_from_camera(&placement, &body, r.camera));
        let source = PoseSource::Kinematics {
            placement,
            body,
            camera: r.camera,
            legs,
        };
        Ok((pose, source))
    }

    /// Both legs' joints, or none; the pitch chain must be complete when any is given.
    fn legs(&self, n: usize, j: &RawJoints) -> Result<Option<(LegJoints, LegJoints)>, SceneError> {
        let all = [
            ("l_hip_yaw_pitch_deg", &j.l_hip_yaw_pitch_deg),
            ("l_hip_roll_deg", &j.l_hip_roll_deg),
            ("l_hip_pitch_deg", &j.l_hip_pitch_deg),
            ("l_knee_pitch_deg", &j.l_knee_pitch_deg),
            ("l_ankle_pitch_deg", &j.l_ankle_pitch_deg),
            ("l_ankle_roll_deg", &j.l_ankle_roll_deg),
            ("r_hip_yaw_pitch_deg", &j.r_hip_yaw_pitch_deg),
            ("r_hip_roll_deg", &j.r_hip_roll_deg),
            ("r_hip_pitch_deg", &j.r_hip_pitch_deg),
            ("r_knee_pitch_deg", &j.r_knee_pitch_deg),
            ("r_ankle_pitch_deg", &j.r_ankle_pitch_deg),
            ("r_ankle_roll_deg", &j.r_ankle_roll_deg),
        ];
        if all.iter().all(|(_, v)| v.is_none()) {
            return Ok(None);
        }
        let mut deg = [None; 12];
        for (slot, (name, v)) in deg.iter_mut().zip(all) {
            if let Some(v) = v {
                let key = format!("view {n} [view.joints] {name}");
                let expected = "a joint angle in deg within ±180";
                *slot = Some(self.number(&key, v, |a| a.abs() <= 180.0, expected)?);
            }
        }
        let pitch_chain = [2, 3, 4, 8, 9, 10];
        let missing: Vec<&str> = pitch_chain
            .iter()
            .filter(|&&i| deg[i].is_none())
            .map(|&i| all[i].0)
            .collect();
        if !missing.is_empty() {
            let span = all.iter().find_map(|(_, v)| v.as_ref().map(|v| v.span()));
            let problem = SceneProblem::PartialLegs {
                view: n,
                missing: missing.join(", "),
            };
            return Err(self.error(span, problem));
        }
        // One motor drives both HipYawPitch joints: either side's value serves both.
        let yaw_pitch_l = deg[0].or(deg[6]).unwrap_or(0.0);
        let yaw_pitch_r = deg[6].or(deg[0]).unwrap_or(0.0);
        let leg = |yaw_pitch: f64, o: usize| LegJoints {
            hip_yaw_pitch_deg: yaw_pitch,
            hip_roll_deg: deg[o + 1].unwrap_or(0.0),
            hip_pitch_deg: deg[o + 2].unwrap_or(0.0),
            knee_pitch_deg: deg[o + 3].unwrap_or(0.0),
            ankle_pitch_deg: deg[o + 4].unwrap_or(0.0),
            ankle_roll_deg: deg[o + 5].unwrap_or(0.0),
        };
        Ok(Some((leg(yaw_pitch_l, 0), leg(yaw_pitch_r, 6))))
    }
}
