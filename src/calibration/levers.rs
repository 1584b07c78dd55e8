//! Stage i, a check of the fine fit: whether a few points hold the answer where the lines
//! alone would not (our addition).
//!
//! With the translation fitted from one view, a turn and a shift of the camera trade along
//! a long, flat valley (docs/pitfalls.md §1). A handful of points near the camera then decide where
//! along it the fit ends. When they were measured on the wrong edge (the penalty mark's
//! arms are a few pixels long, and a pose a few pixels off reads the other arm's edge),
//! the fit stays where they agree with it: a self-consistent answer, 0.7° off, whose σ
//! knows nothing of it (seen on rendered 1280 px frames of a strong field).
//!
//! Here each painted shape is left out in turn, one Gauss-Newton step from the answer
//! (the estimate's "DFBETA" by cluster). Under the fit's own noise the step stays within
//! the σ that the shape's points add; a step several of those σ long, and long in angle,
//! marks a lever. The fine stage is then run again from where the fit without it points
//! (everything measured anew there), and a clearly better fit of the same points replaces
//! the first (`solve.rs::follow_other_starts`).

use super::fit::{weighted_rows, Problem};
use crate::pipeline::measure::Feature;
use nalgebra::{DMatrix, DVector};

/// What makes a lever and how many are followed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeverParams {
    /// A step longer than this many of its σ, in some angle, marks a lever.
    pub sigmas: f64,
    /// ...and longer than this in angle (deg): shorter moves change no answer that matters.
    pub min_deg: f64,
    /// ...and shorter than this (deg): a longer step is beyond where one Gauss-Newton step
    /// from the answer means anything (and beyond what the fine stage may move).
    pub max_deg: f64,
    /// A shape whose leaving out leaves an angle's σ above this (deg) carries the view: it
    /// is no lever, and the step without it no answer.
    pub rest_max_sigma_deg: f64,
    /// Most levers followed, the longest steps first: each costs a fine stage.
    pub max_levers: usize,
}

impl Default for LeverParams {
    fn default() -> Self {
        Self {
            sigmas: 3.0,
            min_deg: 0.1,
            max_deg: 2.0,
            rest_max_sigma_deg: 0.5,
            max_levers: 2,
        }
    }
}

/// A painted shape whose points hold the answer.
#[derive(Debug, Clone)]
pub(super) struct Lever {
    /// The shape.
    pub feature: Feature,
    /// Its points accepted by the fit.
    pub points: usize,
    /// Where the fit without it points (the answer's parameters plus the step).
    pub start: DVector<f64>,
    /// The step's angle (deg).
    pub moved_deg: f64,
    /// The step's length in its own σ, the largest of the three angles'.
    pub sigmas: f64,
}

/// The shapes of `problem` whose points, left out, move the fit at `theta` (with robust
/// weights `w`) far beyond their σ; at most `params.max_levers`, the longest steps first.
pub(super) fn levers(
    problem: &Problem,
    theta: &DVector<f64>,
    w: &[f64],
    params: &LeverParams,
) -> Vec<Lever> {
    let r = problem.residuals(theta);
    let j = problem.jacobian(theta, &r);
    let n = j.ncols();
    let observations = problem.observations;
    let used = (0..observations.len()).filter(|&i| w[i] > 0.0).count();
    let dof = used.saturating_sub(n).max(1) as f64;
    let s2 = (0..observations.len())
        .map(|i| w[i] * r[i] * r[i])
        .sum::<f64>()
        / dof;
    let wj = weighted_rows(&j, w);
    let a = wj.tr_mul(&j);
    let Some(a_inv) = a.clone().try_inverse() else {
        return Vec::new();
    };
    let mut features: Vec<Feature> = Vec::new();
    for (i, o) in observations.iter().enumerate() {
        if w[i] > 0.0 && !features.contains(&o.point.feature) {
            features.push(o.point.feature);
        }
    }
    let mut found = Vec::new();
    for feature in features {
        let rows: Vec<usize> = (0..observations.len())
            .filter(|&i| w[i] > 0.0 && observations[i].point.feature == feature)
            .collect();
        let mut a_f = DMatrix::zeros(n, n);
        let mut g_f = DVector::zeros(n);
        for &i in &rows {
            let row = j.row(i).transpose();
            a_f += &row * row.transpose() * w[i];
            g_f += &row * (w[i] * r[i]);
        }
        // Without the shape, the others' gradient is -g_f; one Newton step of their fit.
        let Some(rest_inv) = (&a - a_f).try_inverse() else {
            continue;
        };
        // Without a shape that carries the view (a line that alone runs one way), the rest
        // leaves the pose open: no answer to weigh the step against.
        let rest_sigma_deg = (0..3)
            .map(|k| (rest_inv[(k, k)] * s2).max(0.0).sqrt().to_degrees())
            .fold(0.0f64, f64::max);
        if rest_sigma_deg > params.rest_max_sigma_deg {
            continue;
        }
        let step = &rest_inv * g_f;
        let spread = (&rest_inv - &a_inv) * s2;
        let sigmas = (0..3)
            .map(|k| step[k].abs() / spread[(k, k)].max(1e-18).sqrt())
            .fold(0.0f64, f64::max);
        let start = theta + &step;
        let moved_deg = (problem.layout.offset(theta).inner.rotation.inverse()
            * problem.layout.offset(&start).inner.rotation)
            .angle()
            .to_degrees();
        if sigmas > params.sigmas && moved_deg > params.min_deg && moved_deg < params.max_deg {
            found.push(Lever {
                feature,
                points: rows.len(),
                start,
                moved_deg,
                sigmas,
            });
        }
    }
    found.sort_by(|a, b| b.moved_deg.total_cmp(&a.moved_deg));
    found.truncate(params.max_levers);
    found
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::fit::{fit, FitParams, FitResult, Layout, Nominal, Observation};
    use crate::calibration::Freedom;
    use crate::geometry::{CameraView, Point};
    use crate::pipeline::measure::{measure_stripes, FrameSampler, MeasureParams};
    use crate::sim::{render_scenario, ScenarioParams, Site};
    use nalgebra::Vector2;

    const SIX_DOF: Layout = Layout {
        translation: true,
        placement: false,
        heading: false,
        body: false,
        ..Layout::ROTATION
    };

    /// A rendered 6-DoF view of the penalty area, its stripes measured at the true pose.
    struct Measured {
        view: CameraView,
        input: crate::calibration::CalibrationInput,
        nominals: [Nominal; 1],
        start: DVector<f64>,
        observations: Vec<Observation>,
    }

    fn measured(seed: u64) -> Measured {
        let params = ScenarioParams {
            translation: Freedom::Free,
            site: Some(Site::PenaltyArea),
            ..ScenarioParams::default()
        };
        let scenario = render_scenario(seed, &params).unwrap();
        let input = scenario.calibration_input().unwrap();
        let v = &scenario.views[0];
        let view = CameraView::new(input.intrinsics, v.true_pose);
        let frame = FrameSampler::new(&v.frame);
        let observations = measure_stripes(&frame, &input.field, &view, &MeasureParams::default())
            .into_iter()
            .map(|point| Observation { view: 0, point })
            .collect();
        Measured {
            view,
            nominals: [Nominal::plain(v.nominal_pose)],
            start: SIX_DOF.from_offset(&scenario.offset.to_isometry()),
            input,
            observations,
        }
    }

    impl Measured {
        fn fit(&self, observations: &[Observation], start: &DVector<f64>) -> FitResult {
            let params = FitParams::default();
            fit(
                &self.input.intrinsics,
                &self.nominals,
                observations,
                &SIX_DOF,
                start,
                &params,
            )
        }

        fn levers(&self, observations: &[Observation], result: &FitResult) -> Vec<Lever> {
            let params = FitParams::default();
            let problem = Problem {
                intrinsics: &self.input.intrinsics,
                nominals: &self.nominals,
                observations,
                layout: &SIX_DOF,
                params: &params,
            };
            levers(
                &problem,
                &result.theta,
                &result.weights,
                &LeverParams::default(),
            )
        }
    }

    /// Catches a check that calls shapes levers when all agree: a step measured against the
    /// wrong σ, or a shape that carries the view (whose leaving out opens the pose).
    #[test]
    fn shapes_measured_where_they_lie_hold_no_fit() {
        for seed in [2, 4, 7, 8] {
            let m = measured(seed);
            let result = m.fit(&m.observations, &m.start);
            let found = m.levers(&m.observations, &result);
            assert!(found.is_empty(), "seed {seed}: {found:?}");
        }
    }

    /// Catches a wrong step (sign, or the shape's own rows left in): with one short line's
    /// points read 2.5 px across their stripe, the view's long lines pull against it, a
    /// lever is found, and its step lands where the fit without that shape ends.
    #[test]
    fn a_misread_line_leaves_a_lever_whose_step_is_the_fit_without_it() {
        let m = measured(7);
        let mut observations = m.observations.clone();
        let misread = Feature::Line(9);
        let project =
            |g: nalgebra::Point2<f64>| m.view.project(&Point::new(g.x, g.y, 0.0)).unwrap();
        let mut moved = 0;
        for o in observations
            .iter_mut()
            .filter(|o| o.point.feature == misread)
        {
            let side = Vector2::new(-o.point.direction.y, o.point.direction.x);
            let across =
                (project(o.point.ground + side * 10.0) - project(o.point.ground)).normalize();
            o.point.pixel += across * 2.5;
            moved += 1;
        }
        assert!(moved >= 5, "line 9 in view: {moved} points");
        let result = m.fit(&observations, &m.start);
        let found = m.levers(&observations, &result);
        let lever = found.first().expect("a lever");
        let rest: Vec<Observation> = observations
            .iter()
            .filter(|o| o.point.feature != lever.feature)
            .copied()
            .collect();
        let without = m.fit(&rest, &result.theta);
        let angle = |a: &DVector<f64>, b: &DVector<f64>| {
            (SIX_DOF.offset(a).inner.rotation.inverse() * SIX_DOF.offset(b).inner.rotation)
                .angle()
                .to_degrees()
        };
        let miss = angle(&lever.start, &without.theta);
        assert!(
            miss < 0.25 * lever.moved_deg,
            "{lever:?}: the fit without it ends {miss:.3}° from the step"
        );
    }
}
