//! The views' agreement: the offset is one camera's, so views whose coarse poses imply an
//! offset far from the others' are left out, compared under the robot heading that makes
//! them agree best; and the fine stage's start, the mean of the offsets the views imply.

use super::fit::Layout;
use super::placement::HeadingSearch;
use super::view::CoarseView;
use super::*;
use nalgebra::{DVector, UnitQuaternion, Vector3};
use tracing::info;

/// Leaves out of a hypothesis' start the views whose coarse offset is far from the medoid
/// of its views' offsets, compared under the heading that makes them agree best (with three
/// or more views).
pub(super) fn leave_out_disagreeing(
    layout: &Layout,
    nominals: &[Isometry<World, Camera>],
    poses: &mut [Option<Isometry<World, Camera>>],
    params: &CalibrationParams,
) {
    let (cameras, posed): (Vec<_>, Vec<_>) = nominals
        .iter()
        .zip(poses.iter())
        .filter_map(|(n, p)| p.map(|p| (*n, p)))
        .unzip();
    if posed.len() < 3 {
        return;
    }
    let heading = coarse_heading(layout, &cameras, &posed, &params.heading_search);
    let offsets = implied_offsets(&cameras, &posed, heading);
    let (centre, _) = medoid(&offsets);
    for (pose, offset) in poses.iter_mut().filter(|p| p.is_some()).zip(&offsets) {
        if angle_deg(&centre, offset) > params.max_view_disagreement_deg {
            *pose = None;
        }
    }
}

/// Angle between two rotations (deg).
fn angle_deg(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    (a.inverse() * b).angle().to_degrees()
}

/// The offset rotation each view's coarse pose implies, had the robot been turned by
/// `heading` (rad) about the world vertical: `N⁻¹ · Rz(−heading) · pose`.
pub(super) fn implied_offsets(
    nominals: &[Isometry<World, Camera>],
    poses: &[Isometry<World, Camera>],
    heading: f64,
) -> Vec<UnitQuaternion<f64>> {
    let unturn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -heading);
    nominals
        .iter()
        .zip(poses)
        .map(|(n, p)| n.inner.rotation.inverse() * unturn * p.inner.rotation)
        .collect()
}

/// The medoid of rotations and the sum of the angles from it to all (deg).
fn medoid(rotations: &[UnitQuaternion<f64>]) -> (UnitQuaternion<f64>, f64) {
    rotations
        .iter()
        .map(|a| (*a, rotations.iter().map(|o| angle_deg(a, o)).sum::<f64>()))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((UnitQuaternion::identity(), 0.0))
}

/// The robot heading correction (rad) under which the views' coarse poses imply the most
/// alike offsets: the offset is one camera's, so a heading error shows as views that
/// disagree once their head pitches differ. Zero with placement fixed; the smallest turn
/// among equals when the views cannot tell (one head pitch).
pub(super) fn coarse_heading(
    layout: &Layout,
    nominals: &[Isometry<World, Camera>],
    poses: &[Isometry<World, Camera>],
    search: &HeadingSearch,
) -> f64 {
    if !layout.fits_heading() || poses.len() < 2 {
        return 0.0;
    }
    let steps = search.steps();
    let mut best = (0.0, medoid(&implied_offsets(nominals, poses, 0.0)).1);
    // Outward from zero, so a flat spread keeps the smallest turn.
    for k in (1..=steps).flat_map(|k| [k, -k]) {
        let heading = (k as f64 * search.step_deg).to_radians();
        let spread = medoid(&implied_offsets(nominals, poses, heading)).1;
        if spread < best.1 - 1e-3 * poses.len() as f64 {
            best = (heading, spread);
        }
    }
    best.0
}

/// Leaves out views whose coarse offset is far from the medoid of all views' offsets (with
/// three or more views; with two, neither can be told wrong), and returns them. With
/// placement free, the offsets are compared under the heading that makes them agree best.
pub(super) fn drop_disagreeing_views(
    input: &CalibrationInput,
    layout: &Layout,
    usable: &mut Vec<(usize, CoarseView)>,
    reports: &mut [ViewReport],
) -> Vec<(usize, CoarseView)> {
    if usable.len() < 3 {
        return Vec::new();
    }
    let nominal: Vec<_> = usable
        .iter()
        .map(|(i, _)| input.views[*i].nominal)
        .collect();
    let poses: Vec<_> = usable.iter().map(|(_, c)| c.pose).collect();
    let heading = coarse_heading(layout, &nominal, &poses, &input.params.heading_search);
    let offsets = implied_offsets(&nominal, &poses, heading);
    let angle = angle_deg;
    let (medoid, _) = medoid(&offsets);
    let (kept, left_out): (Vec<_>, Vec<_>) = usable
        .drain(..)
        .zip(&offsets)
        .partition(|(_, offset)| angle(&medoid, offset) <= input.params.max_view_disagreement_deg);
    usable.extend(kept.into_iter().map(|(view, _)| view));
    left_out
        .into_iter()
        .map(|((i, coarse), offset)| {
            let off = angle(&medoid, offset);
            let reason = format!("its line matching disagrees with the other views by {off:.1}°");
            info!(view = %input.views[i].name, %reason, "view left out");
            reports[i].failure = Some(ViewFailure::new(ViewFailureKind::Disagrees, reason));
            (i, coarse)
        })
        .collect()
}

/// The parameters at the mean of several offsets (rotation by averaging rotation vectors
/// about the first, fine for the small spread between views).
pub(super) fn mean_offset(layout: &Layout, offsets: &[Isometry<Camera, Camera>]) -> DVector<f64> {
    let first = offsets[0].inner.rotation;
    let mut w = Vector3::zeros();
    let mut t = Vector3::zeros();
    for o in offsets {
        w += (first.inverse() * o.inner.rotation).scaled_axis();
        t += o.inner.translation.vector;
    }
    let n = offsets.len() as f64;
    let rotation = first * UnitQuaternion::from_scaled_axis(w / n);
    layout.from_offset(&Isometry::from_parts(t / n, rotation))
}
