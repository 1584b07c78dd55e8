//! NaoTH's `CameraMatrixOffset.cfg`: a GLib key file whose group `[CameraMatrixOffset]`
//! holds the camera, head and body corrections NaoTH's kinematics applies, in radians:
//! ```text
//! [CameraMatrixOffset]
//! body_rot.x=0
//! body_rot.y=0
//! cam_rotnaoth::CameraInfo::Bottom.x=-0.0374877
//! cam_rotnaoth::CameraInfo::Top.x=0.012
//! cam_rotnaoth::CameraInfo::Top.y=-0.0207
//! cam_rotnaoth::CameraInfo::Top.z=0.0157
//! head_rot.x=0
//! ```
//! (the odd key names are how NaoTH's parameter registration spells `cam_rot[Top].x`).
//! NaoTH builds the top camera in the head as
//! `translate(camera) · Rz(z) · Ry(tilt + y) · Rx(x)` with the nominal `tilt` of 1.2°, in
//! our camera axes (x forward, y left, z up). So the Z-Y-X angles of `Ry(tilt) · R_offset`
//! are written, minus the tilt on y. We do not measure the bottom camera: its keys are kept,
//! as are all other keys, groups and comments. docs/output-formats.md has the sources and
//! what is written for the head and body corrections.

use super::team_file::{check_angle, number, TeamFileError};
use super::CalibrationRecord;
use crate::geometry::{EulerZyx, Offset};
use crate::kinematics::TOP_CAMERA_PITCH_DEG;
use std::f64::consts::PI;

/// The group NaoTH reads the corrections from.
pub const GROUP: &str = "CameraMatrixOffset";
/// The top camera's keys, x, y, z (rad).
pub const TOP_KEYS: [&str; 3] = [
    "cam_rotnaoth::CameraInfo::Top.x",
    "cam_rotnaoth::CameraInfo::Top.y",
    "cam_rotnaoth::CameraInfo::Top.z",
];
/// The head correction's keys, x, y, z (rad): written as zero.
pub const HEAD_KEYS: [&str; 3] = ["head_rot.x", "head_rot.y", "head_rot.z"];
/// The body correction's keys, x (roll) and y (pitch) (rad).
pub const BODY_KEYS: [&str; 2] = ["body_rot.x", "body_rot.y"];
/// Largest angle read or written (rad): anything larger is no correction.
pub const MAX_ANGLE_RAD: f64 = PI;

/// NaoTH's top-camera `[x, y, z]` (rad) that turn the camera as `offset` does.
pub fn top_camera_rotation_rad(offset: &Offset) -> [f64; 3] {
    let tilted = EulerZyx::from_degrees(0.0, TOP_CAMERA_PITCH_DEG, 0.0).rotation()
        * EulerZyx::from_degrees(offset.yaw_deg, offset.pitch_deg, offset.roll_deg).rotation();
    let EulerZyx { yaw, pitch, roll } = EulerZyx::of(&tilted);
    [roll, pitch - TOP_CAMERA_PITCH_DEG.to_radians(), yaw]
}

/// One line of the file, kept as it was unless its value is replaced.
#[derive(Debug, Clone, PartialEq)]
enum Line {
    /// `[name]`.
    Group(String),
    /// `key=value`, with the line as written.
    Entry {
        key: String,
        value: String,
        text: String,
    },
    /// A blank line or a `#` comment.
    Other(String),
}

/// A NaoTH key file: its lines in order, so that everything we do not write stays as it was.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NaothOffsets {
    lines: Vec<Line>,
}

impl NaothOffsets {
    /// Reads a key file. Refused with its line: a line that is no `[group]`, `key=value`,
    /// comment or blank; a key before the first group; a correction in [`GROUP`] that is not
    /// a finite angle within ±π (we would keep it, and NaoTH would turn a camera by it).
    pub fn parse(text: &str) -> Result<Self, TeamFileError> {
        let mut lines = Vec::new();
        let mut group: Option<String> = None;
        for (i, raw) in text.lines().enumerate() {
            let n = i + 1;
            let trimmed = raw.trim();
            let line = if trimmed.is_empty() || trimmed.starts_with('#') {
                Line::Other(raw.to_string())
            } else if let Some(name) = trimmed.strip_prefix('[') {
                let name = name.strip_suffix(']').filter(|n| !n.contains(['[', ']']));
                let name = name.ok_or_else(|| {
                    TeamFileError::at(
                        n,
                        format!("expected a group like [{GROUP}], found {trimmed}"),
                    )
                })?;
                group = Some(name.to_string());
                Line::Group(name.to_string())
            } else if let Some((key, value)) = trimmed.split_once('=') {
                let (key, value) = (key.trim(), value.trim());
                if group.is_none() {
                    return Err(TeamFileError::at(
                        n,
                        format!("{key} comes before any group: start the file with [{GROUP}]"),
                    ));
                }
                if group.as_deref() == Some(GROUP) && is_correction(key) {
                    let angle = value
                        .parse::<f64>()
                        .ok()
                        .filter(|v| check_angle(key, *v, MAX_ANGLE_RAD, " rad").is_ok());
                    if angle.is_none() {
                        return Err(TeamFileError::at(
                            n,
                            format!(
                                "{key}={value}: expected a finite angle within ±π in radians, \
                                 like 0.0123"
                            ),
                        ));
                    }
                }
                Line::Entry {
                    key: key.to_string(),
                    value: value.to_string(),
                    text: raw.to_string(),
                }
            } else {
                return Err(TeamFileError::at(
                    n,
                    format!("expected [group], key=value or a # comment, found {trimmed}"),
                ));
            };
            lines.push(line);
        }
        Ok(Self { lines })
    }

    /// The value of `key` in [`GROUP`], as written.
    pub fn value(&self, key: &str) -> Option<&str> {
        let mut in_group = false;
        self.lines.iter().find_map(|line| match line {
            Line::Group(name) => {
                in_group = name == GROUP;
                None
            }
            Line::Entry { key: k, value, .. } if in_group && k == key => Some(value.as_str()),
            _ => None,
        })
    }

    /// These offsets with the top camera of `record`, the head correction zero and the body
    /// correction as fitted (zero without one): our offset was measured against a head and
    /// torso without NaoTH's corrections, so keeping them would turn the top camera twice.
    pub fn with_record(self, record: &CalibrationRecord) -> Result<Self, TeamFileError> {
        let top = top_camera_rotation_rad(&record.calibration.offset);
        let body = record.calibration.body.map_or([0.0; 2], |b| {
            [b.roll_deg.to_radians(), b.pitch_deg.to_radians()]
        });
        let values = TOP_KEYS
            .iter()
            .zip(top)
            .chain(HEAD_KEYS.iter().zip([0.0; 3]))
            .chain(BODY_KEYS.iter().zip(body));
        let mut out = self;
        for (key, value) in values {
            check_angle(key, value, MAX_ANGLE_RAD, " rad")?;
            out.set(key, &number(value));
        }
        Ok(out)
    }

    /// Sets `key` in [`GROUP`]: in place where it is, else at the end of the group's last
    /// entry (a new group at the end when there is none).
    fn set(&mut self, key: &str, value: &str) {
        let mut in_group = false;
        let mut last_of_group = None;
        for (i, line) in self.lines.iter_mut().enumerate() {
            match line {
                Line::Group(name) => {
                    in_group = name == GROUP;
                    if in_group {
                        last_of_group = Some(i);
                    }
                }
                Line::Entry {
                    key: k,
                    value: v,
                    text,
                } if in_group => {
                    if k == key {
                        *v = value.to_string();
                        *text = format!("{key}={value}");
                        return;
                    }
                    last_of_group = Some(i);
                }
                _ => {}
            }
        }
        let entry = Line::Entry {
            key: key.to_string(),
            value: value.to_string(),
            text: format!("{key}={value}"),
        };
        match last_of_group {
            Some(i) => self.lines.insert(i + 1, entry),
            None => {
                if !self.lines.is_empty() {
                    self.lines.push(Line::Other(String::new()));
                }
                self.lines.push(Line::Group(GROUP.to_string()));
                self.lines.push(entry);
            }
        }
    }

    /// The file's text, one line each, ending in a line break.
    pub fn to_cfg(&self) -> String {
        let mut text = String::new();
        for line in &self.lines {
            match line {
                Line::Group(name) => text.push_str(&format!("[{name}]")),
                Line::Entry { text: t, .. } | Line::Other(t) => text.push_str(t),
            }
            text.push('\n');
        }
        text
    }
}

/// A key whose value NaoTH reads as a correction angle.
fn is_correction(key: &str) -> bool {
    ["cam_rot", "head_rot", "body_rot", "correctionOffset"]
        .iter()
        .any(|p| key.starts_with(p))
}

#[cfg(test)]
mod tests {
    //! Each expected pose is rebuilt the way NaoTH's code builds it (docs/output-formats.md,
    //! "NaoTH"), from the values read back from the written file, and compared with our
    //! `T_head_camera_nominal · T_offset`.
    use super::*;
    use crate::calibration::BodyCorrection;
    use crate::store::test_support::{
        assert_reproduced, offset, record_of as record, worst_over_head_poses,
    };
    use nalgebra::{UnitQuaternion, Vector3};

    fn rot(axis: Vector3<f64>, rad: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), rad)
    }

    /// NaoTH's top camera in the torso (rotation), from the file's values. NaoTH
    /// (NaoTHSoccer/Source/Tools/CameraGeometry.cpp, `calculateCameraMatrixFromChestPose`;
    /// Pose3D's rotateX/Y/Z multiply from the right, Tools/Math/RotationMatrix.cpp):
    /// `Rz(headYaw + head.z) · Ry(headPitch + head.y) · Rx(head.x) · translate ·
    /// Rz(cam.z) · Ry(cam.y + 1.2°) · Rx(cam.x)` (the 1.2° of Config/general/RobotDimensions.cfg,
    /// cameraTransTop.rotationY). `order` builds the camera's part.
    fn naoth_torso_from_camera(
        file: &NaothOffsets,
        head_yaw_deg: f64,
        head_pitch_deg: f64,
        order: fn([f64; 3], f64) -> UnitQuaternion<f64>,
    ) -> UnitQuaternion<f64> {
        let read = |key: &str| file.value(key).unwrap().parse::<f64>().unwrap();
        let [cx, cy, cz] = TOP_KEYS.map(read);
        let [hx, hy, hz] = HEAD_KEYS.map(read);
        rot(Vector3::z(), head_yaw_deg.to_radians() + hz)
            * rot(Vector3::y(), head_pitch_deg.to_radians() + hy)
            * rot(Vector3::x(), hx)
            * order([cx, cy, cz], 1.2f64.to_radians())
    }

    fn naoth_camera(c: [f64; 3], tilt: f64) -> UnitQuaternion<f64> {
        rot(Vector3::z(), c[2]) * rot(Vector3::y(), c[1] + tilt) * rot(Vector3::x(), c[0])
    }

    fn error_deg(o: &Offset, order: fn([f64; 3], f64) -> UnitQuaternion<f64>) -> f64 {
        let theirs = "[CameraMatrixOffset]\nhead_rot.x=0.03\nhead_rot.y=-0.04\n";
        let text = NaothOffsets::parse(theirs)
            .unwrap()
            .with_record(&record(*o, None))
            .unwrap()
            .to_cfg();
        let file = NaothOffsets::parse(&text).unwrap();
        worst_over_head_poses(o, |yaw, pitch| {
            naoth_torso_from_camera(&file, yaw, pitch, order)
        })
    }

    #[test]
    fn the_written_values_rebuild_our_camera_pose_the_way_naoth_does() {
        assert_reproduced("NaoTH", |o| error_deg(o, naoth_camera));
    }

    #[test]
    fn a_wrong_order_or_place_of_the_tilt_is_measurably_off() {
        let o = offset(2.5, -1.3, 0.7);
        let swapped: fn([f64; 3], f64) -> UnitQuaternion<f64> = |c, tilt| {
            rot(Vector3::x(), c[0]) * rot(Vector3::y(), c[1] + tilt) * rot(Vector3::z(), c[2])
        };
        let tilt_first: fn([f64; 3], f64) -> UnitQuaternion<f64> = |c, tilt| {
            rot(Vector3::y(), tilt)
                * rot(Vector3::z(), c[2])
                * rot(Vector3::y(), c[1])
                * rot(Vector3::x(), c[0])
        };
        let (swapped, tilt_first) = (error_deg(&o, swapped), error_deg(&o, tilt_first));
        eprintln!("NaoTH: X-Y-Z order off by {swapped}°, tilt first off by {tilt_first}°");
        assert!(swapped > 1e-3, "{swapped}");
        assert!(tilt_first > 1e-3, "{tilt_first}");
    }

    #[test]
    fn single_axis_offsets_land_on_naoth_axes() {
        let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
        let rad = |d: f64| d.to_radians();
        assert!(close(
            top_camera_rotation_rad(&offset(0.0, 1.5, 0.0)),
            [0.0, rad(1.5), 0.0]
        ));
        assert!(close(
            top_camera_rotation_rad(&offset(0.0, 0.0, -0.7)),
            [rad(-0.7), 0.0, 0.0]
        ));
        // Yaw and roll about the tilted axes come out as a little of each.
        let [x, y, z] = top_camera_rotation_rad(&offset(2.0, 0.0, 0.0));
        assert!(
            (z - rad(2.0)).abs() < 1e-3 && x.abs() < 1e-3 && y.abs() < 1e-4,
            "{x} {y} {z}"
        );
    }

    #[test]
    fn other_keys_groups_and_comments_are_kept() {
        let theirs = "# calibrated 2024\n[CameraMatrixOffset]\nbody_rot.x=-0.00287668\n\
                      cam_rotnaoth::CameraInfo::Bottom.x=-0.0374877\n\
                      cam_rotnaoth::CameraInfo::Bottom.y=-0.044533\n\
                      cam_rotnaoth::CameraInfo::Top.y=-0.0722012\n\
                      correctionOffsetnaoth::CameraInfo::Top.x=0\n\n[Other]\nkey = some value\n";
        let body = BodyCorrection {
            roll_deg: 0.2,
            pitch_deg: -0.4,
            sigma_roll_deg: 0.01,
            sigma_pitch_deg: 0.01,
        };
        let text = NaothOffsets::parse(theirs)
            .unwrap()
            .with_record(&record(offset(0.0, 1.5, 0.0), Some(body)))
            .unwrap()
            .to_cfg();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "# calibrated 2024");
        assert!(
            lines.contains(&"cam_rotnaoth::CameraInfo::Bottom.x=-0.0374877"),
            "{text}"
        );
        assert!(
            lines.contains(&"correctionOffsetnaoth::CameraInfo::Top.x=0"),
            "{text}"
        );
        assert!(lines.contains(&"key = some value"), "{text}");
        assert!(lines.contains(&"head_rot.z=0"), "{text}");
        let file = NaothOffsets::parse(&text).unwrap();
        let top_y: f64 = file.value(TOP_KEYS[1]).unwrap().parse().unwrap();
        assert!((top_y - 1.5f64.to_radians()).abs() < 1e-12);
        let body_x: f64 = file.value(BODY_KEYS[0]).unwrap().parse().unwrap();
        assert!((body_x - 0.2f64.to_radians()).abs() < 1e-15);
        // The top camera's y is replaced where it was, the new keys follow the group's last.
        let at = |k: &str| lines.iter().position(|l| l.starts_with(k)).unwrap();
        assert!(at(TOP_KEYS[1]) < at("correctionOffset"));
        assert!(at(TOP_KEYS[0]) < at("[Other]"));
        // Without a file: the group alone.
        let fresh = NaothOffsets::default()
            .with_record(&record(Offset::ZERO, None))
            .unwrap()
            .to_cfg();
        assert!(
            fresh.starts_with("[CameraMatrixOffset]\ncam_rotnaoth::CameraInfo::Top.x=0\n"),
            "{fresh}"
        );
    }

    #[test]
    fn unreadable_files_are_refused_with_their_line() {
        let e = NaothOffsets::parse("head_rot.x=0\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "line 1: head_rot.x comes before any group: start the file with [CameraMatrixOffset]"
        );
        let e = NaothOffsets::parse("[CameraMatrixOffset]\nhead_rot.x 0\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "line 2: expected [group], key=value or a # comment, found head_rot.x 0"
        );
        for bad in ["nan", "inf", "4", "0,01", ""] {
            let text =
                format!("[CameraMatrixOffset]\n\ncam_rotnaoth::CameraInfo::Bottom.y={bad}\n");
            let e = NaothOffsets::parse(&text).unwrap_err();
            assert_eq!(e.line, Some(3), "{bad}: {e}");
            assert!(
                e.problem.contains("expected a finite angle within ±π"),
                "{e}"
            );
        }
        // Another group's values are not ours to judge.
        assert!(NaothOffsets::parse("[Other]\ncam_rot.x=nan\n").is_ok());
        let e = NaothOffsets::parse("[CameraMatrixOffset\n").unwrap_err();
        assert_eq!(e.line, Some(1));
    }

    #[test]
    fn a_calibration_that_is_no_finite_correction_is_not_written() {
        for bad in [f64::NAN, f64::INFINITY] {
            let e = NaothOffsets::default()
                .with_record(&record(offset(0.0, bad, 0.0), None))
                .unwrap_err();
            assert!(e.problem.contains("would be"), "{e}");
        }
    }
}
