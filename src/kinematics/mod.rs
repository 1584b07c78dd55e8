//! NAO V6 forward kinematics from the robot's placement on the field to its cameras, with
//! Aldebaran's link numbers (docs/nao-facts.md#kinematics). One typed function per link.
//!
//! The robot frame stands on the ground between the feet. The torso (origin at the hip
//! centre) stands [`DEFAULT_HIP_HEIGHT_MM`] above it unless leg joints say otherwise, turned
//! by the IMU roll and pitch about the hip centre.

mod legs;

pub use legs::{
    posture_over_sole, torso_from_sole, LegJoints, LegPosture, LegSide, HIP_OFFSET_Y_MM,
};

use crate::geometry::{Camera, EulerZyx, Head, Isometry, Robot, Torso, World};
use nalgebra::{UnitQuaternion, Vector3};

/// Hip centre to neck (HeadYaw joint) along the torso's z axis (mm): 85 + 126.5.
pub const HIP_TO_NECK_MM: f64 = 211.5;
/// Top camera in the head frame (mm), and its pitch (deg).
pub const TOP_CAMERA_IN_HEAD_MM: [f64; 3] = [58.71, 0.0, 63.64];
/// Nominal pitch of the top camera in the head (deg, positive looks down).
pub const TOP_CAMERA_PITCH_DEG: f64 = 1.2;
/// Bottom camera in the head frame (mm).
pub const BOTTOM_CAMERA_IN_HEAD_MM: [f64; 3] = [50.71, 0.0, 17.74];
/// Nominal pitch of the bottom camera in the head (deg).
pub const BOTTOM_CAMERA_PITCH_DEG: f64 = 39.7;
/// Thigh length (mm).
pub const THIGH_LENGTH_MM: f64 = 100.0;
/// Tibia length (mm).
pub const TIBIA_LENGTH_MM: f64 = 102.9;
/// Ankle above the sole (mm).
pub const FOOT_HEIGHT_MM: f64 = 45.19;
/// Hip centre above the ground when no leg joints are given (mm): the legs of a NAO standing
/// ready, hip pitch -25°, knee 50°, ankle pitch -25°, i.e. (100 + 102.9)·cos 25° + 45.19.
pub const DEFAULT_HIP_HEIGHT_MM: f64 = 229.08;

/// Which of the two head cameras.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraName {
    /// The upper (forehead) camera.
    #[default]
    Top,
    /// The lower (mouth) camera.
    Bottom,
}

/// Where the robot stands: the ground point between its feet and its heading (world).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// x of the ground point between the feet (mm).
    pub x_mm: f64,
    /// y of that point (mm).
    pub y_mm: f64,
    /// Heading of the robot's x axis (deg).
    pub theta_deg: f64,
}

/// The body state that moves the camera: torso tilt, head joints and hip height.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// IMU torso roll (deg).
    pub torso_roll_deg: f64,
    /// IMU torso pitch (deg), positive leans forward.
    pub torso_pitch_deg: f64,
    /// HeadYaw joint (deg), positive looks left.
    pub head_yaw_deg: f64,
    /// HeadPitch joint (deg), positive looks down.
    pub head_pitch_deg: f64,
    /// Hip centre above the ground (mm).
    pub hip_height_mm: f64,
}

impl BodyState {
    /// Standing upright at the default height with the head at these joint angles.
    pub fn standing(head_yaw_deg: f64, head_pitch_deg: f64) -> Self {
        Self {
            torso_roll_deg: 0.0,
            torso_pitch_deg: 0.0,
            head_yaw_deg,
            head_pitch_deg,
            hip_height_mm: DEFAULT_HIP_HEIGHT_MM,
        }
    }
}

/// The robot's ground frame in the world.
pub fn world_from_robot(p: &Placement) -> Isometry<World, Robot> {
    Isometry::from_parts(
        Vector3::new(p.x_mm, p.y_mm, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), p.theta_deg.to_radians()),
    )
}

/// The torso at the hip centre, tilted by the IMU angles about it.
pub fn robot_from_torso(b: &BodyState) -> Isometry<Robot, Torso> {
    let tilt = EulerZyx::from_degrees(0.0, b.torso_pitch_deg, b.torso_roll_deg).rotation();
    Isometry::from_parts(Vector3::new(0.0, 0.0, b.hip_height_mm), tilt)
}

/// The head after the neck's yaw and pitch joints.
pub fn torso_from_head(b: &BodyState) -> Isometry<Torso, Head> {
    let joints = EulerZyx::from_degrees(b.head_yaw_deg, b.head_pitch_deg, 0.0).rotation();
    Isometry::from_parts(Vector3::new(0.0, 0.0, HIP_TO_NECK_MM), joints)
}

/// A camera in the head, as mounted by design.
pub fn head_from_camera(camera: CameraName) -> Isometry<Head, Camera> {
    let (p, pitch) = match camera {
        CameraName::Top => (TOP_CAMERA_IN_HEAD_MM, TOP_CAMERA_PITCH_DEG),
        CameraName::Bottom => (BOTTOM_CAMERA_IN_HEAD_MM, BOTTOM_CAMERA_PITCH_DEG),
    };
    Isometry::from_parts(
        Vector3::from(p),
        EulerZyx::from_degrees(0.0, pitch, 0.0).rotation(),
    )
}

/// A camera pose split at the torso, so that a correction of the torso's tilt (an IMU that
/// reads a little off, a bent hip) can be fitted between the two halves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorsoSplit {
    /// The torso (at the hip centre, IMU tilt applied) in the world.
    pub world_from_torso: Isometry<World, Torso>,
    /// The camera in the torso, through the head joints and the camera mount.
    pub torso_from_camera: Isometry<Torso, Camera>,
}

impl TorsoSplit {
    /// The split of the nominal camera pose.
    pub fn of(placement: &Placement, body: &BodyState, camera: CameraName) -> Self {
        Self {
            world_from_torso: world_from_robot(placement) * robot_from_torso(body),
            torso_from_camera: torso_from_head(body) * head_from_camera(camera),
        }
    }

    /// The camera pose with the torso turned by `correction` (in the torso frame).
    pub fn world_from_camera(
        &self,
        correction: &Isometry<Torso, Torso>,
    ) -> Isometry<World, Camera> {
        self.world_from_torso * *correction * self.torso_from_camera
    }
}

/// The nominal camera pose in the world.
pub fn world_from_camera(
    placement: &Placement,
    body: &BodyState,
    camera: CameraName,
) -> Isometry<World, Camera> {
    world_from_robot(placement)
        * robot_from_torso(body)
        * torso_from_head(body)
        * head_from_camera(camera)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::PoseRecord;

    #[test]
    fn standing_robot_top_camera_sits_above_the_neck() {
        let p = Placement {
            x_mm: -2000.0,
            y_mm: 300.0,
            theta_deg: 180.0,
        };
        let pose = PoseRecord::of(&world_from_camera(
            &p,
            &BodyState::standing(0.0, 0.0),
            CameraName::Top,
        ));
        // 58.71 mm ahead of the neck, facing -x.
        assert!((pose.x_mm - (-2000.0 - 58.71)).abs() < 1e-9);
        assert!((pose.z_mm - (DEFAULT_HIP_HEIGHT_MM + HIP_TO_NECK_MM + 63.64)).abs() < 1e-9);
        assert!((pose.yaw_deg.abs() - 180.0).abs() < 1e-9);
        assert!((pose.pitch_deg - 1.2).abs() < 1e-9);
    }

    #[test]
    fn head_pitch_adds_to_camera_pitch_and_yaw_to_heading() {
        let p = Placement {
            x_mm: 0.0,
            y_mm: 0.0,
            theta_deg: 30.0,
        };
        let pose = PoseRecord::of(&world_from_camera(
            &p,
            &BodyState::standing(10.0, 15.0),
            CameraName::Top,
        ));
        assert!((pose.yaw_deg - 40.0).abs() < 1e-9);
        assert!((pose.pitch_deg - 16.2).abs() < 1e-9);
        assert!(pose.roll_deg.abs() < 1e-9);
    }
}
