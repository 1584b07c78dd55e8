//! Step 2 of the calibration: the fine stage from one hypothesis of coarse poses, carried
//! over into the fitted parameters and refined; and the restarts from other starts along
//! the turn-and-shift valley, each kept for a case its test names.

use super::choose::{accepted, is_passable, support};
use super::consensus::{coarse_heading, implied_offsets, mean_offset};
use super::fit::{FitParams, Layout, Nominal, Problem};
use super::refine::{first_window_share, refine, Refined};
use super::*;
use crate::geometry::CameraView;
use crate::pipeline::measure::FrameSampler;
use nalgebra::{DVector, Vector3};
use tracing::info;

/// The fine stage from one hypothesis of coarse poses: carried over into the fitted
/// parameters, refined, and checked that it stayed near its start; then, where the first
/// window finds clearly more stripes at where it ended than it kept, once more from there,
/// handed to [`choose`] beside the first fit when the frames support it clearly better.
/// The first window, opened at the coarse pose, may put a line's samples on a shadow's
/// edge or a neighbouring stripe, and the smaller windows after it keep them there; opened
/// again at the converged pose it finds the paint (test
/// `a_fine_fit_locked_onto_band_edges_is_run_again_from_where_it_ended`).
pub(super) fn fine_fit(
    input: &CalibrationInput,
    layout: &Layout,
    nominals: &[Nominal],
    frames: &[FrameSampler],
    poses: &[Option<Isometry<World, Camera>>],
) -> Vec<Result<Refined, String>> {
    // Start: the mean of the offsets the views with a coarse pose imply (under the heading
    // that makes them agree best), moved to where the poses draw the model.
    let (nominals_posed, posed): (Vec<Nominal>, Vec<Isometry<World, Camera>>) = nominals
        .iter()
        .zip(poses)
        .filter_map(|(n, p)| p.map(|p| (*n, p)))
        .unzip();
    if posed.is_empty() {
        return vec![Err("no view kept a coarse pose".to_string())];
    }
    let cameras: Vec<_> = nominals_posed.iter().map(|n| n.camera).collect();
    let heading = coarse_heading(layout, &cameras, &posed, &input.params.heading_search);
    let offsets: Vec<_> = posed
        .iter()
        .zip(&nominals_posed)
        .zip(implied_offsets(&cameras, &posed, heading))
        .map(|((pose, n), rotation)| {
            let t = (n.camera.inverse() * *pose).inner.translation.vector;
            Isometry::from_parts(t, rotation)
        })
        .collect();
    let mut start = mean_offset(layout, &offsets);
    if layout.fits_heading() {
        start[layout.heading_index()] = heading;
    }
    let start = carry_over(input, layout, nominals, poses, &start);
    let first = refine_from(input, layout, nominals, frames, &start);
    // Run again only where the first window, opened at where the fit ended, finds stripes at
    // clearly more of the model than the fit kept (it costs a fine stage, so not where the
    // first fit is supported nearly everywhere); kept only when the frames
    // support it clearly better: at about equal support it is the same answer measured
    // again, and its RMS alone would pick noise.
    let again = match &first {
        Ok(r) if support(r) < input.params.refit_below_support => {
            let wide = first_window_share(
                frames,
                &input.intrinsics,
                &input.field,
                nominals,
                layout,
                &r.fit.theta,
                &input.params.fine,
                r.samples,
            );
            (wide > support(r) + input.params.support_margin)
                .then(|| refine_from(input, layout, nominals, frames, &r.fit.theta).ok())
                .flatten()
                .filter(|a| {
                    tracing::debug!(
                        support = support(r),
                        first_window = wide,
                        again = support(a),
                        rms_px = r.fit.rms_px,
                        again_rms_px = a.fit.rms_px,
                        "fine stage run again from where it ended"
                    );
                    support(a) > support(r) + input.params.support_margin
                })
        }
        _ => None,
    };
    let first = match first {
        Ok(r) => Ok(placement_restarts(input, layout, nominals, frames, r)),
        other => other,
    };
    let (first, rivals) = match first {
        Ok(r) if layout.translation => follow_other_starts(input, layout, nominals, frames, r),
        other => (other, Vec::new()),
    };
    std::iter::once(first)
        .chain(again.map(Ok))
        .chain(rivals.into_iter().map(Ok))
        .collect()
}

/// For a lone view with its placement fitted: the fine stage again from the fit's placement
/// shifted by `placement_restarts_mm`; the best-supported of those the gate could pass
/// replaces the first where the frames support it clearly better at a lower RMS, or about as
/// well at under `restart_rms_ratio` of its RMS.
///
/// From one head pose a shift of the robot and a turn of the camera move the near lines
/// almost alike, and the fine stage settles in the valley between them where its first
/// windows put it; started 60 mm aside it finds the truth (test
/// `a_lone_placement_fit_stuck_along_the_valley_is_fitted_again_from_shifted_placements`).
/// The other starts are not rivals: shifted 60-120 mm, a worn field's bent lines hold some
/// of them in minima nearly as well supported, which say more about the start than about
/// the answer. Several views, or a left-out view heard against them, pin the placement.
fn placement_restarts(
    input: &CalibrationInput,
    layout: &Layout,
    nominals: &[Nominal],
    frames: &[FrameSampler],
    first: Refined,
) -> Refined {
    if !layout.placement || input.views.len() != 1 || nominals.len() != 1 {
        return first;
    }
    let p = layout.placement_index();
    let best = input
        .params
        .placement_restarts_mm
        .iter()
        .filter_map(|[dx, dy]| {
            let mut start = first.fit.theta.clone();
            start[p] += dx;
            start[p + 1] += dy;
            refine_from(input, layout, nominals, frames, &start).ok()
        })
        .filter(|r| {
            let passable = is_passable(&input.field, &input.gate, input.rms_bound_px(), r);
            tracing::debug!(
                support = support(r),
                rms_px = r.fit.rms_px,
                passable,
                "fine fit from a shifted placement"
            );
            passable
        })
        .filter(|r| {
            let (gain, rms) = (
                support(r) - support(&first),
                r.fit.rms_px / first.fit.rms_px,
            );
            (gain > input.params.support_margin && rms < 1.0)
                || (gain > -input.params.support_margin && rms < input.params.restart_rms_ratio)
        })
        .max_by(|a, b| support(a).total_cmp(&support(b)));
    match best {
        Some(b) => {
            info!(
                support = support(&b),
                rms_px = b.fit.rms_px,
                before = support(&first),
                before_rms_px = first.fit.rms_px,
                "the fit from a shifted placement fits the frames clearly better; kept instead"
            );
            b
        }
        None => first,
    }
}

/// The fine stage of a fit with a translation run again from other starts along the
/// turn-and-shift valley: from where the fit would be without each shape whose few points
/// hold it (see `levers`), and, for one view, from the rotation fitted alone
/// ([`rotation_first`]). A fit that comes of it with a clearly lower RMS replaces the first;
/// one about as good but a different answer stays beside it as a rival (the choice then
/// refuses both as ambiguous); the others are dropped.
fn follow_other_starts(
    input: &CalibrationInput,
    layout: &Layout,
    nominals: &[Nominal],
    frames: &[FrameSampler],
    first: Refined,
) -> (Result<Refined, String>, Vec<Refined>) {
    let mut followed = followed_levers(input, layout, nominals, frames, &first);
    followed.extend(rotation_first(input, layout, nominals, frames, &first));
    let rotation = |r: &Refined| layout.offset(&r.fit.theta).inner.rotation;
    let mut best = first;
    let mut rivals = Vec::new();
    for r in followed {
        // Only a fit that keeps the points is comparable by its RMS: one that lost a line
        // out of its windows fits the rest better, and that says nothing.
        if accepted(&r) < accepted(&best) * (1.0 - input.params.lever_points_lost) {
            info!(
                points = accepted(&r),
                before = accepted(&best),
                "the fit from another start kept fewer points; dropped"
            );
            continue;
        }
        if r.fit.rms_px < best.fit.rms_px * (1.0 - input.params.lever_rms_gain) {
            info!(
                rms_px = r.fit.rms_px,
                before_px = best.fit.rms_px,
                "the fit from another start fits clearly better; kept instead"
            );
            best = r;
        } else if r.fit.rms_px < best.fit.rms_px * (1.0 + input.params.lever_rms_gain) {
            rivals.push(r);
        }
    }
    // Rivals are about as good as the answer kept; only different answers matter.
    rivals.retain(|r| {
        (rotation(&best).inverse() * rotation(r))
            .angle()
            .to_degrees()
            > input.params.different_answer_deg
            && r.fit.rms_px < best.fit.rms_px * (1.0 + input.params.lever_rms_gain)
    });
    (Ok(best), rivals)
}

/// The fine stage's fits from each lever's start.
fn followed_levers(
    input: &CalibrationInput,
    layout: &Layout,
    nominals: &[Nominal],
    frames: &[FrameSampler],
    refined: &Refined,
) -> Vec<Refined> {
    let params = input.params.fine.fit;
    let problem = Problem {
        intrinsics: &input.intrinsics,
        nominals,
        observations: &refined.observations,
        layout,
        params: &params,
    };
    super::levers::levers(
        &problem,
        &refined.fit.theta,
        &refined.fit.weights,
        &input.params.levers,
    )
    .into_iter()
    .filter_map(|lever| {
        info!(
            feature = ?lever.feature,
            points = lever.points,
            moved_deg = lever.moved_deg,
            sigmas = lever.sigmas,
            "a few points hold the fit; fitting again from where it would be without them"
        );
        refine_from(input, layout, nominals, frames, &lever.start).ok()
    })
    .collect()
}

/// For one view with its translation fitted: the fine stage with the rotation alone (the
/// translation held at none, the prior's centre), then with the translation free from there.
///
/// From one view a turn and a shift of the camera look almost alike, and the fine stage
/// follows the valley between them only as far as its windows let it: where the coarse
/// stages' translation starts it on the wrong side, it settles where some lines are read
/// half off their stripes (test
/// `a_one_view_fit_started_on_the_wrong_side_of_the_valley_is_fitted_rotation_first`). The
/// rotation alone is well posed and reads every
/// line on its stripe; set free from it, the fit starts where the prior centres it. Several
/// views pin the translation, and there the extra fine stages would only cost time (the
/// bench's 10-view scene half again as long).
fn rotation_first(
    input: &CalibrationInput,
    layout: &Layout,
    nominals: &[Nominal],
    frames: &[FrameSampler],
    first: &Refined,
) -> Option<Refined> {
    if nominals.len() != 1 || layout.placement || layout.body {
        return None;
    }
    let rotation_only = Layout {
        translation: false,
        ..*layout
    };
    let turned = layout.offset(&first.fit.theta).inner.rotation;
    let start = rotation_only.from_offset(&Isometry::from_parts(Vector3::zeros(), turned));
    let turn = refine_from(input, &rotation_only, nominals, frames, &start).ok()?;
    let start = layout.from_offset(&rotation_only.offset(&turn.fit.theta));
    let freed = refine_from(input, layout, nominals, frames, &start).ok()?;
    info!(
        rotation_rms_px = turn.fit.rms_px,
        rms_px = freed.fit.rms_px,
        points = accepted(&freed),
        "fitted the rotation alone, then the translation from there"
    );
    Some(freed)
}

/// The fine stage's rounds from `start`, checked that they measured the lines and stayed
/// near it.
fn refine_from(
    input: &CalibrationInput,
    layout: &Layout,
    nominals: &[Nominal],
    frames: &[FrameSampler],
    start: &DVector<f64>,
) -> Result<Refined, String> {
    let refined = refine(
        frames,
        &input.intrinsics,
        &input.field,
        nominals,
        layout,
        start,
        &input.params.fine,
    )
    .ok_or_else(|| "too few points measured on the field lines for the fine fit".to_string())?;
    if !refined.fit.rms_px.is_finite() {
        return Err(
            "no point of the field lines could be measured where the coarse pose draws them: the lines were not matched reliably"
                .to_string(),
        );
    }
    let moved = (layout.offset(start).inner.rotation.inverse()
        * layout.offset(&refined.fit.theta).inner.rotation)
        .angle()
        .to_degrees();
    let at_most = input.params.max_fine_move_deg;
    if moved > at_most {
        return Err(format!(
            "the fine fit moved {moved:.1}° away from the line matching (at most {at_most}° expected): the lines were not matched reliably"
        ));
    }
    Ok(refined)
}

/// The fitted parameters whose poses project the model where the coarse poses do: the
/// coarse stages move all six degrees of freedom, the fit may move only some, and the fine
/// stage's small windows need the model drawn where the lines are, not just the right angles.
fn carry_over(
    input: &CalibrationInput,
    layout: &Layout,
    nominals: &[Nominal],
    coarse: &[Option<Isometry<World, Camera>>],
    start: &DVector<f64>,
) -> DVector<f64> {
    let params = input.params.fine.measure;
    let observations: Vec<_> = coarse
        .iter()
        .enumerate()
        .filter_map(|(v, pose)| pose.map(|p| (v, p)))
        .flat_map(|(v, pose)| {
            let view = CameraView::new(input.intrinsics, pose);
            crate::pipeline::measure::model_points(&input.field, &view, &params)
                .into_iter()
                .map(move |point| super::fit::Observation { view: v, point })
        })
        .collect();
    if observations.len() < layout.len() * 4 {
        return start.clone();
    }
    let loose = FitParams {
        huber_px: 1e3,
        reject_scales: 1e3,
        ..input.params.fine.fit
    };
    super::fit::fit(
        &input.intrinsics,
        nominals,
        &observations,
        layout,
        start,
        &loose,
    )
    .theta
}
