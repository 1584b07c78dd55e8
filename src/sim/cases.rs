//! Test cases shared by the stage tests: a camera standing before the own goal, looking at
//! it, with a hidden rotation offset of up to ±5° per angle.

use super::Rng;
use crate::geometry::{Camera, Isometry, Offset, PoseRecord, World};

/// A true camera pose between `x_mm.0` and `x_mm.1` facing the own goal, and a rotation
/// offset; the nominal pose is `truth · offset⁻¹`.
pub(crate) fn facing_own_goal(
    rng: &mut Rng,
    x_mm: (f64, f64),
) -> (Isometry<World, Camera>, Offset) {
    let truth = PoseRecord {
        x_mm: rng.uniform(x_mm.0, x_mm.1),
        y_mm: rng.uniform(-800.0, 800.0),
        z_mm: 505.0,
        yaw_deg: 180.0 + rng.uniform(-25.0, 25.0),
        pitch_deg: rng.uniform(16.0, 22.0),
        roll_deg: 0.0,
    }
    .to_isometry();
    let offset = Offset {
        yaw_deg: rng.uniform(-5.0, 5.0),
        pitch_deg: rng.uniform(-5.0, 5.0),
        roll_deg: rng.uniform(-5.0, 5.0),
        translation_mm: [0.0; 3],
    };
    (truth, offset)
}
