//! Euler angles exactly as docs/conventions.md#angles defines them:
//! R = Rz(yaw) · Ry(pitch) · Rx(roll), intrinsic Z-Y'-X''. With our camera axes (x forward,
//! y left, z up) a positive pitch looks down, a positive yaw looks left and a positive roll
//! turns the camera clockwise as seen from behind it.

use nalgebra::{Rotation3, UnitQuaternion, Vector3};

/// Yaw, pitch, roll in radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EulerZyx {
    /// Rotation about z (rad).
    pub yaw: f64,
    /// Rotation about the once-turned y (rad).
    pub pitch: f64,
    /// Rotation about the twice-turned x (rad).
    pub roll: f64,
}

impl EulerZyx {
    /// From degrees, the unit of every file a person reads.
    pub fn from_degrees(yaw_deg: f64, pitch_deg: f64, roll_deg: f64) -> Self {
        Self {
            yaw: yaw_deg.to_radians(),
            pitch: pitch_deg.to_radians(),
            roll: roll_deg.to_radians(),
        }
    }

    /// `[yaw, pitch, roll]` in degrees.
    pub fn to_degrees(self) -> [f64; 3] {
        [
            self.yaw.to_degrees(),
            self.pitch.to_degrees(),
            self.roll.to_degrees(),
        ]
    }

    /// The rotation Rz(yaw) · Ry(pitch) · Rx(roll).
    pub fn rotation(self) -> UnitQuaternion<f64> {
        let rz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw);
        let ry = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), self.pitch);
        let rx = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), self.roll);
        rz * ry * rx
    }

    /// The angles of a rotation; pitch in [-90°, 90°].
    pub fn of(rotation: &UnitQuaternion<f64>) -> Self {
        let m: Rotation3<f64> = rotation.to_rotation_matrix();
        let m = m.matrix();
        // R = Rz Ry Rx: m20 = -sin(pitch), m21 = cos(pitch) sin(roll), m22 = cos(pitch) cos(roll),
        // m10 = sin(yaw) cos(pitch), m00 = cos(yaw) cos(pitch).
        let pitch = (-m[(2, 0)]).clamp(-1.0, 1.0).asin();
        let roll = m[(2, 1)].atan2(m[(2, 2)]);
        let yaw = m[(1, 0)].atan2(m[(0, 0)]);
        Self { yaw, pitch, roll }
    }
}

/// The angle of the rotation between two orientations (rad): |angle(a⁻¹ · b)|.
pub fn rotation_angle_between(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    (a.inverse() * b).angle()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positive_pitch_looks_down_and_positive_yaw_looks_left() {
        let forward = Vector3::x();
        let down = EulerZyx::from_degrees(0.0, 10.0, 0.0).rotation() * forward;
        assert!(
            down.z < 0.0,
            "positive pitch must tilt the optical axis down: {down:?}"
        );
        let left = EulerZyx::from_degrees(10.0, 0.0, 0.0).rotation() * forward;
        assert!(
            left.y > 0.0,
            "positive yaw must turn the optical axis left: {left:?}"
        );
        // Clockwise roll seen from behind: the image-up axis (z) tips toward the right (-y).
        let up = EulerZyx::from_degrees(0.0, 0.0, 10.0).rotation() * Vector3::z();
        assert!(
            up.y < 0.0,
            "positive roll must turn image-up to the right: {up:?}"
        );
    }

    #[test]
    fn angles_round_trip_through_the_rotation() {
        for &(y, p, r) in &[
            (30.0, 20.0, -5.0),
            (-170.0, -60.0, 80.0),
            (180.0, 10.0, 0.0),
        ] {
            let e = EulerZyx::from_degrees(y, p, r);
            let back = EulerZyx::of(&e.rotation());
            let d = rotation_angle_between(&e.rotation(), &back.rotation());
            assert!(
                d < 1e-12,
                "({y},{p},{r}) came back as {:?}",
                back.to_degrees()
            );
        }
    }

    #[test]
    fn order_is_yaw_then_pitch_then_roll() {
        let e = EulerZyx::from_degrees(90.0, 30.0, 0.0);
        // Yaw first turns x to +y, then pitch tilts it down about the turned y axis.
        let axis = e.rotation() * Vector3::x();
        assert!((axis - Vector3::new(0.0, 30f64.to_radians().cos(), -0.5)).norm() < 1e-12);
    }
}
