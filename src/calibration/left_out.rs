//! The views left out for disagreeing, heard once more: the offset is one camera's, so an
//! answer that a left-out view clearly contradicts on its own is not an answer.
//!
//! Views whose coarse poses imply an offset far from the others' medoid are left out before
//! the fine fit. In a harsh hall each view's first coarse judge can be wrong in its own way,
//! and the medoid may then be the one wrong view, whose fit follows a person's leg beside
//! the near line, while each view left out calibrates alone near the truth (test
//! `an_answer_that_a_left_out_view_contradicts_on_its_own_is_refused`). Here each left-out view gets its own fine fits (from its coarse pose,
//! the other judge's and the alignment's runners-up, as a one-view scene would, and from the
//! answer's pose of it), and when the one the frame supports best passes the gate's support,
//! RMS and seen-stripe bounds and lies further from the answer than both their
//! uncertainties allow, the calibration is refused, naming the view. The views whose own fit
//! agrees with the answer, or that are torn between their own matching and the answer's,
//! were only missed by their coarse judges: they are named, for the fine fit to take them in
//! from the answer.

use super::choose::{choose, is_passable};
use super::fine::fine_fit;
use super::fit::Layout;
use super::refine::Refined;
use super::uncertainty::sigma;
use super::view::CoarseView;
use super::{CalibrationInput, OffsetSigma};
use crate::pipeline::measure::FrameSampler;
use nalgebra::DVector;
use tracing::info;

/// What the views left out say of an answer.
pub(super) struct Hearing {
    /// The refusal's reason, from the first view that calibrates alone clearly away from it.
    pub contradiction: Option<super::gate::Refusal>,
    /// Positions in the left-out list of the views whose own fit agrees with it within
    /// both their σ.
    pub agreeing: Vec<usize>,
}

/// Each left-out view calibrated alone against the answer `theta` (fitted with `layout`, of
/// rotation σ `answer_sigma`).
pub(super) fn hear(
    input: &CalibrationInput,
    layout: &Layout,
    theta: &DVector<f64>,
    answer_sigma: &OffsetSigma,
    left_out: &[(usize, CoarseView)],
    pivot: [f64; 2],
) -> Hearing {
    // One view cannot fit a heading or a body tilt: those stay as placed.
    let alone = Layout {
        heading: false,
        body: false,
        ..*layout
    };
    let answer = layout.offset(theta).inner.rotation;
    let rms_bound_px = input.rms_bound_px();
    let mut hearing = Hearing {
        contradiction: None,
        agreeing: Vec::new(),
    };
    for (k, (i, coarse)) in left_out.iter().enumerate() {
        let view = &input.views[*i];
        let nominal = [input.nominal(*i, pivot)];
        let frame = [FrameSampler::new(&view.frame)];
        let own_fits: Vec<_> = coarse
            .candidates()
            .flat_map(|pose| fine_fit(input, &alone, &nominal, &frame, &[Some(pose)]))
            .collect();
        // Started from the answer's own pose of this view too: a view whose own matching
        // fits it no better than the answer does is no contradiction: its own matching can
        // slide along the field to a pose that fits far less of the model than the answer's
        // pose of it (test
        // `a_left_out_view_that_fits_the_answer_better_than_its_own_matching_does_not_refuse_it`).
        let at_answer = layout.pose(theta, &nominal[0]);
        let from_answer = fine_fit(input, &alone, &nominal, &frame, &[Some(at_answer)]);
        let fits = own_fits
            .into_iter()
            .chain(from_answer.iter().cloned())
            .collect();
        let judged = |own: &Refined| {
            let apart = (answer.inverse() * alone.offset(&own.fit.theta).inner.rotation)
                .angle()
                .to_degrees();
            let own_sigma = sigma(&alone, &own.fit.theta, &own.fit.covariance).rotation_deg();
            let within = input.params.sigmas_apart * own_sigma.hypot(answer_sigma.rotation_deg());
            (apart, within)
        };
        let own = match choose(
            &input.field,
            &alone,
            fits,
            &input.gate,
            rms_bound_px,
            &input.params,
        ) {
            Ok(own) if is_passable(&input.field, &input.gate, rms_bound_px, &own) => own,
            // Alone the view cannot say, or is torn between its own matching and the
            // answer's: it agrees when the fit from the answer passes and stays there.
            _ => {
                let stays = from_answer.iter().flatten().any(|r| {
                    let (apart, within) = judged(r);
                    is_passable(&input.field, &input.gate, rms_bound_px, r) && apart <= within
                });
                if stays {
                    hearing.agreeing.push(k);
                }
                continue;
            }
        };
        let (apart, within) = judged(&own);
        let allowed = input.params.different_answer_deg + within;
        info!(
            view = %view.name,
            apart_deg = apart,
            allowed_deg = allowed,
            "a left-out view calibrated alone"
        );
        // Agreeing within the two σ: the same answer; beyond them but within a different
        // answer's distance: neither contradiction nor agreement.
        if apart <= within {
            hearing.agreeing.push(k);
        } else if apart > allowed {
            hearing.contradiction = Some(super::gate::Refusal {
                kind: super::gate::RefusalKind::Contradicted,
                message: format!(
                "view {} was left out for disagreeing, yet calibrates alone {apart:.1}° away from the other views' answer (at most {allowed:.1}° expected): the views disagree on where the lines are; calibrate with more light on the field, or where more lines are in view",
                view.name
                ),
            });
            break;
        }
    }
    hearing
}
