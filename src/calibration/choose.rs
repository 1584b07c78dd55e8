//! Step 3 of the calibration: the one fine fit the frames support best among all the
//! hypotheses', refused as ambiguous when a different answer is supported nearly as well.

use super::fit::Layout;
use super::refine::Refined;
use super::*;
use tracing::info;

/// Why no fine fit was chosen.
pub(super) enum Choice {
    /// No hypothesis gave a fit (the first one's reason).
    Failed(String),
    /// Two hypotheses fit about equally well but far apart.
    Ambiguous(super::gate::Refusal),
}

/// Share of the model's sample positions in view that the frames support.
pub(super) fn support(refined: &Refined) -> f64 {
    super::gate::model_support(
        &refined.fit.weights[..refined.observations.len()],
        refined.samples,
    )
}

/// The observations a fit accepted.
pub(super) fn accepted(r: &Refined) -> f64 {
    r.fit.weights[..r.observations.len()]
        .iter()
        .filter(|w| **w > 0.0)
        .count() as f64
}

/// Whether a fit is within the gate's support, RMS and seen-stripe bounds: only such a fit
/// can be an answer, or a rival to one.
pub(super) fn is_passable(
    model: &FieldModel,
    gate: &GateOptions,
    rms_bound_px: f64,
    r: &Refined,
) -> bool {
    let [along, across] =
        super::gate::seen_points_per_direction(model, &r.observations, &r.fit.weights, &r.contrast);
    support(r) >= gate.min_model_support
        && r.fit.rms_px <= rms_bound_px
        && along.min(across) >= gate.min_points_per_direction as f64
}

/// Whether the frames determine a fit's rotation at all: open by more than the largest
/// offset the gate accepts (or singular, NaN), the fit says nothing of the answer. From one
/// head pose with the placement fitted, lines of one direction and a few points of another
/// leave the yaw open (the daemon's soak once chose such a fit, σ 21405°, over a determined
/// one when 20 points per direction no longer kept it out). A left-out view heard alone is
/// judged otherwise: its own yaw may be open and still agree.
fn determines_rotation(gate: &GateOptions, r: &Refined) -> bool {
    (0..3).all(|k| r.fit.covariance_frames[(k, k)].sqrt().to_degrees() <= gate.max_rotation_deg)
}

/// The fit the frames support best; refused as ambiguous when another, different answer is
/// supported nearly as well and well enough to pass the gate.
pub(super) fn choose(
    model: &FieldModel,
    layout: &Layout,
    fits: Vec<Result<Refined, String>>,
    gate: &GateOptions,
    rms_bound_px: f64,
    params: &CalibrationParams,
) -> Result<Refined, Choice> {
    let first_error = fits.iter().find_map(|f| f.as_ref().err().cloned());
    for reason in fits.iter().filter_map(|f| f.as_ref().err()) {
        info!(%reason, "a hypothesis' fine fit failed");
    }
    let mut ok: Vec<(f64, Refined)> = fits
        .into_iter()
        .flatten()
        .map(|r| (support(&r), r))
        .collect();
    let passable = |(_, r): &(f64, Refined)| {
        is_passable(model, gate, rms_bound_px, r) && determines_rotation(gate, r)
    };
    for (k, fit) in ok.iter().enumerate() {
        log_hypothesis(model, layout, k, fit, passable(fit));
    }
    // A passable fit beats one that is not; then clearly better support wins, and about
    // equal support, the lower RMS.
    let beats = |a: &(f64, Refined), b: &(f64, Refined)| match (passable(a), passable(b)) {
        (true, false) => true,
        (false, true) => false,
        _ => {
            a.0 > b.0 + params.support_margin
                || ((a.0 - b.0).abs() <= params.support_margin && a.1.fit.rms_px < b.1.fit.rms_px)
        }
    };
    let Some(best_at) = (0..ok.len()).reduce(|b, k| if beats(&ok[k], &ok[b]) { k } else { b })
    else {
        return Err(Choice::Failed(
            first_error.unwrap_or_else(|| "no hypothesis to fit".to_string()),
        ));
    };
    let (best_support, best) = ok.swap_remove(best_at);
    let rotation = |r: &Refined| layout.offset(&r.fit.theta).inner.rotation;
    for (other_support, other) in ok.into_iter().filter(|o| passable(o)) {
        let apart = (rotation(&best).inverse() * rotation(&other))
            .angle()
            .to_degrees();
        tracing::info!(
            support = best_support,
            other_support,
            apart_deg = apart,
            "fine fits of two hypotheses"
        );
        // A rival the frames can tell from the best by its fit is none: over the best fit's
        // effective samples (its points over their design effect: samples along one line
        // share its errors), the rival's RMS costs more than chance would.
        let effective = accepted(&best) / best.fit.design_effect.max(1.0);
        let worse = effective * ((other.fit.rms_px / best.fit.rms_px).powi(2) - 1.0);
        tracing::info!(worse_chi2 = worse, "the other fit's cost beyond the best's");
        if apart > params.different_answer_deg
            && best_support - other_support < params.support_margin
            && worse < params.rival_chi2
        {
            return Err(Choice::Ambiguous(super::gate::Refusal {
                kind: super::gate::RefusalKind::Ambiguous,
                message: format!(
                "two line matchings fit the frames about equally well ({:.0} % and {:.0} % of the model supported) but {apart:.1}° apart: the view is ambiguous; calibrate where more lines are in view",
                100.0 * best_support,
                100.0 * other_support
                ),
            }));
        }
    }
    Ok(best)
}

/// One hypothesis' fine fit in the log: its answer, support, RMS and seen stripes.
fn log_hypothesis(
    model: &FieldModel,
    layout: &Layout,
    k: usize,
    (support, r): &(f64, Refined),
    passable: bool,
) {
    let [along, across] =
        super::gate::seen_points_per_direction(model, &r.observations, &r.fit.weights, &r.contrast);
    let offset = Offset::of(&layout.offset(&r.fit.theta));
    let [dx, dy] = layout.placement(&r.fit.theta);
    info!(
        hypothesis = k,
        yaw_deg = offset.yaw_deg,
        pitch_deg = offset.pitch_deg,
        roll_deg = offset.roll_deg,
        dx_mm = dx,
        dy_mm = dy,
        height_mm = layout.height(&r.fit.theta),
        support,
        rms_px = r.fit.rms_px,
        seen_along = along,
        seen_across = across,
        passable,
        "fine fit of a hypothesis"
    );
}

#[cfg(test)]
mod tests {
    use super::super::fit::{FitResult, Observation};
    use super::*;
    use crate::geometry::EulerZyx;
    use crate::geometry::Pixel;
    use crate::pipeline::contrast::StripeContrast;
    use crate::pipeline::measure::{Feature, StripePoint};
    use nalgebra::DMatrix;
    use nalgebra::{Point2, Vector2};

    const ROTATION_ONLY: Layout = Layout {
        translation: false,
        placement: false,
        heading: false,
        body: false,
        ..Layout::ROTATION
    };

    /// A fine fit that supports `share` of 100 model sample positions, with its RMS and a
    /// yaw; its points lie on a touch line and a goal line, both seen as bright stripes.
    fn fit(share: f64, rms_px: f64, yaw_deg: f64) -> Result<Refined, String> {
        fit_seeing(share, rms_px, yaw_deg, 40.0)
    }

    /// [`fit`] whose goal line is `goal_line_contrast` grey levels brighter than the carpet
    /// on both sides where it is fitted.
    fn fit_seeing(
        share: f64,
        rms_px: f64,
        yaw_deg: f64,
        goal_line_contrast: f64,
    ) -> Result<Refined, String> {
        // Lines 0 and 2 of the spl2020 model: the left touch line and the own goal line.
        let point = |feature| StripePoint {
            feature,
            ground: Point2::origin(),
            direction: Vector2::x(),
            half_width_mm: 25.0,
            pixel: Pixel::new(0.0, 0.0),
            gradient: 50.0,
        };
        let samples = 100;
        let supported = (share * samples as f64).round() as usize;
        let offset = Isometry::rotation(EulerZyx::from_degrees(yaw_deg, 0.0, 0.0).rotation());
        let contrast = |feature, mean| StripeContrast {
            feature,
            samples: samples / 2,
            mean: [mean; 2],
            standard_error: [1.0; 2],
        };
        Ok(Refined {
            fit: FitResult {
                theta: ROTATION_ONLY.from_offset(&offset),
                covariance: DMatrix::zeros(3, 3),
                covariance_frames: DMatrix::zeros(3, 3),
                residuals: vec![0.0; samples],
                weights: (0..samples)
                    .map(|k| if k < supported { 1.0 } else { 0.0 })
                    .collect(),
                rms_px,
                design_effect: 1.0,
            },
            observations: (0..samples)
                .map(|k| Observation {
                    view: 0,
                    point: point(Feature::Line(2 * (k % 2))),
                })
                .collect(),
            samples,
            contrast: vec![
                (0, contrast(Feature::Line(0), 40.0)),
                (0, contrast(Feature::Line(2), goal_line_contrast)),
            ],
        })
    }

    fn chosen_yaw(fits: Vec<Result<Refined, String>>) -> Result<f64, String> {
        let model = FieldModel::new(crate::field::FieldDimensions::preset("spl2020").unwrap());
        match choose(
            &model,
            &ROTATION_ONLY,
            fits,
            &GateOptions::default(),
            0.9,
            &CalibrationParams::default(),
        ) {
            Ok(r) => Ok(
                EulerZyx::of(&ROTATION_ONLY.offset(&r.fit.theta).inner.rotation)
                    .yaw
                    .to_degrees(),
            ),
            Err(Choice::Failed(e)) => Err(format!("failed: {e}")),
            Err(Choice::Ambiguous(e)) => {
                assert_eq!(e.kind, super::super::gate::RefusalKind::Ambiguous);
                Err(format!("ambiguous: {e}"))
            }
        }
    }

    /// The hypothesis whose model the frames support clearly better wins, whatever its RMS.
    #[test]
    fn the_better_supported_fit_is_kept() {
        let yaw = chosen_yaw(vec![fit(0.45, 0.2, 2.0), fit(0.9, 0.5, 0.0)]).unwrap();
        assert!(yaw.abs() < 1e-9, "kept yaw {yaw}");
    }

    /// About equal support and the same answer: the lower RMS is kept, nothing is refused.
    #[test]
    fn between_like_fits_the_lower_rms_is_kept() {
        let yaw = chosen_yaw(vec![fit(0.8, 0.5, 0.0), fit(0.75, 0.3, 0.2)]).unwrap();
        assert!((yaw - 0.2).abs() < 1e-9, "kept yaw {yaw}");
    }

    /// Two different answers that the frames support about equally well: refused, since a
    /// wrong offset is worse than none.
    #[test]
    fn two_well_supported_different_answers_are_refused_as_ambiguous() {
        let e = chosen_yaw(vec![fit(0.8, 0.3, 0.0), fit(0.75, 0.3, 2.0)]).unwrap_err();
        assert!(e.starts_with("ambiguous: "), "{e}");
        assert!(e.contains("2.0° apart"), "{e}");
    }

    /// A different answer about as well supported but fitting clearly worse (over the best's
    /// 80 points an RMS 1.6 times its own costs χ² 125) is no rival: the frames tell the two
    /// apart. One barely worse (1.02 times, χ² 3) still is.
    #[test]
    fn a_different_answer_the_frames_fit_clearly_worse_is_no_rival() {
        let yaw = chosen_yaw(vec![fit(0.8, 0.3, 0.0), fit(0.85, 0.48, 2.0)]).unwrap();
        assert!(yaw.abs() < 1e-9, "kept yaw {yaw}");
        let e = chosen_yaw(vec![fit(0.8, 0.3, 0.0), fit(0.85, 0.306, 2.0)]).unwrap_err();
        assert!(e.starts_with("ambiguous: "), "{e}");
    }

    /// A fit that leaves its rotation undetermined (here its yaw σ 20 000°, as one view's
    /// lines of one direction leave it with the placement fitted) loses to a determined one
    /// however well supported, and is no rival.
    #[test]
    fn a_fit_that_does_not_determine_its_rotation_neither_wins_nor_rivals() {
        let mut open = fit(0.95, 0.3, 2.0).unwrap();
        open.fit.covariance_frames[(2, 2)] = 20_000f64.to_radians().powi(2);
        let yaw = chosen_yaw(vec![Ok(open), fit(0.8, 0.3, 0.0)]).unwrap();
        assert!(yaw.abs() < 1e-9, "kept yaw {yaw}");
    }

    /// A fit outside the gate's support or RMS bound loses to one within them, and is no
    /// rival that makes the answer ambiguous.
    #[test]
    fn a_fit_the_gate_would_refuse_neither_wins_nor_rivals() {
        // Lower RMS but support under the gate's 0.5: the passable one is kept.
        let yaw = chosen_yaw(vec![fit(0.45, 0.2, 0.0), fit(0.55, 0.5, 0.1)]).unwrap();
        assert!((yaw - 0.1).abs() < 1e-9, "kept yaw {yaw}");
        // A well-supported fit 2° away with an RMS beyond the bound (1.5 px): no ambiguity.
        let yaw = chosen_yaw(vec![fit(0.8, 0.3, 0.0), fit(0.85, 2.0, 2.0)]).unwrap();
        assert!(yaw.abs() < 1e-9, "kept yaw {yaw}");
    }

    /// A fit one of whose two line directions the frame does not show as a bright stripe
    /// (a shadow's edge followed in a dark frame) loses to one whose lines it shows, even
    /// with better support, and is no rival.
    #[test]
    fn a_fit_on_lines_the_frame_does_not_show_neither_wins_nor_rivals() {
        let yaw = chosen_yaw(vec![fit_seeing(0.95, 0.3, 3.0, 2.0), fit(0.7, 0.3, 0.0)]).unwrap();
        assert!(yaw.abs() < 1e-9, "kept yaw {yaw}");
        // Nearly seen: 10 grey levels less three standard errors of 1 is under the 8 needed.
        let yaw = chosen_yaw(vec![fit_seeing(0.95, 0.3, 3.0, 10.0), fit(0.7, 0.3, 0.0)]).unwrap();
        assert!(yaw.abs() < 1e-9, "kept yaw {yaw}");
        let yaw = chosen_yaw(vec![fit_seeing(0.95, 0.3, 3.0, 12.0), fit(0.7, 0.3, 0.0)]).unwrap();
        assert!((yaw - 3.0).abs() < 1e-9, "kept yaw {yaw}");
    }

    /// A hypothesis whose fine fit failed leaves the other; with none left, the first reason
    /// is the error.
    #[test]
    fn a_failed_hypothesis_leaves_the_other() {
        let yaw = chosen_yaw(vec![Err("no points".into()), fit(0.7, 0.3, 1.0)]).unwrap();
        assert!((yaw - 1.0).abs() < 1e-9);
        let e = chosen_yaw(vec![Err("first".into()), Err("second".into())]).unwrap_err();
        assert_eq!(e, "failed: first");
    }
}
