//! NAO V6 leg kinematics: how high the hip centre stands above the ground and how the legs
//! tilt the torso, from the leg joint angles (LoLA names, docs/nao-facts.md#kinematics).
//!
//! Each leg is the chain hip centre → hip (HipOffsetY 50 mm to the side) → HipYawPitch (about
//! the axis tilted 45° in the y-z plane, (0, 1, -1)/√2 on the left and (0, 1, 1)/√2 on the
//! right) → HipRoll (x) → HipPitch (y) → thigh 100 mm → KneePitch (y) → tibia 102.9 mm →
//! AnklePitch (y) → AnkleRoll (x) → sole 45.19 mm below the ankle. Joint angles follow the
//! right-hand rule about the joint axis, as on the NAO: a negative HipPitch swings the leg
//! forward, a positive KneePitch bends the knee.
//!
//! With the sole flat on the ground the chain gives the hip centre's height above the ground
//! and the torso's roll and pitch relative to the ground. [`LegPosture::from_legs`] averages
//! both legs; when one foot is lifted that average is wrong, which is why the scene's IMU
//! angles, when given, take precedence over the tilt computed here.
//!
//! In the sagittal plane alone (roll and yaw-pitch zero) the height is
//! `FootHeight + Tibia·cos(ankle) + Thigh·cos(knee + ankle)`: straight legs give
//! 45.19 + 100 + 102.9 = 248.09 mm, the ready stance (hip -25°, knee 50°, ankle -25°) gives
//! [`DEFAULT_HIP_HEIGHT_MM`] = 229.08 mm.
//!
//! Known limit: the horizontal shift of the hip centre over the feet (a few mm in normal
//! stances) is neglected; the robot's placement is taken as the point below the hip centre.

use super::{DEFAULT_HIP_HEIGHT_MM, FOOT_HEIGHT_MM, THIGH_LENGTH_MM, TIBIA_LENGTH_MM};
use crate::geometry::EulerZyx;
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

/// Hip joint to the side of the hip centre (mm), +y for the left leg.
pub const HIP_OFFSET_Y_MM: f64 = 50.0;

/// The angles of one leg's joints (deg), LoLA's `LHipYawPitch` … `LAnkleRoll`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegJoints {
    /// HipYawPitch (deg); one motor drives both legs on the NAO.
    pub hip_yaw_pitch_deg: f64,
    /// HipRoll (deg), about x.
    pub hip_roll_deg: f64,
    /// HipPitch (deg), about y; negative swings the leg forward.
    pub hip_pitch_deg: f64,
    /// KneePitch (deg), positive bends the knee.
    pub knee_pitch_deg: f64,
    /// AnklePitch (deg), about y.
    pub ankle_pitch_deg: f64,
    /// AnkleRoll (deg), about x.
    pub ankle_roll_deg: f64,
}

impl LegJoints {
    /// The NAO's ready stance: hip pitch -25°, knee 50°, ankle pitch -25°.
    pub const READY: LegJoints = LegJoints {
        hip_yaw_pitch_deg: 0.0,
        hip_roll_deg: 0.0,
        hip_pitch_deg: -25.0,
        knee_pitch_deg: 50.0,
        ankle_pitch_deg: -25.0,
        ankle_roll_deg: 0.0,
    };
}

/// Which leg.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LegSide {
    /// The robot's left leg (+y).
    Left,
    /// The robot's right leg (-y).
    Right,
}

/// What the legs say about the torso: its height and tilt above flat ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegPosture {
    /// Hip centre above the ground (mm).
    pub hip_height_mm: f64,
    /// Torso roll relative to the ground (deg).
    pub torso_roll_deg: f64,
    /// Torso pitch relative to the ground (deg), positive leans forward.
    pub torso_pitch_deg: f64,
}

impl LegPosture {
    /// Standing ready without leg joints: [`DEFAULT_HIP_HEIGHT_MM`], upright.
    pub const DEFAULT: LegPosture = LegPosture {
        hip_height_mm: DEFAULT_HIP_HEIGHT_MM,
        torso_roll_deg: 0.0,
        torso_pitch_deg: 0.0,
    };

    /// The average of both legs, each with its sole flat on the ground. The ready stance is
    /// [`LegPosture::DEFAULT`] exactly, so that a recorded robot standing ready and one given
    /// without legs stand alike to the last bit.
    pub fn from_legs(left: &LegJoints, right: &LegJoints) -> Self {
        if *left == LegJoints::READY && *right == LegJoints::READY {
            return Self::DEFAULT;
        }
        let l = posture_over_sole(left, LegSide::Left);
        let r = posture_over_sole(right, LegSide::Right);
        Self {
            hip_height_mm: (l.hip_height_mm + r.hip_height_mm) / 2.0,
            torso_roll_deg: (l.torso_roll_deg + r.torso_roll_deg) / 2.0,
            torso_pitch_deg: (l.torso_pitch_deg + r.torso_pitch_deg) / 2.0,
        }
    }
}

/// The sole of one leg in the hip-centre (torso) frame.
pub fn torso_from_sole(joints: &LegJoints, side: LegSide) -> Isometry3<f64> {
    let (y, axis) = match side {
        LegSide::Left => (HIP_OFFSET_Y_MM, Vector3::new(0.0, 1.0, -1.0)),
        LegSide::Right => (-HIP_OFFSET_Y_MM, Vector3::new(0.0, 1.0, 1.0)),
    };
    let rot = |axis: Unit<Vector3<f64>>, deg: f64| {
        Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&axis, deg.to_radians()),
        )
    };
    let down = |mm: f64| Isometry3::translation(0.0, 0.0, -mm);
    Isometry3::translation(0.0, y, 0.0)
        * rot(Unit::new_normalize(axis), joints.hip_yaw_pitch_deg)
        * rot(Vector3::x_axis(), joints.hip_roll_deg)
        * rot(Vector3::y_axis(), joints.hip_pitch_deg)
        * down(THIGH_LENGTH_MM)
        * rot(Vector3::y_axis(), joints.knee_pitch_deg)
        * down(TIBIA_LENGTH_MM)
        * rot(Vector3::y_axis(), joints.ankle_pitch_deg)
        * rot(Vector3::x_axis(), joints.ankle_roll_deg)
        * down(FOOT_HEIGHT_MM)
}

/// Height and tilt of the torso when this leg's sole lies flat on the ground.
pub fn posture_over_sole(joints: &LegJoints, side: LegSide) -> LegPosture {
    // The ground frame is the sole's: the torso's pose in it is the inverse chain.
    let sole_from_torso = torso_from_sole(joints, side).inverse();
    let [_, pitch_deg, roll_deg] = EulerZyx::of(&sole_from_torso.rotation).to_degrees();
    LegPosture {
        hip_height_mm: sole_from_torso.translation.vector.z,
        torso_roll_deg: roll_deg,
        torso_pitch_deg: pitch_deg,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_legs_put_the_hip_248_09_mm_high() {
        let p = LegPosture::from_legs(&LegJoints::default(), &LegJoints::default());
        assert!((p.hip_height_mm - 248.09).abs() < 1e-9, "{p:?}");
        assert!(p.torso_pitch_deg.abs() < 1e-9 && p.torso_roll_deg.abs() < 1e-9);
    }

    #[test]
    fn ready_stance_gives_the_default_hip_height_upright() {
        let p = LegPosture::from_legs(&LegJoints::READY, &LegJoints::READY);
        assert!(
            (p.hip_height_mm - DEFAULT_HIP_HEIGHT_MM).abs() < 0.01,
            "{p:?}"
        );
        assert!(p.torso_pitch_deg.abs() < 1e-9 && p.torso_roll_deg.abs() < 1e-9);
    }

    #[test]
    fn sagittal_chain_matches_the_documented_formula() {
        let j = LegJoints {
            hip_pitch_deg: -40.0,
            knee_pitch_deg: 70.0,
            ankle_pitch_deg: -35.0,
            ..LegJoints::default()
        };
        let p = posture_over_sole(&j, LegSide::Left);
        let a = 35.0_f64.to_radians();
        let k = 70.0_f64.to_radians();
        let expected = FOOT_HEIGHT_MM + TIBIA_LENGTH_MM * a.cos() + THIGH_LENGTH_MM * (k - a).cos();
        assert!((p.hip_height_mm - expected).abs() < 1e-9, "{p:?}");
        // hip + knee + ankle = -5°: the sole is flat only if the torso leans 5° forward.
        assert!((p.torso_pitch_deg - 5.0).abs() < 1e-9, "{p:?}");
    }

    #[test]
    fn mirrored_hip_yaw_pitch_tilts_both_legs_alike_without_roll() {
        let j = LegJoints {
            hip_yaw_pitch_deg: -10.0,
            ..LegJoints::READY
        };
        let l = posture_over_sole(&j, LegSide::Left);
        let r = posture_over_sole(&j, LegSide::Right);
        assert!((l.hip_height_mm - r.hip_height_mm).abs() < 1e-9);
        assert!((l.torso_pitch_deg - r.torso_pitch_deg).abs() < 1e-9);
        assert!((l.torso_roll_deg + r.torso_roll_deg).abs() < 1e-9);
        let both = LegPosture::from_legs(&j, &j);
        assert!(both.torso_roll_deg.abs() < 1e-9);
    }
}
