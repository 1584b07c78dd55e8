//! HULKs' per-head parameters file `etc/parameters/head.<head id>.json`: the top camera's
//! correction is `camera_matrix_parameters.vision_top.extrinsic_rotations`, three angles in
//! degrees. Every other key of the file is kept.
//!
//! HULKs' camera frame is the optical one (x right, y down, z along the optical axis), and
//! their head-to-camera transform is `E · Rx(-camera_pitch) · Ry(-90°) · Rx(90°) · (head)`
//! with `E = Rz(z) · Ry(y) · Rx(x)` of the three angles: the correction turns the nominal
//! camera, in its own optical axes, from the left of a head-to-camera map. Our offset turns
//! the nominal camera from the right of a camera-to-head map in x-forward axes, so the file
//! holds the Z-Y-X angles of `C · R_offsetᵀ · Cᵀ`, with `C` our camera axes in optical ones.
//! For small angles x ≈ our pitch, y ≈ our yaw, z ≈ −our roll. docs/output-formats.md has
//! the derivation and where in HULKs' code each step is.

use super::team_file::{check_angle, TeamFileError};
use super::CalibrationRecord;
use crate::geometry::{EulerZyx, Offset};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use serde_json::{Map, Value};
use std::path::Path;

/// The keys from the file's root to the top camera's angles.
pub const TOP_ROTATIONS_KEYS: [&str; 3] = [
    "camera_matrix_parameters",
    "vision_top",
    "extrinsic_rotations",
];

/// Largest angle written (deg): anything larger is no correction.
pub const MAX_ANGLE_DEG: f64 = 180.0;

/// Our nominal camera axes (x forward, y left, z up) in HULKs' optical axes (x right,
/// y down, z forward): `p_optical = C · p_ours`.
fn ours_in_optical() -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::new(
        0.0, -1.0, 0.0, //
        0.0, 0.0, -1.0, //
        1.0, 0.0, 0.0,
    ))
}

/// HULKs' `[x, y, z]` (deg) that turn the top camera as `offset` does.
pub fn top_extrinsic_rotations_deg(offset: &Offset) -> [f64; 3] {
    let ours = EulerZyx::from_degrees(offset.yaw_deg, offset.pitch_deg, offset.roll_deg)
        .rotation()
        .to_rotation_matrix();
    let c = ours_in_optical();
    let theirs = UnitQuaternion::from_rotation_matrix(&(c * ours.inverse() * c.inverse()));
    let [yaw, pitch, roll] = EulerZyx::of(&theirs).to_degrees();
    [roll, pitch, yaw]
}

/// The head id in a file named `head.<head id>.json`.
pub fn head_id_of(path: &Path) -> Option<&str> {
    let name = path.file_name()?.to_str()?;
    name.strip_prefix("head.")?
        .strip_suffix(".json")
        .filter(|id| !id.is_empty())
}

/// A HULKs parameters file: a JSON object, kept whole but for the top camera's angles.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct HulksParameters {
    root: Map<String, Value>,
}

impl HulksParameters {
    /// Reads a parameters file. Refused: text that is not JSON (with its line), a root that
    /// is no object, and an object on the way to the angles that is something else.
    pub fn parse(text: &str) -> Result<Self, TeamFileError> {
        let value: Value = serde_json::from_str(text)
            .map_err(|e| TeamFileError::at(e.line(), format!("not JSON: {e}")))?;
        let Value::Object(root) = value else {
            return Err(TeamFileError::whole(
                "the file is not a JSON object: a HULKs parameters file is one, like {}",
            ));
        };
        let mut at = &root;
        for (depth, key) in TOP_ROTATIONS_KEYS[..2].iter().enumerate() {
            match at.get(*key) {
                None => break,
                Some(Value::Object(inner)) => at = inner,
                Some(_) => {
                    return Err(TeamFileError::whole(format!(
                        "{} is not a JSON object",
                        TOP_ROTATIONS_KEYS[..=depth].join(".")
                    )))
                }
            }
        }
        Ok(Self { root })
    }

    /// The top camera's angles (deg), when the file has them as three numbers.
    pub fn top_rotations_deg(&self) -> Option<[f64; 3]> {
        let mut at = &self.root;
        for key in &TOP_ROTATIONS_KEYS[..2] {
            at = at.get(*key)?.as_object()?;
        }
        match at.get(TOP_ROTATIONS_KEYS[2])?.as_array()?.as_slice() {
            [x, y, z] => Some([x.as_f64()?, y.as_f64()?, z.as_f64()?]),
            _ => None,
        }
    }

    /// These parameters with the top camera's angles for `record`.
    pub fn with_record(self, record: &CalibrationRecord) -> Result<Self, TeamFileError> {
        self.with_top_rotations_deg(top_extrinsic_rotations_deg(&record.calibration.offset))
    }

    /// These parameters with the top camera's angles set to `angles` (deg). Refuses an angle
    /// that is not finite or beyond ±[`MAX_ANGLE_DEG`] (JSON has no infinity; HULKs would
    /// not start).
    pub fn with_top_rotations_deg(mut self, angles: [f64; 3]) -> Result<Self, TeamFileError> {
        let name = TOP_ROTATIONS_KEYS.join(".");
        for (axis, value) in ["x", "y", "z"].iter().zip(angles) {
            check_angle(&format!("{name}.{axis}"), value, MAX_ANGLE_DEG, "°")?;
        }
        let mut at = &mut self.root;
        for key in &TOP_ROTATIONS_KEYS[..2] {
            let inner = at.entry(*key).or_insert_with(|| Value::Object(Map::new()));
            // parse() refused anything else on the way.
            let Value::Object(inner) = inner else {
                unreachable!("checked by parse");
            };
            at = inner;
        }
        let numbers = angles.map(|a| Value::from(a + 0.0));
        at.insert(TOP_ROTATIONS_KEYS[2].into(), Value::Array(numbers.into()));
        Ok(self)
    }

    /// The file's text: two-space indented JSON with sorted keys, as HULKs' own files.
    pub fn to_json(&self) -> String {
        let mut text = serde_json::to_string_pretty(&self.root).expect("a JSON map prints");
        text.push('\n');
        text
    }
}

#[cfg(test)]
mod tests {
    //! Each expected pose is rebuilt the way HULKs' code builds it (docs/output-formats.md,
    //! "HULKs"), from the angles read back from the written file, and compared with our
    //! `T_head_camera_nominal · T_offset`.
    use super::*;
    use crate::store::test_support::{assert_reproduced, offset, worst_over_head_poses};
    use nalgebra::Vector3;
    use std::f64::consts::FRAC_PI_2;

    fn about(axis: Vector3<f64>, rad: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), rad)
    }

    /// HULKs' `from_euler_angles(x, y, z)` (nalgebra): roll about x first, then pitch about
    /// y, then yaw about z, all about fixed axes: `Rz(z) · Ry(y) · Rx(x)`.
    fn hulks_extrinsic(deg: [f64; 3]) -> UnitQuaternion<f64> {
        let [x, y, z] = deg.map(f64::to_radians);
        about(Vector3::z(), z) * about(Vector3::y(), y) * about(Vector3::x(), x)
    }

    /// The top camera in HULKs' robot frame, in our camera axes. HULKs
    /// (crates/control/src/camera_matrix_calculator.rs, `head_to_camera`): head-to-camera
    /// = `E · Rx(-camera_pitch) · Ry(-90°) · Rx(90°)`, `camera_pitch` = -1.2°
    /// (etc/parameters/default.json, vision_top); robot-to-head is the inverse of
    /// crates/kinematics/src/forward.rs `neck_to_robot · head_to_neck` = `Rz(yaw) · Ry(pitch)`.
    /// `order` builds `E` from the angles.
    fn hulks_robot_from_camera(
        angles_deg: [f64; 3],
        head_yaw_deg: f64,
        head_pitch_deg: f64,
        order: fn([f64; 3]) -> UnitQuaternion<f64>,
    ) -> UnitQuaternion<f64> {
        let camera_pitch = (-1.2f64).to_radians();
        let head_to_camera = order(angles_deg)
            * about(Vector3::x(), -camera_pitch)
            * about(Vector3::y(), -FRAC_PI_2)
            * about(Vector3::x(), FRAC_PI_2);
        let robot_from_head = about(Vector3::z(), head_yaw_deg.to_radians())
            * about(Vector3::y(), head_pitch_deg.to_radians());
        let optical_from_ours = UnitQuaternion::from_rotation_matrix(&ours_in_optical());
        robot_from_head * head_to_camera.inverse() * optical_from_ours
    }

    /// The angles as HULKs reads them from the file written for `o`.
    fn written_and_read(o: &Offset) -> [f64; 3] {
        let text = HulksParameters::default()
            .with_top_rotations_deg(top_extrinsic_rotations_deg(o))
            .unwrap()
            .to_json();
        HulksParameters::parse(&text)
            .unwrap()
            .top_rotations_deg()
            .unwrap()
    }

    fn error_deg(o: &Offset, order: fn([f64; 3]) -> UnitQuaternion<f64>) -> f64 {
        let read = written_and_read(o);
        worst_over_head_poses(o, |yaw, pitch| {
            hulks_robot_from_camera(read, yaw, pitch, order)
        })
    }

    #[test]
    fn the_written_angles_rebuild_our_camera_pose_the_way_hulks_does() {
        assert_reproduced("HULKs", |o| error_deg(o, hulks_extrinsic));
    }

    #[test]
    fn single_axis_offsets_land_on_hulks_axes() {
        let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
        assert!(close(
            top_extrinsic_rotations_deg(&offset(0.0, 1.5, 0.0)),
            [1.5, 0.0, 0.0]
        ));
        assert!(close(
            top_extrinsic_rotations_deg(&offset(2.0, 0.0, 0.0)),
            [0.0, 2.0, 0.0]
        ));
        assert!(close(
            top_extrinsic_rotations_deg(&offset(0.0, 0.0, 0.7)),
            [0.0, 0.0, -0.7]
        ));
    }

    /// A swapped order of the three rotations, or the correction applied inverted, would
    /// be measurably wrong at these angles: the test above would catch either.
    #[test]
    fn a_wrong_order_or_sign_is_measurably_off() {
        let o = offset(2.5, -1.3, 0.7);
        let swapped: fn([f64; 3]) -> UnitQuaternion<f64> = |deg| {
            let [x, y, z] = deg.map(f64::to_radians);
            about(Vector3::x(), x) * about(Vector3::y(), y) * about(Vector3::z(), z)
        };
        let inverted: fn([f64; 3]) -> UnitQuaternion<f64> = |deg| hulks_extrinsic(deg).inverse();
        let (swapped, inverted) = (error_deg(&o, swapped), error_deg(&o, inverted));
        eprintln!("HULKs: X-Y-Z order off by {swapped}°, inverted off by {inverted}°");
        assert!(swapped > 1e-3, "{swapped}");
        assert!(inverted > 1.0, "{inverted}");
    }

    #[test]
    fn every_other_key_is_kept_and_unreadable_files_are_refused() {
        let theirs = r#"{
  "camera_matrix_parameters": {
    "calibration": {"correction_in_camera_top": [0.01, 0.02, 0.0]},
    "vision_bottom": {"extrinsic_rotations": [-2.26, -0.41, 0.0]},
    "vision_top": {"extrinsic_rotations": [-4.7, 0.0, 0.0], "focal_lengths": [0.95, 1.27]}
  },
  "player_number": "Five"
}"#;
        let written = HulksParameters::parse(theirs)
            .unwrap()
            .with_top_rotations_deg([1.0, -2.0, 0.5])
            .unwrap()
            .to_json();
        let v: Value = serde_json::from_str(&written).unwrap();
        assert_eq!(v["player_number"], "Five");
        assert_eq!(
            v["camera_matrix_parameters"]["vision_bottom"]["extrinsic_rotations"][0],
            -2.26
        );
        assert_eq!(
            v["camera_matrix_parameters"]["calibration"]["correction_in_camera_top"][1],
            0.02
        );
        assert_eq!(
            v["camera_matrix_parameters"]["vision_top"]["focal_lengths"][1],
            1.27
        );
        assert_eq!(
            v["camera_matrix_parameters"]["vision_top"]["extrinsic_rotations"],
            serde_json::json!([1.0, -2.0, 0.5])
        );

        let e = HulksParameters::parse("{\n  \"a\": 1,\n  \"b\": \n}").unwrap_err();
        assert_eq!(e.line, Some(4), "{e}");
        assert!(e.to_string().starts_with("line 4: not JSON: "), "{e}");
        let e = HulksParameters::parse("[1, 2]").unwrap_err();
        assert!(e.problem.contains("not a JSON object"), "{e}");
        let e = HulksParameters::parse(r#"{"camera_matrix_parameters": {"vision_top": 3}}"#)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "camera_matrix_parameters.vision_top is not a JSON object"
        );
    }

    #[test]
    fn angles_that_are_no_correction_are_not_written() {
        for bad in [f64::NAN, f64::INFINITY, 181.0] {
            let e = HulksParameters::default()
                .with_top_rotations_deg([0.0, bad, 0.0])
                .unwrap_err();
            assert!(
                e.problem.starts_with(
                    "camera_matrix_parameters.vision_top.extrinsic_rotations.y would be"
                ),
                "{e}"
            );
        }
        let text = HulksParameters::default()
            .with_top_rotations_deg([-0.0, 0.0, 0.0])
            .unwrap()
            .to_json();
        assert!(!text.contains("-0.0"), "{text}");
    }

    #[test]
    fn the_head_id_is_read_from_the_file_name() {
        assert_eq!(
            head_id_of(Path::new("/x/head.P0000074A04S8C700011.json")),
            Some("P0000074A04S8C700011")
        );
        assert_eq!(head_id_of(Path::new("/x/head..json")), None);
        assert_eq!(head_id_of(Path::new("/x/offsets.json")), None);
    }
}
