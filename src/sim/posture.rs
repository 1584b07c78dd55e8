//! How the simulated robot's body rests: standing ready or sitting. One posture gives the
//! joint angles the robot reports, its IMU angles and the nominal body state the true camera
//! is built from, all from the same legs through `kinematics`, so that the daemon's own
//! kinematics on the reported joints find the robot's nominal camera.

use crate::geometry::EulerZyx;
use crate::kinematics::{BodyState, LegJoints, LegPosture};
use crate::robot::lola::protocol::JOINTS;
use nalgebra::Vector3;

/// Standard gravity (m/s²), what a still accelerometer reads.
const GRAVITY: f64 = 9.81;

/// The robot standing ready or sitting on the ground.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Posture {
    /// Sitting, as it is calibrated through LoLA: feet flat, knees bent ([`SITTING_LEGS`]).
    #[default]
    Sitting,
    /// Standing ready ([`LegJoints::READY`]), as the shared-memory robot does.
    Standing,
}

/// Both legs of a sitting NAO: hip pitch -55°, knee 120°, ankle pitch -65° (within the V6's
/// knee limit of 121° and ankle limit of -68°). Hip, knee and ankle sum to 0, so with the
/// soles flat the torso is upright. Hip centre above the ground:
/// 45.19 + 102.9·cos 65° + 100·cos 55° = [`SITTING_HIP_HEIGHT_MM`].
pub const SITTING_LEGS: LegJoints = LegJoints {
    hip_yaw_pitch_deg: 0.0,
    hip_roll_deg: 0.0,
    hip_pitch_deg: -55.0,
    knee_pitch_deg: 120.0,
    ankle_pitch_deg: -65.0,
    ankle_roll_deg: 0.0,
};

/// The sitting hip height (mm), 83 mm below the ready stance's 229.08.
pub const SITTING_HIP_HEIGHT_MM: f64 = 146.035;

/// Limp arms (deg) of the left side, LoLA slots 2-6 (shoulder pitch, shoulder roll, elbow
/// yaw, elbow roll, wrist yaw), and the hand (slot 23); the right arm mirrors the rolls and
/// the elbow yaw. Sitting, the forearms rest on the thighs; standing, the arms hang.
const SITTING_ARM_DEG: [f64; 5] = [50.0, 8.0, -70.0, -40.0, 0.0];
const STANDING_ARM_DEG: [f64; 5] = [90.0, 10.0, -90.0, -30.0, 0.0];
/// Hands half open (0 closed, 1 open).
const HAND_OPEN: f32 = 0.3;

impl Posture {
    /// The posture's word in the command line: `sitting` or `standing`.
    pub fn name(self) -> &'static str {
        match self {
            Posture::Sitting => "sitting",
            Posture::Standing => "standing",
        }
    }

    /// The joints of each leg (both alike).
    pub fn legs(self) -> LegJoints {
        match self {
            Posture::Sitting => SITTING_LEGS,
            Posture::Standing => LegJoints::READY,
        }
    }

    /// Height and tilt of the torso over flat soles, from the legs.
    pub fn leg_posture(self) -> LegPosture {
        let legs = self.legs();
        LegPosture::from_legs(&legs, &legs)
    }

    /// Torso roll and pitch as the IMU reports them (rad): the legs' tilt.
    pub fn imu_angles_rad(self) -> [f32; 2] {
        let p = self.leg_posture();
        [
            p.torso_roll_deg.to_radians() as f32,
            p.torso_pitch_deg.to_radians() as f32,
        ]
    }

    /// Gravity as the accelerometer reads it in the tilted torso (m/s², z down is negative).
    pub fn accelerometer(self) -> [f32; 3] {
        let p = self.leg_posture();
        let tilt = EulerZyx::from_degrees(0.0, p.torso_pitch_deg, p.torso_roll_deg).rotation();
        let g = tilt.inverse() * Vector3::new(0.0, 0.0, -GRAVITY);
        [g.x as f32, g.y as f32, g.z as f32]
    }

    /// Every joint but the head's (slots 0 and 1 are 0), LoLA order (rad).
    pub fn joint_positions_rad(self) -> [f32; JOINTS] {
        let rad = |deg: f64| deg.to_radians() as f32;
        let mut out = [0.0f32; JOINTS];
        let l = self.legs();
        out[7] = rad(l.hip_yaw_pitch_deg);
        let leg = [
            l.hip_roll_deg,
            l.hip_pitch_deg,
            l.knee_pitch_deg,
            l.ankle_pitch_deg,
            l.ankle_roll_deg,
        ];
        for (k, deg) in leg.iter().enumerate() {
            out[8 + k] = rad(*deg);
            out[13 + k] = rad(*deg);
        }
        let arm = match self {
            Posture::Sitting => SITTING_ARM_DEG,
            Posture::Standing => STANDING_ARM_DEG,
        };
        // The right arm: shoulder roll, elbow yaw and elbow roll change sign.
        let mirror = [1.0, -1.0, -1.0, -1.0, -1.0];
        for k in 0..5 {
            out[2 + k] = rad(arm[k]);
            out[18 + k] = rad(mirror[k] * arm[k]);
        }
        out[23] = HAND_OPEN;
        out[24] = HAND_OPEN;
        out
    }

    /// The nominal body state with the head at these angles: the legs' hip height and the
    /// IMU's tilt, as the daemon computes it from the reported joints.
    pub fn body(self, head_yaw_deg: f64, head_pitch_deg: f64) -> BodyState {
        let p = self.leg_posture();
        BodyState {
            torso_roll_deg: p.torso_roll_deg,
            torso_pitch_deg: p.torso_pitch_deg,
            head_yaw_deg,
            head_pitch_deg,
            hip_height_mm: p.hip_height_mm,
        }
    }
}

impl std::str::FromStr for Posture {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "sitting" => Ok(Posture::Sitting),
            "standing" => Ok(Posture::Standing),
            _ => Err(format!("{text}: expected sitting or standing")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::DEFAULT_HIP_HEIGHT_MM;

    #[test]
    fn sitting_puts_the_hip_146_mm_high_upright_and_standing_229_08() {
        let sit = Posture::Sitting.leg_posture();
        assert!(
            (sit.hip_height_mm - SITTING_HIP_HEIGHT_MM).abs() < 1e-3,
            "{sit:?}"
        );
        assert!(sit.torso_pitch_deg.abs() < 1e-9 && sit.torso_roll_deg.abs() < 1e-9);
        let stand = Posture::Standing.leg_posture();
        assert_eq!(stand.hip_height_mm, DEFAULT_HIP_HEIGHT_MM);
        assert!(Posture::Sitting
            .imu_angles_rad()
            .iter()
            .all(|a| a.abs() < 1e-9));
        let [x, y, z] = Posture::Sitting.accelerometer();
        assert!(x.abs() < 1e-6 && y.abs() < 1e-6 && (z + 9.81).abs() < 1e-5);
    }

    #[test]
    fn joint_slots_hold_the_legs_in_lola_order_and_mirror_the_arms() {
        let j = Posture::Sitting.joint_positions_rad();
        let deg = |i: usize| f64::from(j[i]).to_degrees();
        assert!((deg(9) + 55.0).abs() < 1e-4 && (deg(14) + 55.0).abs() < 1e-4);
        assert!((deg(10) - 120.0).abs() < 1e-4 && (deg(15) - 120.0).abs() < 1e-4);
        assert!((deg(11) + 65.0).abs() < 1e-4 && (deg(16) + 65.0).abs() < 1e-4);
        assert_eq!((j[0], j[1]), (0.0, 0.0));
        assert_eq!(j[3], -j[19]);
        assert_eq!(j[2], j[18]);
        assert!(
            j[5] < 0.0 && j[21] > 0.0,
            "elbow rolls within the V6's ranges"
        );
        assert_eq!("standing".parse::<Posture>(), Ok(Posture::Standing));
        assert!("lying".parse::<Posture>().is_err());
    }
}
