//! Placement by eye: a robot set down by eye stands up to ±300 mm and ±15° off its nominal
//! placement, beyond what the coarse stages search around a nominal pose. One view the coarse
//! stages matched confidently tells where the camera truly is; taken as the robot's placement
//! (and the rest of its rotation as the camera's offset), it predicts every other view's
//! pose, from which their coarse stages start again. Each confident view gives such a guess;
//! the fine stage and `choose` judge the hypotheses they lead to.

use super::fit::Layout;
use crate::geometry::{Camera, Isometry, World};
use nalgebra::{DVector, UnitQuaternion, Vector3};

/// Where one confident view puts the robot: the placement correction and the camera offset
/// that, applied to its nominal pose, give its coarse pose.
#[derive(Debug, Clone, Copy)]
pub struct PlacementGuess {
    /// Heading correction (rad) about the vertical through the pivot.
    pub heading: f64,
    /// Ground shift (mm).
    pub shift: [f64; 2],
    /// The offset rotation left once the heading is taken out.
    pub offset: UnitQuaternion<f64>,
}

/// The grid a robot's heading error is searched on, by a placement guess and by the views'
/// consensus: up to `max_deg` either way (a robot set down by eye is off by up to ±15°), in
/// steps of `step_deg` (well under what the coarse stages tell apart).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingSearch {
    /// Largest heading error searched (deg).
    pub max_deg: f64,
    /// The search step (deg).
    pub step_deg: f64,
}

impl Default for HeadingSearch {
    fn default() -> Self {
        Self {
            max_deg: 25.0,
            step_deg: 0.25,
        }
    }
}

impl HeadingSearch {
    /// Steps either side of zero.
    pub fn steps(&self) -> i32 {
        (self.max_deg / self.step_deg).round() as i32
    }
}

impl PlacementGuess {
    /// The guess one view's coarse pose gives: the heading that leaves the smallest offset
    /// rotation (the part of the offset about the vertical cannot be told from a heading in
    /// one view), and the shift that puts the nominal camera where the coarse pose is.
    pub fn of(
        nominal: &Isometry<World, Camera>,
        coarse: &Isometry<World, Camera>,
        pivot: [f64; 2],
        search: &HeadingSearch,
    ) -> Self {
        let offset_under = |heading: f64| {
            let unturn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -heading);
            nominal.inner.rotation.inverse() * unturn * coarse.inner.rotation
        };
        let steps = search.steps();
        let heading = (-steps..=steps)
            .map(|k| (k as f64 * search.step_deg).to_radians())
            .min_by(|a, b| {
                offset_under(*a)
                    .angle()
                    .total_cmp(&offset_under(*b).angle())
            })
            .unwrap_or(0.0);
        let turned = correction(heading, [0.0, 0.0], pivot) * *nominal;
        let d = coarse.inner.translation.vector - turned.inner.translation.vector;
        Self {
            heading,
            shift: [d.x, d.y],
            offset: offset_under(heading),
        }
    }

    /// The pose a view with this nominal pose has under the guess.
    pub fn predict(
        &self,
        nominal: &Isometry<World, Camera>,
        pivot: [f64; 2],
    ) -> Isometry<World, Camera> {
        correction(self.heading, self.shift, pivot) * *nominal * Isometry::rotation(self.offset)
    }

    /// Whether two guesses put the robot at about the same place: closer than
    /// `heading_deg` and `shift_mm` (`CalibrationParams::same_guess_*`).
    pub fn same_as(&self, other: &PlacementGuess, heading_deg: f64, shift_mm: f64) -> bool {
        let apart = (self.shift[0] - other.shift[0]).hypot(self.shift[1] - other.shift[1]);
        (self.heading - other.heading).abs().to_degrees() < heading_deg && apart < shift_mm
    }
}

/// A placement correction as the fit applies it (turn about the pivot, then shift).
pub fn correction(heading: f64, shift: [f64; 2], pivot: [f64; 2]) -> Isometry<World, World> {
    let layout = Layout {
        translation: false,
        placement: true,
        heading: true,
        body: false,
        ..Layout::ROTATION
    };
    let mut theta = DVector::zeros(layout.len());
    let i = layout.placement_index();
    theta[i] = shift[0];
    theta[i + 1] = shift[1];
    theta[layout.heading_index()] = heading;
    layout.placement_correction(&theta, pivot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::EulerZyx;
    use crate::kinematics::{world_from_camera, BodyState, CameraName, Placement};

    /// Catches a guess that mixes up the heading's pivot or its order with the offset: the
    /// guess from one view of a turned, shifted robot predicts another view at the same head
    /// pitch exactly, and one 10° lower in pitch within a degree.
    #[test]
    fn a_guess_from_one_view_predicts_the_others() {
        let placement = Placement {
            x_mm: -2000.0,
            y_mm: 500.0,
            theta_deg: 170.0,
        };
        let pivot = [placement.x_mm, placement.y_mm];
        let offset = Isometry::rotation(EulerZyx::from_degrees(2.0, -3.0, 4.0).rotation());
        let truth = correction(12f64.to_radians(), [250.0, -180.0], pivot);
        let nominal = |yaw: f64, pitch: f64| {
            world_from_camera(
                &placement,
                &BodyState::standing(yaw, pitch),
                CameraName::Top,
            )
        };
        let true_pose = |n: &Isometry<World, Camera>| truth * *n * offset;
        let reference = nominal(-30.0, 18.0);
        let guess = PlacementGuess::of(
            &reference,
            &true_pose(&reference),
            pivot,
            &HeadingSearch::default(),
        );
        for (yaw, pitch, within_deg) in [(30.0, 18.0, 1e-3), (10.0, 8.0, 1.0)] {
            let n = nominal(yaw, pitch);
            let predicted = guess.predict(&n, pivot);
            let truly = true_pose(&n);
            let angle = (predicted.inner.rotation.inverse() * truly.inner.rotation)
                .angle()
                .to_degrees();
            let distance =
                (predicted.inner.translation.vector - truly.inner.translation.vector).norm();
            assert!(
                angle < within_deg && distance < 30.0,
                "view at {yaw}°, {pitch}°: {angle}°, {distance} mm"
            );
        }
    }
}
