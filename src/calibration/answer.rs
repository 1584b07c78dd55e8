//! Steps 4 and 5 of the calibration: from the chosen fine fit to the answer: the views'
//! figures, the offset with its 1σ, the gate, and the views left out heard once more.

use super::choose::{accepted, choose, Choice};
use super::fine::fine_fit;
use super::fit::{Layout, Nominal};
use super::gate::{check, GateInput, PlacementKnown};
use super::refine::{draw_fit, Refined};
use super::uncertainty::{conditional, sigma};
use super::view::CoarseView;
use super::*;
use crate::geometry::{CameraView, EulerZyx};
use crate::pipeline::measure::FrameSampler;
use nalgebra::DVector;
use tracing::info;

/// The views of the fine fit, with their nominals, and those left out for disagreeing.
pub(super) struct Views<'a> {
    pub usable: &'a [(usize, CoarseView)],
    pub left_out: &'a [(usize, CoarseView)],
    pub nominals: &'a [Nominal],
}

/// From the fine fits of the hypotheses to the answer: the fit chosen, the views' figures,
/// the offset with its 1σ, the gate, and the views left out heard against it.
pub(super) fn finish(
    input: &CalibrationInput,
    layout: &Layout,
    views: &Views,
    fits: Vec<Result<Refined, String>>,
    mut reports: Vec<ViewReport>,
    debug: &mut dyn DebugSink,
) -> Result<Calibration, CalibrationError> {
    let refined = choose(
        &input.field,
        layout,
        fits,
        &input.gate,
        input.rms_bound_px(),
        &input.params,
    )
    .map_err(|e| match e {
        Choice::Failed(reason) => CalibrationError::NoUsableView {
            reasons: vec![reason],
        },
        Choice::Ambiguous(reason) => CalibrationError::Gate {
            reason,
            views: reports.clone(),
        },
    })?;
    if debug.enabled() {
        draw_fits(input, layout, views, &refined, debug);
    }
    view_figures(&mut reports, views.usable, &refined);
    let answer = answer_of(layout, &refined, reports);
    let scene_views: Vec<usize> = views.usable.iter().map(|(i, _)| *i).collect();
    let gate_input = gate_input(
        layout,
        views.nominals,
        &refined,
        &answer,
        &scene_views,
        input,
    );
    if let Err(reason) = check(&input.field, &gate_input, &input.gate) {
        return Err(CalibrationError::Gate {
            reason,
            views: answer.views,
        });
    }
    hear_left_out(input, layout, views, &refined.fit.theta, answer, debug)
}

/// The debug pictures of the fit: the model at the nominal and the fitted pose, and the
/// points measured.
fn draw_fits(
    input: &CalibrationInput,
    layout: &Layout,
    views: &Views,
    refined: &Refined,
    debug: &mut dyn DebugSink,
) {
    for (k, (i, _)) in views.usable.iter().enumerate() {
        let nominal = &views.nominals[k];
        let before = CameraView::new(input.intrinsics, nominal.camera);
        let after = CameraView::new(input.intrinsics, layout.pose(&refined.fit.theta, nominal));
        let obs: Vec<_> = refined
            .observations
            .iter()
            .filter(|o| o.view == k)
            .map(|o| o.point)
            .collect();
        debug.save(
            *i,
            "i-fit",
            &draw_fit(&input.views[*i].frame, &input.field, &before, &after, &obs),
        );
    }
}

/// Each used view's points and RMS in the chosen fit.
fn view_figures(reports: &mut [ViewReport], usable: &[(usize, CoarseView)], refined: &Refined) {
    let fit = &refined.fit;
    for (k, (i, _)) in usable.iter().enumerate() {
        let (mut n, mut sum) = (0usize, 0.0);
        for ((o, r), w) in refined
            .observations
            .iter()
            .zip(&fit.residuals)
            .zip(&fit.weights)
        {
            if o.view == k && *w > 0.0 {
                n += 1;
                sum += r * r;
            }
        }
        reports[*i].used = n > 0;
        reports[*i].points = n;
        reports[*i].reprojection_rms_px = (n > 0).then(|| (sum / n as f64).sqrt());
        if n == 0 {
            reports[*i].failure = Some(ViewFailure::new(
                ViewFailureKind::NoPointsFitted,
                "no line points fitted",
            ));
        }
    }
}

/// The answer the chosen fit gives, before the gate: offset and 1σ (what it is known to,
/// with the stated placement's own uncertainty in it, and what the frames leave open, which
/// the gate judges), the placement, heading, height and body parts fitted, and the quality.
fn answer_of(layout: &Layout, refined: &Refined, views: Vec<ViewReport>) -> Calibration {
    let fit = &refined.fit;
    let offset = Offset::of(&layout.offset(&fit.theta));
    let sigma_at = |i: usize| fit.covariance[(i, i)].sqrt();
    let body = layout.body.then(|| {
        let [roll, pitch] = layout.body(&fit.theta);
        let i = layout.body_index();
        BodyCorrection {
            roll_deg: roll.to_degrees(),
            pitch_deg: pitch.to_degrees(),
            sigma_roll_deg: sigma_at(i).to_degrees(),
            sigma_pitch_deg: sigma_at(i + 1).to_degrees(),
        }
    });
    let points = accepted(refined) as usize;
    let quality = Quality {
        reprojection_rms_px: fit.rms_px,
        points,
        views_used: views.iter().filter(|r| r.used).count(),
    };
    info!(
        yaw_deg = offset.yaw_deg,
        pitch_deg = offset.pitch_deg,
        roll_deg = offset.roll_deg,
        rms_px = fit.rms_px,
        points,
        design_effect = fit.design_effect,
        "fine fit"
    );
    let heading = layout.fits_heading();
    Calibration {
        offset,
        sigma: sigma(layout, &fit.theta, &fit.covariance),
        placement_mm: layout.placement.then(|| layout.placement(&fit.theta)),
        placement_sigma_mm: layout.placement.then(|| {
            let i = layout.placement_index();
            [sigma_at(i), sigma_at(i + 1)]
        }),
        placement_heading_deg: heading.then(|| layout.heading(&fit.theta).to_degrees()),
        placement_heading_sigma_deg: heading.then(|| sigma_at(layout.heading_index()).to_degrees()),
        placement_height_mm: layout
            .height
            .then(|| [layout.height(&fit.theta), sigma_at(layout.height_index())]),
        sigma_frames: sigma(layout, &fit.theta, &fit.covariance_frames),
        body,
        quality,
        views,
    }
}

/// What the gate judges of an answer: its figures, and what the frames would leave open
/// had the placement, the rotation or the translation been known.
fn gate_input<'a>(
    layout: &'a Layout,
    nominals: &[Nominal],
    refined: &'a Refined,
    answer: &'a Calibration,
    scene_views: &'a [usize],
    input: &CalibrationInput,
) -> GateInput<'a> {
    let fit = &refined.fit;
    let known = |indices: &[usize]| {
        sigma(
            layout,
            &fit.theta,
            &conditional(&fit.covariance_frames, indices),
        )
    };
    GateInput {
        offset: &answer.offset,
        sigma: &answer.sigma_frames,
        rms_px: fit.rms_px,
        width_px: input.intrinsics.width,
        observations: &refined.observations,
        weights: &fit.weights,
        translation_free: layout.translation,
        model_samples: refined.samples,
        sigma_if_known: layout.fits_heading().then(|| {
            let p = layout.placement_index();
            let pitches: Vec<f64> = nominals
                .iter()
                .map(|n| EulerZyx::of(&n.camera.inner.rotation).pitch.to_degrees())
                .collect();
            let span = pitches.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b))
                - pitches.iter().fold(f64::INFINITY, |a, b| a.min(*b));
            PlacementKnown {
                heading: known(&[layout.heading_index()]),
                placement: known(&[p, p + 1, p + 2]),
                camera_pitch_span_deg: span,
            }
        }),
        contrast: &refined.contrast,
        scene_views,
        prior: &layout.prior,
        translation_if_rotation_known: layout.translation.then(|| {
            let c = conditional(&fit.covariance_frames, &[0, 1, 2]);
            // A NaN (singular) stays NaN, so it cannot pass as known.
            [3, 4, 5].map(|i| c[(i, i)].sqrt())
        }),
        sigma_if_translation_known: layout.translation.then(|| known(&[3, 4, 5])),
    }
}

/// The views left out for disagreeing, heard against a gated answer (tests
/// `an_answer_that_a_left_out_view_contradicts_on_its_own_is_refused`,
/// `a_left_out_view_that_fits_the_answer_better_than_its_own_matching_does_not_refuse_it`):
/// none may clearly contradict it on its own; those that agree with it are taken into the
/// fit from it, kept only when they make the answer more certain (a view whose stripes its
/// coarse judges could not find may still be poorly measured).
fn hear_left_out(
    input: &CalibrationInput,
    layout: &Layout,
    views: &Views,
    theta: &DVector<f64>,
    answer: Calibration,
    debug: &mut dyn DebugSink,
) -> Result<Calibration, CalibrationError> {
    let pivot = views.nominals[0].pivot;
    let hearing = super::left_out::hear(
        input,
        layout,
        theta,
        &answer.sigma_frames,
        views.left_out,
        pivot,
    );
    if let Some(reason) = hearing.contradiction {
        return Err(CalibrationError::Gate {
            reason,
            views: answer.views,
        });
    }
    if hearing.agreeing.is_empty() {
        return Ok(answer);
    }
    let unheard = answer.views.clone();
    match take_in(
        input,
        layout,
        views,
        theta,
        &hearing.agreeing,
        unheard,
        debug,
    ) {
        Ok(wider) if wider.sigma.rotation_deg() <= answer.sigma.rotation_deg() => Ok(wider),
        Ok(wider) => {
            info!(
                sigma_deg = wider.sigma.rotation_deg(),
                without_deg = answer.sigma.rotation_deg(),
                "the fit with the left-out views that agree is less certain; keeping the one without them"
            );
            Ok(answer)
        }
        Err(e) => {
            info!(reason = %e, "the fit with the left-out views that agree was refused; keeping the one without them");
            Ok(answer)
        }
    }
}

/// The fine fit again, from the answer `theta`, with the left-out views at `agreeing` (their
/// own fits agree with it: only their coarse judges missed) taken in; through the gate and
/// the remaining left-out views as before.
fn take_in(
    input: &CalibrationInput,
    layout: &Layout,
    views: &Views,
    theta: &DVector<f64>,
    agreeing: &[usize],
    mut reports: Vec<ViewReport>,
    debug: &mut dyn DebugSink,
) -> Result<Calibration, CalibrationError> {
    let pivot = views.nominals[0].pivot;
    let mut usable = views.usable.to_vec();
    let mut nominals = views.nominals.to_vec();
    let mut left_out = Vec::new();
    for (k, (i, coarse)) in views.left_out.iter().enumerate() {
        if agreeing.contains(&k) {
            info!(view = %input.views[*i].name, "left-out view agrees with the answer; taken into the fit");
            reports[*i].failure = None;
            usable.push((*i, *coarse));
            nominals.push(input.nominal(*i, pivot));
        } else {
            left_out.push((*i, *coarse));
        }
    }
    let frames: Vec<FrameSampler> = usable
        .iter()
        .map(|(i, _)| FrameSampler::new(&input.views[*i].frame))
        .collect();
    let poses: Vec<_> = nominals
        .iter()
        .map(|n| Some(layout.pose(theta, n)))
        .collect();
    let fits = fine_fit(input, layout, &nominals, &frames, &poses);
    let wider = Views {
        usable: &usable,
        left_out: &left_out,
        nominals: &nominals,
    };
    finish(input, layout, &wider, fits, reports, debug)
}
