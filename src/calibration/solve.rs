//! The calibration from start to end, one step per module:
//!
//! 1. `coarse`: every view's coarse pose, and the coarse hypotheses (the views' poses, their
//!    alternatives, from placement guesses and from the robot raised and lowered);
//! 2. `fine`: one fine fit per hypothesis (with the restarts each names);
//! 3. `choose`: the fit the frames support best, or a refusal as ambiguous;
//! 4. `gate` (through `answer`): whether the frames determine the answer;
//! 5. `answer`: the offset with its 1σ and the views' figures, the views left out heard.
//!
//! One mechanism sits outside the steps, here: the second chance after a refusal.

use super::answer::{finish, Views};
use super::coarse::{coarse_from, hypotheses};
use super::fine::fine_fit;
use super::fit::Layout;
use super::view::CoarseParams;
use super::*;
use crate::pipeline::measure::FrameSampler;
use tracing::info;

/// Runs the whole calibration.
pub fn run(
    input: &CalibrationInput,
    debug: &mut dyn DebugSink,
) -> Result<Calibration, CalibrationError> {
    if input.views.is_empty() {
        return Err(CalibrationError::NoViews);
    }
    let layout = Layout::of(&input.fit);
    let clock = std::time::Instant::now();
    // 1. Views → coarse hypotheses.
    let coarse = hypotheses(input, &layout, debug)?;
    tracing::debug!(
        elapsed_ms = clock.elapsed().as_secs_f64() * 1e3,
        "coarse stages done"
    );
    let frames: Vec<FrameSampler> = coarse
        .usable
        .iter()
        .map(|(i, _)| FrameSampler::new(&input.views[*i].frame))
        .collect();
    // 2. One fine fit per hypothesis; the frames decide between them.
    let fine_from = |poses: &Vec<Option<Isometry<World, Camera>>>| {
        fine_fit(input, &layout, &coarse.nominals, &frames, poses)
    };
    let hypotheses = &coarse.hypotheses;
    let fits: Vec<_> = if hypotheses.len() == 1 {
        fine_from(&hypotheses[0])
    } else {
        crate::pipeline::parallel::map(hypotheses.len(), |h| fine_from(&hypotheses[h]))
            .into_iter()
            .flatten()
            .collect()
    };
    tracing::debug!(
        elapsed_ms = clock.elapsed().as_secs_f64() * 1e3,
        hypotheses = fits.len(),
        "fine fit done"
    );
    // 3-5. Choose, gate, answer.
    let views = Views {
        usable: &coarse.usable,
        left_out: &coarse.left_out,
        nominals: &coarse.nominals,
    };
    let first = finish(
        input,
        &layout,
        &views,
        fits.clone(),
        coarse.reports.clone(),
        debug,
    );
    match first {
        Err(CalibrationError::Gate { .. } | CalibrationError::NoUsableView { .. }) => {
            second_chance(input, &layout, &views, &frames, fits, coarse.reports, debug)
                .unwrap_or(first)
        }
        answer => answer,
    }
}

/// A second chance after a refusal (test `a_refused_fit_after_the_alignment_gets_a_second_chance`):
/// where the fit came from a confident match after the edge alignment, the alignment may
/// have locked onto shadow or sun edges; the line passes from the nominal pose (not tried
/// then) give another hypothesis, chosen among all of them as before: it must beat the first
/// ones and leave no rival answer. `None` when there is no such hypothesis or it is refused
/// too.
fn second_chance(
    input: &CalibrationInput,
    layout: &Layout,
    views: &Views,
    frames: &[FrameSampler],
    mut fits: Vec<Result<refine::Refined, String>>,
    reports: Vec<ViewReport>,
    debug: &mut dyn DebugSink,
) -> Option<Result<Calibration, CalibrationError>> {
    if !views.usable.iter().any(|(_, c)| c.from_alignment) {
        return None;
    }
    let nominal_only = CoarseParams {
        nominal_only: true,
        ..input.params.coarse
    };
    let poses: Vec<_> = views
        .usable
        .iter()
        .map(|(i, c)| {
            if !c.from_alignment {
                return Some(Some(c.pose));
            }
            coarse_from(input, &nominal_only, *i, &input.views[*i].nominal, debug)
                .ok()
                .map(|r| Some(r.pose))
        })
        .collect::<Option<_>>()?;
    info!("the fit after the edge alignment was refused; trying the line passes from the nominal pose");
    fits.extend(fine_fit(input, layout, views.nominals, frames, &poses));
    match finish(input, layout, views, fits, reports, debug) {
        Ok(c) => Some(Ok(c)),
        Err(e) => {
            info!(reason = %e, "the second chance was refused too");
            None
        }
    }
}
