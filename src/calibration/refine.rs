//! The fine stage: re-measure the stripes with the current poses, fit, and again with a
//! smaller window (docs/pitfalls.md §5), so that a measurement cannot jump to a neighbouring line.

use super::fit::{fit, FitParams, FitResult, Layout, Nominal, Observation, Problem};
use super::gate::is_seen;
use super::shared_lines::shared_line_estimate;
use crate::field::FieldModel;
use crate::geometry::{CameraView, Intrinsics};
use crate::pipeline::contrast::{stripe_contrast, ContrastParams, StripeContrast};
use crate::pipeline::measure::{measure_stripes, model_points, FrameSampler, MeasureParams};
use nalgebra::DVector;

/// The fine stage's settings: its rounds' schedule, the stripe measurement and the fit.
#[derive(Debug, Clone, Copy)]
pub struct FineParams {
    /// The stripe measurement (its window is set per round).
    pub measure: MeasureParams,
    /// The robust fit.
    pub fit: FitParams,
    /// Search windows of the successive rounds at 640 px width (px); scaled with the width.
    /// Shrinking windows keep a measurement from jumping to a neighbouring line once the
    /// model is near. The last window is measured twice: once more at the converged pose, so
    /// that which points the final fit sees no longer depends on where the coarse stages
    /// started it.
    pub windows_px: [f64; 5],
    /// How much wider the early rounds space their samples than the last two: they only
    /// bring the model near, at half the cost.
    pub early_spacing_factor: f64,
    /// Levenberg-Marquardt iterations of the rounds before the last two (without placement,
    /// which needs every iteration).
    pub early_iterations: usize,
}

impl Default for FineParams {
    fn default() -> Self {
        Self {
            measure: MeasureParams::default(),
            fit: FitParams::default(),
            windows_px: [8.0, 5.0, 3.0, 2.0, 2.0],
            early_spacing_factor: 2.0,
            early_iterations: 6,
        }
    }
}

/// The fine fit over all views, with what it measured.
#[derive(Debug, Clone)]
pub struct Refined {
    /// The last round's fit.
    pub fit: FitResult,
    /// The last round's observations.
    pub observations: Vec<Observation>,
    /// Model sample positions the last round looked at, in all views: with the
    /// observations, how much of the model in view the frames support.
    pub samples: usize,
    /// How bright each fitted feature's stripe is against the carpet beside it, at the
    /// last fit's pose, by view: whether the model lies on painted lines at all.
    pub contrast: Vec<(usize, StripeContrast)>,
}

/// Runs the measure-and-fit rounds from `start`.
#[allow(clippy::too_many_arguments)] // the views and the model of one fit, as the fit takes them
pub fn refine(
    frames: &[FrameSampler],
    intrinsics: &Intrinsics,
    model: &FieldModel,
    nominals: &[Nominal],
    layout: &Layout,
    start: &DVector<f64>,
    params: &FineParams,
) -> Option<Refined> {
    // Splits below (the stripe measurement) use the second core only when it is idle.
    let _busy = crate::pipeline::parallel::Busy::enter();
    let scale = intrinsics.resolution_scale();
    let rounds = Rounds {
        frames,
        intrinsics,
        model,
        nominals,
        layout,
        params,
        // The robust loss's scale in the frame's pixels.
        scaled: FitParams {
            huber_px: params.fit.huber_px * scale,
            ..params.fit
        },
        scale,
    };
    let (last, prior_row_px) = rounds.shrinking_windows(start)?;
    let refined = rounds.at_pose(rounds.shared_line_estimate(last));
    rounds.without_unseen(refined, prior_row_px)
}

/// One fine stage's frames, model, views and parameters, for its rounds.
struct Rounds<'a> {
    frames: &'a [FrameSampler],
    intrinsics: &'a Intrinsics,
    model: &'a FieldModel,
    nominals: &'a [Nominal],
    layout: &'a Layout,
    /// The schedule, the measurement and the fit.
    params: &'a FineParams,
    /// `params.fit` with the robust loss's scale in the frame's pixels.
    scaled: FitParams,
    /// The frame's width over the reference 640 px.
    scale: f64,
}

impl Rounds<'_> {
    /// Whether only the rotation is fitted.
    fn rotation_only(&self) -> bool {
        let l = self.layout;
        !(l.translation || l.placement || l.height || l.body)
    }

    /// The rounds of `FineParams::windows_px`: stripes measured where the model lies, then fitted;
    /// the last round's fit and the prior's weight per row it measured (the frames' noise
    /// per sample). `None` when the first round measured too few points.
    fn shrinking_windows(&self, start: &DVector<f64>) -> Option<(Refined, f64)> {
        let (layout, nominals, scale) = (self.layout, self.nominals, self.scale);
        let mut theta = start.clone();
        let mut last = None;
        // A stated placement prior weighs against the frames by their noise per sample, which
        // each round measures for the next (the robust loss's scale before the first).
        let mut prior_row_px = self.scaled.huber_px;
        let windows = self.params.windows_px;
        for (round, window) in windows.into_iter().enumerate() {
            // The early rounds, which only bring the model near, sample half as densely.
            let sparse = if round + 2 < windows.len() {
                self.params.early_spacing_factor
            } else {
                1.0
            };
            let params = MeasureParams {
                window_px: window * scale,
                spacing_px: self.params.measure.spacing_px * scale * sparse,
                ..self.params.measure
            };
            let measured = crate::pipeline::parallel::map(self.frames.len(), |v| {
                let view = CameraView::new(*self.intrinsics, layout.pose(&theta, &nominals[v]));
                measure_stripes(&self.frames[v], self.model, &view, &params)
            });
            let observations: Vec<Observation> = measured
                .into_iter()
                .enumerate()
                .flat_map(|(v, points)| {
                    points
                        .into_iter()
                        .map(move |point| Observation { view: v, point })
                })
                .collect();
            if observations.len() < layout.len() * 4 {
                break;
            }
            // The early rounds only bring the model near enough for the next, smaller window: a
            // few iterations do that; the last two rounds (the smallest window, then the same
            // once more at the converged pose) converge fully. A placement fit
            // (eight or more parameters, shift and rotation traded off) needs every iteration.
            let iterations = if round + 2 < windows.len() && !layout.placement {
                self.params.fit.iterations.min(self.params.early_iterations)
            } else {
                self.params.fit.iterations
            };
            let fp = FitParams {
                iterations,
                prior_row_px,
                ..self.scaled
            };
            let result = fit(
                self.intrinsics,
                nominals,
                &observations,
                layout,
                &theta,
                &fp,
            );
            theta = result.theta.clone();
            if result.rms_px.is_finite() && result.rms_px > 0.0 {
                prior_row_px = result.rms_px * result.design_effect.sqrt();
            }
            last = Some(Refined {
                fit: result,
                observations,
                samples: 0,
                contrast: Vec::new(),
            });
        }
        last.map(|last| (last, prior_row_px))
    }

    /// The last round's estimate with each line's errors shared by its samples (guarded by
    /// `shared_lines`' tests and the harsh suite's bars). Only for a rotation: a translation
    /// fitted besides trades against the lines' own shifts, and there it moved the estimate
    /// away.
    fn shared_line_estimate(&self, mut refined: Refined) -> Refined {
        if self.rotation_only() {
            let problem = Problem {
                intrinsics: self.intrinsics,
                nominals: self.nominals,
                observations: &refined.observations,
                layout: self.layout,
                params: &self.params.fit,
            };
            refined.fit = shared_line_estimate(&problem, refined.fit.clone());
        }
        refined
    }

    /// Once, at the pose the fit ended at: where the model lies in view, and how bright
    /// each fitted feature's stripe is there.
    fn at_pose(&self, refined: Refined) -> Refined {
        let theta = &refined.fit.theta;
        let spacing = MeasureParams {
            spacing_px: self.params.measure.spacing_px * self.scale,
            ..self.params.measure
        };
        let views: Vec<CameraView> = (0..self.frames.len())
            .map(|v| CameraView::new(*self.intrinsics, self.layout.pose(theta, &self.nominals[v])))
            .collect();
        let samples = views
            .iter()
            .map(|view| model_points(self.model, view, &spacing).len())
            .sum();
        let contrast = views
            .iter()
            .enumerate()
            .flat_map(|(v, view)| {
                let fitted = refined
                    .observations
                    .iter()
                    .zip(&refined.fit.weights)
                    .filter(move |(o, w)| o.view == v && **w > 0.0)
                    .map(|(o, _)| &o.point);
                stripe_contrast(
                    &self.frames[v],
                    self.model,
                    view,
                    fitted,
                    &ContrastParams::default(),
                )
                .into_iter()
                .map(move |c| (v, c))
            })
            .collect();
        Refined {
            samples,
            contrast,
            ..refined
        }
    }

    /// With a translation, placement or body tilt fitted, a feature fitted where the frame
    /// shows no stripe brighter than the carpet can hold the weak turn-and-shift direction on
    /// carpet noise: fitted again without it (test
    /// `a_placement_fit_held_by_a_line_drawn_on_plain_carpet_is_fitted_again_without_it`). A
    /// rotation alone is not held so; there the dim lines of a dark hall count for the
    /// model's support.
    fn without_unseen(&self, refined: Refined, prior_row_px: f64) -> Option<Refined> {
        if self.rotation_only() {
            return Some(refined);
        }
        let unseen: Vec<_> = refined
            .contrast
            .iter()
            .filter(|(_, c)| !is_seen(c))
            .map(|(v, c)| (*v, c.feature))
            .collect();
        if unseen.is_empty() {
            return Some(refined);
        }
        let kept: Vec<Observation> = refined
            .observations
            .iter()
            .filter(|o| !unseen.contains(&(o.view, o.point.feature)))
            .copied()
            .collect();
        if kept.len() < self.layout.len() * 4 {
            return Some(refined);
        }
        tracing::info!(
            features = ?unseen,
            points = refined.observations.len() - kept.len(),
            "features fitted where the frame shows no stripe; fitting again without them"
        );
        let result = fit(
            self.intrinsics,
            self.nominals,
            &kept,
            self.layout,
            &refined.fit.theta,
            &FitParams {
                prior_row_px,
                ..self.scaled
            },
        );
        Some(self.at_pose(Refined {
            fit: result,
            observations: kept,
            samples: 0,
            contrast: Vec::new(),
        }))
    }
}

/// Share of the model's sample positions at `theta` where the first round's window finds a
/// stripe (0-1, against [`Refined::samples`]): well above the fit's support, the fit's
/// smaller windows missed paint that lies near where it ended.
#[allow(clippy::too_many_arguments)] // the views and the model of one fit, as refine takes them
pub fn first_window_share(
    frames: &[FrameSampler],
    intrinsics: &Intrinsics,
    model: &FieldModel,
    nominals: &[Nominal],
    layout: &Layout,
    theta: &DVector<f64>,
    fine: &FineParams,
    samples: usize,
) -> f64 {
    let measure = &fine.measure;
    let scale = intrinsics.resolution_scale();
    let params = MeasureParams {
        window_px: fine.windows_px[0] * scale,
        spacing_px: measure.spacing_px * scale,
        ..*measure
    };
    let found: usize = (0..frames.len())
        .map(|v| {
            let view = CameraView::new(*intrinsics, layout.pose(theta, &nominals[v]));
            measure_stripes(&frames[v], model, &view, &params).len()
        })
        .sum();
    found as f64 / samples.max(1) as f64
}

/// The frame with the model projected before (nominal, red) and after the fit (green) and
/// the measured stripe centres (yellow), for review on a laptop.
pub fn draw_fit(
    frame: &image::GrayImage,
    model: &FieldModel,
    before: &CameraView,
    after: &CameraView,
    points: &[crate::pipeline::measure::StripePoint],
) -> image::RgbImage {
    let mut img = crate::debug::to_rgb(frame);
    for (view, colour) in [(before, [230, 40, 40]), (after, [40, 230, 60])] {
        for line in &model.lines {
            let n = (line.length() / 50.0).ceil() as usize;
            let mut last: Option<crate::geometry::Pixel> = None;
            for k in 0..=n {
                let g = line.start + (line.end - line.start) * (k as f64 / n as f64);
                let p = view.project(&crate::geometry::Point::new(g.x, g.y, 0.0));
                if let (Some(a), Some(b)) = (last, p) {
                    if view.intrinsics.contains(&a, -50.0) && view.intrinsics.contains(&b, -50.0) {
                        crate::debug::draw_segment(&mut img, (a.x, a.y), (b.x, b.y), colour);
                    }
                }
                last = p;
            }
        }
    }
    for p in points {
        crate::debug::draw_dot(&mut img, (p.pixel.x, p.pixel.y), 1, [255, 220, 0]);
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::FieldDimensions;
    use crate::geometry::{EulerZyx, Isometry};
    use crate::sim::{render_field, Materials, Rng};

    /// The fine stage alone, started 0.4° from the truth, must land within a few hundredths
    /// of a degree on clean renders: catches biased stripe centres and wrong residual signs.
    #[test]
    fn fine_fit_recovers_the_offset_from_a_nearby_start() {
        let model = FieldModel::new(FieldDimensions::preset("spl2020").unwrap());
        let intrinsics = Intrinsics::nao_v6_upper(640, 480);
        let mut rng = Rng::new(3);
        let layout = Layout {
            translation: false,
            placement: false,
            heading: false,
            body: false,
            ..Layout::ROTATION
        };
        let mut errors = Vec::new();
        for _ in 0..4 {
            let (truth, offset) = crate::sim::facing_own_goal(&mut rng, (-2600.0, -1800.0));
            let nominal = truth * offset.to_isometry().inverse();
            let frame = render_field(
                &model,
                &CameraView::new(intrinsics, truth),
                &Materials::default(),
            );
            let near = offset.to_isometry()
                * Isometry::rotation(EulerZyx::from_degrees(0.3, -0.2, 0.2).rotation());
            let start = layout.from_offset(&near);
            let r = refine(
                &[FrameSampler::new(&frame)],
                &intrinsics,
                &model,
                &[Nominal::plain(nominal)],
                &layout,
                &start,
                &FineParams::default(),
            )
            .expect("enough stripe points");
            let fitted = layout.offset(&r.fit.theta);
            let err = (fitted.inner.rotation.inverse() * offset.to_isometry().inner.rotation)
                .angle()
                .to_degrees();
            eprintln!(
                "err {err:.4}° rms {:.3} px, {} points, design effect {:.1}, sigma {:.4}°",
                r.fit.rms_px,
                r.observations.len(),
                r.fit.design_effect,
                (r.fit.covariance[(0, 0)] + r.fit.covariance[(1, 1)] + r.fit.covariance[(2, 2)])
                    .sqrt()
                    .to_degrees()
            );
            // Lines of one direction only leave the rotation ill-posed; the gate refuses those.
            let [nx, ny] = crate::calibration::gate::points_per_direction(
                &model,
                &r.observations,
                &r.fit.weights,
            );
            if nx.min(ny) >= 10.0 {
                errors.push(err);
            }
        }
        assert!(errors.len() >= 2, "too few well-posed views: {errors:?}");
        assert!(errors.iter().all(|&e| e < 0.05), "errors {errors:?}");
    }
}
