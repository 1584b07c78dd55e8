//! The pose and offset records of the files a person reads (mm and degrees), and their
//! conversion to transforms.

use super::euler::EulerZyx;
use super::frames::{Camera, Isometry, World};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A `world_from_camera` pose as files write it (docs/conventions.md#poses).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseRecord {
    /// Optical centre x in the world (mm).
    pub x_mm: f64,
    /// Optical centre y in the world (mm).
    pub y_mm: f64,
    /// Optical centre height (mm).
    pub z_mm: f64,
    /// Yaw of R_world_camera (deg).
    pub yaw_deg: f64,
    /// Pitch of R_world_camera (deg), positive looks down.
    pub pitch_deg: f64,
    /// Roll of R_world_camera (deg).
    pub roll_deg: f64,
}

impl PoseRecord {
    /// The transform this record describes.
    pub fn to_isometry(&self) -> Isometry<World, Camera> {
        let rotation = EulerZyx::from_degrees(self.yaw_deg, self.pitch_deg, self.roll_deg);
        Isometry::from_parts(
            Vector3::new(self.x_mm, self.y_mm, self.z_mm),
            rotation.rotation(),
        )
    }

    /// The record of a transform.
    pub fn of(world_from_camera: &Isometry<World, Camera>) -> Self {
        let t = world_from_camera.inner.translation.vector;
        let [yaw_deg, pitch_deg, roll_deg] =
            EulerZyx::of(&world_from_camera.inner.rotation).to_degrees();
        Self {
            x_mm: t.x,
            y_mm: t.y,
            z_mm: t.z,
            yaw_deg,
            pitch_deg,
            roll_deg,
        }
    }
}

/// A camera offset (docs/conventions.md#offsets):
/// T_world_camera_true = T_world_camera_nominal · T_offset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Offset {
    /// Yaw of R_offset (deg).
    pub yaw_deg: f64,
    /// Pitch of R_offset (deg).
    pub pitch_deg: f64,
    /// Roll of R_offset (deg).
    pub roll_deg: f64,
    /// t_offset in the nominal camera frame (mm).
    pub translation_mm: [f64; 3],
}

impl Offset {
    /// No correction.
    pub const ZERO: Offset = Offset {
        yaw_deg: 0.0,
        pitch_deg: 0.0,
        roll_deg: 0.0,
        translation_mm: [0.0; 3],
    };

    /// T_offset as a transform from the true camera to the nominal camera frame.
    pub fn to_isometry(&self) -> Isometry<Camera, Camera> {
        let rotation = EulerZyx::from_degrees(self.yaw_deg, self.pitch_deg, self.roll_deg);
        Isometry::from_parts(Vector3::from(self.translation_mm), rotation.rotation())
    }

    /// The record of a transform.
    pub fn of(nominal_from_true: &Isometry<Camera, Camera>) -> Self {
        let t = nominal_from_true.inner.translation.vector;
        let [yaw_deg, pitch_deg, roll_deg] =
            EulerZyx::of(&nominal_from_true.inner.rotation).to_degrees();
        Self {
            yaw_deg,
            pitch_deg,
            roll_deg,
            translation_mm: [t.x, t.y, t.z],
        }
    }

    /// Applies the offset: the true pose from a nominal one.
    pub fn apply(&self, world_from_nominal: &Isometry<World, Camera>) -> Isometry<World, Camera> {
        *world_from_nominal * self.to_isometry()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn applying_an_offset_reproduces_the_measured_pose() {
        let nominal = PoseRecord {
            x_mm: -1500.0,
            y_mm: 0.0,
            z_mm: 480.0,
            yaw_deg: 180.0,
            pitch_deg: 20.0,
            roll_deg: 0.0,
        }
        .to_isometry();
        let offset = Offset {
            yaw_deg: 0.9,
            pitch_deg: -1.2,
            roll_deg: 0.3,
            translation_mm: [1.0, -2.0, 0.5],
        };
        let truth = offset.apply(&nominal);
        let back = Offset::of(&(nominal.inverse() * truth));
        assert!((back.yaw_deg - 0.9).abs() < 1e-9);
        assert!((back.pitch_deg + 1.2).abs() < 1e-9);
        assert!((back.roll_deg - 0.3).abs() < 1e-9);
        assert!((back.translation_mm[1] + 2.0).abs() < 1e-9);
    }
}
