//! Stage i, second half: the nonlinear least-squares fit of the offset (and, if asked, the
//! robot's ground placement) to all measured stripe points of all views, with a robust loss,
//! and its covariance.
//!
//! A view's true pose is `placement · nominal · offset` (docs/conventions.md#offsets). The residual of a
//! point is its signed image distance from the model centre line projected with that pose,
//! taken along the projected line's image normal (docs/pitfalls.md §2). Huber weights keep junction
//! leftovers and occluders from pulling the fit.
//!
//! The covariance is the usual s²(JᵀWJ)⁻¹, inflated by the ratio a line-clustered sandwich
//! estimate gives: samples along one line share its bends and blur, so they are not
//! independent, and a σ that ignored that would be several times too small.

use super::{FitOptions, Freedom, PlacementPrior};
use crate::geometry::{Camera, CameraView, Intrinsics, Isometry, Point, World};
use crate::kinematics::TorsoSplit;
use crate::pipeline::measure::{Feature, StripePoint};
use nalgebra::{DMatrix, DVector, Point2, UnitQuaternion, Vector2, Vector3};

/// A view's nominal pose, whole and, when it comes from the kinematics, split at the torso
/// (for the body correction), with the ground point a heading correction turns about.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nominal {
    /// Nominal `world_from_camera`.
    pub camera: Isometry<World, Camera>,
    /// The same pose split at the torso.
    pub torso: Option<TorsoSplit>,
    /// Where the robot nominally stands on the ground (world x, y in mm): the fitted heading
    /// turns the robot about the vertical through it. Common to all views of one placement.
    pub pivot: [f64; 2],
}

impl Nominal {
    /// A nominal pose without the torso split (no body correction possible), turning about
    /// the camera's own ground point.
    pub fn plain(camera: Isometry<World, Camera>) -> Self {
        let t = camera.inner.translation.vector;
        Self {
            camera,
            torso: None,
            pivot: [t.x, t.y],
        }
    }
}

/// The ground point a heading correction turns the views about: the robot's nominal ground
/// position when every view's pose comes from the kinematics (the torso stands above it),
/// else the mean nominal camera ground position of the views.
pub fn placement_pivot(views: &[(Isometry<World, Camera>, Option<TorsoSplit>)]) -> [f64; 2] {
    let ground = |(camera, torso): &(Isometry<World, Camera>, Option<TorsoSplit>)| {
        let t = match (torso, views.iter().all(|(_, t)| t.is_some())) {
            (Some(split), true) => split.world_from_torso.inner.translation.vector,
            _ => camera.inner.translation.vector,
        };
        [t.x, t.y]
    };
    let n = views.len().max(1) as f64;
    views
        .iter()
        .map(ground)
        .fold([0.0, 0.0], |[x, y], [gx, gy]| [x + gx / n, y + gy / n])
}

/// What the parameter vector holds: the offset rotation vector (3, rad, nominal camera
/// frame), then the offset translation (3, mm) if free, then the placement (dx, dy in mm and
/// the heading dθ in rad about the world vertical through the views' pivot) if free, then the
/// robot's height correction dz (mm) if its posture is uncertain, then the body roll and
/// pitch (2, rad, torso frame) if free.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// Whether the offset translation is fitted.
    pub translation: bool,
    /// Whether the ground placement is fitted.
    pub placement: bool,
    /// Whether the placement's heading is fitted too (only with `placement`).
    pub heading: bool,
    /// Whether the robot's height above its nominal one is fitted (its posture uncertain).
    pub height: bool,
    /// Whether the torso's roll and pitch are fitted.
    pub body: bool,
    /// How well the placement is known beforehand: the stated parts are priors of the fit.
    pub prior: PlacementPrior,
}

impl Layout {
    /// The offset's rotation alone.
    pub const ROTATION: Layout = Layout {
        translation: false,
        placement: false,
        heading: false,
        height: false,
        body: false,
        prior: PlacementPrior::NONE,
    };

    /// What `fit` asks to be fitted.
    pub fn of(fit: &FitOptions) -> Layout {
        Layout {
            translation: fit.translation == Freedom::Free,
            placement: fit.placement == Freedom::Free,
            heading: fit.heading == Freedom::Free,
            height: fit.prior.height_mm.is_some(),
            body: fit.body == Freedom::Free,
            prior: fit.prior,
        }
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.body_index() + if self.body { 2 } else { 0 }
    }

    /// Index of the first body parameter.
    pub fn body_index(&self) -> usize {
        self.placement_index() + self.placement_len()
    }

    /// Always false: there is always a rotation.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Number of placement parameters: dx, dy, the heading and the height, as fitted.
    fn placement_len(&self) -> usize {
        2 * usize::from(self.placement)
            + usize::from(self.fits_heading())
            + usize::from(self.height)
    }

    /// Whether the heading is a parameter.
    pub fn fits_heading(&self) -> bool {
        self.placement && self.heading
    }

    /// Index of the first placement parameter.
    pub fn placement_index(&self) -> usize {
        3 + if self.translation { 3 } else { 0 }
    }

    /// The offset `nominal_from_true` the parameters describe.
    pub fn offset(&self, theta: &DVector<f64>) -> Isometry<Camera, Camera> {
        let rotation = UnitQuaternion::from_scaled_axis(Vector3::new(theta[0], theta[1], theta[2]));
        let t = if self.translation {
            Vector3::new(theta[3], theta[4], theta[5])
        } else {
            Vector3::zeros()
        };
        Isometry::from_parts(t, rotation)
    }

    /// The ground placement correction (mm).
    pub fn placement(&self, theta: &DVector<f64>) -> [f64; 2] {
        if self.placement {
            let i = self.placement_index();
            [theta[i], theta[i + 1]]
        } else {
            [0.0, 0.0]
        }
    }

    /// The heading correction of the robot (rad, about the world vertical through the pivot;
    /// positive turns it left).
    pub fn heading(&self, theta: &DVector<f64>) -> f64 {
        if self.fits_heading() {
            theta[self.heading_index()]
        } else {
            0.0
        }
    }

    /// Index of the heading parameter (with the heading fitted).
    pub fn heading_index(&self) -> usize {
        self.placement_index() + 2
    }

    /// Index of the height parameter (with the height fitted).
    pub fn height_index(&self) -> usize {
        self.placement_index() + 2 * usize::from(self.placement) + usize::from(self.fits_heading())
    }

    /// The robot's height correction (mm, positive up).
    pub fn height(&self, theta: &DVector<f64>) -> f64 {
        if self.height {
            theta[self.height_index()]
        } else {
            0.0
        }
    }

    /// The parameters with a stated prior: index and 1σ (mm or rad), centred on zero.
    pub fn priors(&self) -> Vec<(usize, f64)> {
        let mut priors = Vec::new();
        if let (true, Some(s)) = (self.placement, self.prior.position_mm) {
            let i = self.placement_index();
            priors.extend([(i, s), (i + 1, s)]);
        }
        if let (true, Some(s)) = (self.fits_heading(), self.prior.heading_deg) {
            priors.push((self.heading_index(), s.to_radians()));
        }
        if let (true, Some(s)) = (self.height, self.prior.height_mm) {
            priors.push((self.height_index(), s));
        }
        if let (true, Some(s)) = (self.body, self.prior.tilt_deg) {
            let i = self.body_index();
            priors.extend([(i, s.to_radians()), (i + 1, s.to_radians())]);
        }
        priors
    }

    /// The world correction of the robot's placement: turned by the heading about the pivot,
    /// then shifted by (dx, dy) and raised by the height correction.
    pub fn placement_correction(
        &self,
        theta: &DVector<f64>,
        pivot: [f64; 2],
    ) -> Isometry<World, World> {
        let [dx, dy] = self.placement(theta);
        let [px, py] = pivot;
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.heading(theta));
        let dz = self.height(theta);
        let there: Isometry<World, World> = Isometry::translation(px + dx, py + dy, dz);
        let back: Isometry<World, World> = Isometry::translation(-px, -py, 0.0);
        there * Isometry::rotation(turn) * back
    }

    /// The torso correction (roll, pitch in rad).
    pub fn body(&self, theta: &DVector<f64>) -> [f64; 2] {
        if self.body {
            let i = self.body_index();
            [theta[i], theta[i + 1]]
        } else {
            [0.0, 0.0]
        }
    }

    /// The true pose of a view under the parameters.
    pub fn pose(&self, theta: &DVector<f64>, nominal: &Nominal) -> Isometry<World, Camera> {
        let shift = self.placement_correction(theta, nominal.pivot);
        let camera = match (self.body, &nominal.torso) {
            (true, Some(split)) => {
                let [roll, pitch] = self.body(theta);
                let turn = UnitQuaternion::from_euler_angles(roll, pitch, 0.0);
                split.world_from_camera(&Isometry::from_parts(Vector3::zeros(), turn))
            }
            _ => nominal.camera,
        };
        shift * camera * self.offset(theta)
    }

    /// Parameters from an offset (placement and heading zero).
    pub fn from_offset(&self, offset: &Isometry<Camera, Camera>) -> DVector<f64> {
        let mut theta = DVector::zeros(self.len());
        let w = offset.inner.rotation.scaled_axis();
        theta.rows_mut(0, 3).copy_from(&w);
        if self.translation {
            theta
                .rows_mut(3, 3)
                .copy_from(&offset.inner.translation.vector);
        }
        theta
    }

    /// Finite-difference steps per parameter (rad, mm).
    fn steps(&self) -> Vec<f64> {
        let mut s = vec![1e-6; 3];
        if self.translation {
            s.extend([1e-3; 3]);
        }
        if self.placement {
            s.extend([1e-3; 2]);
        }
        if self.fits_heading() {
            s.push(1e-6);
        }
        if self.height {
            s.push(1e-3);
        }
        if self.body {
            s.extend([1e-6; 2]);
        }
        s
    }
}

/// One measured point of one view.
#[derive(Debug, Clone, Copy)]
pub struct Observation {
    /// Index of the view.
    pub view: usize,
    /// The measurement.
    pub point: StripePoint,
}

/// The result of a fit.
#[derive(Debug, Clone)]
pub struct FitResult {
    /// Fitted parameters.
    pub theta: DVector<f64>,
    /// Their covariance (rad², mm²), inflated for correlated samples, with the stated
    /// placement priors' own uncertainty in it: what the answer is known to.
    pub covariance: DMatrix<f64>,
    /// The same without the stated priors' uncertainty: what the frames leave open, the
    /// placement taken as stated. The gate judges this one (it equals `covariance` when no
    /// prior is stated).
    pub covariance_frames: DMatrix<f64>,
    /// Final residual per observation (px), of the robust fit (also when `theta` is then
    /// re-estimated with shared line errors, see `shared_lines`).
    pub residuals: Vec<f64>,
    /// Final robust weight per observation (0 = rejected).
    pub weights: Vec<f64>,
    /// RMS of the residuals of accepted observations (px).
    pub rms_px: f64,
    /// Ratio by which line-clustering inflated the covariance (≥ 1).
    pub design_effect: f64,
}

/// Robust-loss and iteration settings.
#[derive(Debug, Clone, Copy)]
pub struct FitParams {
    /// Huber scale (px): residuals beyond it get down-weighted.
    pub huber_px: f64,
    /// Residuals beyond this many Huber scales are rejected outright.
    pub reject_scales: f64,
    /// Levenberg-Marquardt iterations.
    pub iterations: usize,
    /// How far a painted line may sit from where the field model draws it (1σ, mm); hand-
    /// painted and taped lines are off by this much and bend, which no sample count averages.
    pub line_shift_mm: f64,
    /// How much a painted line may turn against the model (1σ, mm per m of line).
    pub line_tilt_mm_per_m: f64,
    /// Prior 1σ of each offset translation component (mm), when translation is fitted: the
    /// camera sits in a fixed mount, and from one view a shift of a centimetre looks like a
    /// small rotation (docs/pitfalls.md §1), so the lines alone leave it open.
    pub translation_prior_mm: f64,
    /// What one σ of a stated placement prior costs in the fit (px): the noise of the data's
    /// information per sample, so that the prior weighs as much as the stated σ says against
    /// the frames (the fine stage sets it from the previous round's RMS and design effect).
    pub prior_row_px: f64,
}

impl Default for FitParams {
    fn default() -> Self {
        Self {
            huber_px: 0.75,
            reject_scales: 5.0,
            iterations: 12,
            line_shift_mm: 2.0,
            line_tilt_mm_per_m: 1.0,
            translation_prior_mm: 20.0,
            prior_row_px: 1.0,
        }
    }
}

/// Half-length of the chord that stands for the projected centre line at a point (mm).
const CHORD_MM: f64 = 10.0;
/// Residual given to a point whose model line does not project (px): surely rejected.
const UNPROJECTABLE_PX: f64 = 1e3;

/// Signed image distance of a measured point from the model stripe's projected midline:
/// the line halfway between the two projected edges, which is what a midpoint of the two
/// measured edges estimates (the projected centre line lies up to half a pixel off it on
/// near lines, from perspective).
pub(crate) fn residual(view: &CameraView, p: &StripePoint) -> f64 {
    let side = Vector2::new(-p.direction.y, p.direction.x) * p.half_width_mm;
    let mid = |g: Point2<f64>| -> Option<Vector2<f64>> {
        let l = view.project(&Point::new(g.x + side.x, g.y + side.y, 0.0))?;
        let r = view.project(&Point::new(g.x - side.x, g.y - side.y, 0.0))?;
        Some((l.coords + r.coords) / 2.0)
    };
    let (Some(pa), Some(pb)) = (
        mid(p.ground - p.direction * CHORD_MM),
        mid(p.ground + p.direction * CHORD_MM),
    ) else {
        return UNPROJECTABLE_PX;
    };
    let t = pb - pa;
    let len = t.norm();
    if len < 1e-9 {
        return UNPROJECTABLE_PX;
    }
    let normal = Vector2::new(-t.y, t.x) / len;
    (p.pixel.coords - pa).dot(&normal)
}

/// One fit's inputs: the views, their observations and what is fitted.
#[derive(Clone, Copy)]
pub(super) struct Problem<'a> {
    pub intrinsics: &'a Intrinsics,
    pub nominals: &'a [Nominal],
    pub observations: &'a [Observation],
    pub layout: &'a Layout,
    pub params: &'a FitParams,
}

impl Problem<'_> {
    /// The views as the parameters place them.
    pub fn views(&self, theta: &DVector<f64>) -> Vec<CameraView> {
        self.nominals
            .iter()
            .map(|n| CameraView::new(*self.intrinsics, self.layout.pose(theta, n)))
            .collect()
    }

    /// All residuals under parameters: one per observation, then one prior row per free
    /// translation component (see [`FitParams::translation_prior_mm`]), then one per stated
    /// placement prior (see [`Layout::priors`]).
    pub fn residuals(&self, theta: &DVector<f64>) -> DVector<f64> {
        let views = self.views(theta);
        let priors = if self.layout.translation { 3 } else { 0 };
        let prior_mm = self.params.translation_prior_mm;
        let stated = self.layout.priors();
        let q = self.params.prior_row_px;
        DVector::from_iterator(
            self.observations.len() + priors + stated.len(),
            self.observations
                .iter()
                .map(|o| residual(&views[o.view], &o.point))
                .chain((0..priors).map(|k| theta[3 + k] / prior_mm * PRIOR_ROW_PX))
                .chain(stated.iter().map(|(i, sigma)| theta[*i] / sigma * q)),
        )
    }

    /// The Jacobian of the residuals by forward differences from `at`, the residuals at
    /// `theta`, which every caller has already: one evaluation per parameter instead of two.
    /// With steps of a millionth of a radian (a thousandth of a mm) the truncation error is
    /// far below the measurement noise.
    pub fn jacobian(&self, theta: &DVector<f64>, at: &DVector<f64>) -> DMatrix<f64> {
        let steps = self.layout.steps();
        let mut j = DMatrix::zeros(at.len(), steps.len());
        for (k, step) in steps.iter().enumerate() {
            let mut plus = theta.clone();
            plus[k] += step;
            j.set_column(k, &((self.residuals(&plus) - at) / *step));
        }
        j
    }
}

/// What a prior deviation of one σ costs, in residual px: about one measurement's RMS, so the
/// prior weighs like a single good point and only decides directions the lines leave open.
const PRIOR_ROW_PX: f64 = 0.25;

/// Huber weights with hard rejection far out; the last `stated` rows, a stated prior's, are
/// Gaussian: weight one.
fn weights(r: &DVector<f64>, params: &FitParams, stated: usize) -> Vec<f64> {
    let robust = r.len() - stated;
    r.iter()
        .enumerate()
        .map(|(i, &x)| {
            if i >= robust {
                return 1.0;
            }
            let a = x.abs();
            if a > params.reject_scales * params.huber_px {
                0.0
            } else if a <= params.huber_px {
                1.0
            } else {
                params.huber_px / a
            }
        })
        .collect()
}

/// Fits the parameters by iteratively reweighted Levenberg-Marquardt from `start`.
pub fn fit(
    intrinsics: &Intrinsics,
    nominals: &[Nominal],
    observations: &[Observation],
    layout: &Layout,
    start: &DVector<f64>,
    params: &FitParams,
) -> FitResult {
    let problem = Problem {
        intrinsics,
        nominals,
        observations,
        layout,
        params,
    };
    let eval = |theta: &DVector<f64>| problem.residuals(theta);
    let jacobian = |theta: &DVector<f64>, at: &DVector<f64>| problem.jacobian(theta, at);
    let cost = |r: &DVector<f64>, w: &[f64]| r.iter().zip(w).map(|(x, w)| w * x * x).sum::<f64>();
    let mut theta = start.clone();
    let mut lambda = 1e-3;
    let mut r = eval(&theta);
    let stated = layout.priors();
    for _ in 0..params.iterations {
        let w = weights(&r, params, stated.len());
        let j = jacobian(&theta, &r);
        let (a, g) = normal_equations(&j, &r, &w);
        if !damped_step(&a, &g, &mut lambda, &mut theta, &mut r, eval, |r| {
            cost(r, &w)
        }) {
            break;
        }
    }
    let w = weights(&r, params, stated.len());
    let j = jacobian(&theta, &r);
    let score = Score {
        rows: &j,
        scale: &w,
    };
    let stated_rows = stated.len();
    let (statistical, design_effect) =
        covariance(&j, &score, None, &r, &w, observations, stated_rows);
    let views = problem.views(&theta);
    let covariance_frames =
        statistical + field_tolerance(&j, &score, &w, observations, &views, params);
    let covariance = &covariance_frames + prior_uncertainty(&j, &score, &stated, params);
    let accepted: Vec<f64> = r
        .iter()
        .take(observations.len())
        .zip(&w)
        .filter(|(_, w)| **w > 0.0)
        .map(|(x, _)| *x)
        .collect();
    let rms_px = if accepted.is_empty() {
        f64::INFINITY
    } else {
        (accepted.iter().map(|x| x * x).sum::<f64>() / accepted.len() as f64).sqrt()
    };
    FitResult {
        theta,
        covariance,
        covariance_frames,
        residuals: r.iter().copied().collect(),
        weights: w,
        rms_px,
        design_effect,
    }
}

/// JᵀWJ and JᵀWr.
fn normal_equations(j: &DMatrix<f64>, r: &DVector<f64>, w: &[f64]) -> (DMatrix<f64>, DVector<f64>) {
    let wj = weighted_rows(j, w);
    (wj.tr_mul(j), wj.tr_mul(r))
}

/// One Levenberg-Marquardt step on the normal equations `a`·δ = −`g`: the damping `lambda`
/// grows until a step lowers `cost`, and shrinks after one did. Moves `theta` and its
/// residuals `r`; false when no step gained more than a millionth of the cost (converged).
pub(super) fn damped_step(
    a: &DMatrix<f64>,
    g: &DVector<f64>,
    lambda: &mut f64,
    theta: &mut DVector<f64>,
    r: &mut DVector<f64>,
    residuals: impl Fn(&DVector<f64>) -> DVector<f64>,
    cost: impl Fn(&DVector<f64>) -> f64,
) -> bool {
    for _ in 0..6 {
        let mut damped = a.clone();
        for k in 0..a.nrows() {
            damped[(k, k)] += *lambda * a[(k, k)].max(1e-9);
        }
        let Some(delta) = damped.lu().solve(&(-g)) else {
            *lambda *= 10.0;
            continue;
        };
        let next = &*theta + &delta;
        let rn = residuals(&next);
        let (before, after) = (cost(r), cost(&rn));
        if after < before {
            *theta = next;
            *r = rn;
            *lambda = (*lambda * 0.3).max(1e-7);
            return before - after > 1e-6 * before;
        }
        *lambda *= 10.0;
    }
    false
}

/// W·J: each row of `j` times its weight.
pub(super) fn weighted_rows(j: &DMatrix<f64>, w: &[f64]) -> DMatrix<f64> {
    let mut wj = j.clone();
    for (i, &wi) in w.iter().enumerate() {
        wj.row_mut(i).scale_mut(wi);
    }
    wj
}

/// The estimator's score rows: the estimate solves Σᵢ rowsᵢ·scaleᵢ·rᵢ = 0. The ordinary fit's
/// are J's rows with the robust weights; a weighted estimate has its own rows, scale one.
pub(super) struct Score<'a> {
    pub rows: &'a DMatrix<f64>,
    pub scale: &'a [f64],
}

impl Score<'_> {
    /// Row i's score for a residual change `x`.
    fn of(&self, i: usize, x: f64) -> DVector<f64> {
        self.rows.row(i).transpose() * (self.scale[i] * x)
    }

    /// Σᵢ rowsᵢ·scaleᵢ·Jᵢᵀ, the matrix the estimate's linearisation inverts.
    fn bread(&self, j: &DMatrix<f64>) -> DMatrix<f64> {
        weighted_rows(self.rows, self.scale).tr_mul(j)
    }
}

/// One feature's sums for [`field_tolerance`]: its key, Σ Uᵢᵀsᵢ, and each sample's
/// position along the line with its contribution.
type ToleranceGroup = (Feature, DVector<f64>, Vec<(f64, DVector<f64>)>);

/// The covariance the painted field's own tolerance adds: each line may sit
/// [`FitParams::line_shift_mm`] off its drawn place and turn by [`FitParams::line_tilt_mm_per_m`],
/// one error for all its samples. Without this term a view of three long lines reports a
/// σ of a few thousandths of a degree, which no real field supports.
///
/// `score` is the estimator's (J and the weights for the ordinary fit).
pub(super) fn field_tolerance(
    j: &DMatrix<f64>,
    score: &Score,
    w: &[f64],
    observations: &[Observation],
    views: &[CameraView],
    params: &FitParams,
) -> DMatrix<f64> {
    let n = j.ncols();
    let Some(a_inv) = score.bread(j).try_inverse() else {
        return DMatrix::zeros(n, n);
    };
    // Per feature: Σ Uᵢᵀ sᵢ for a shift, and the same weighted by position for a tilt.
    let mut groups: Vec<ToleranceGroup> = Vec::new();
    for (i, o) in observations.iter().enumerate() {
        if w[i] == 0.0 {
            continue;
        }
        let p = &o.point;
        let contribution = score.of(i, shift_sensitivity(&views[o.view], p));
        let along = p.ground.coords.dot(&p.direction);
        // One painted line has one placement error, whichever views see it.
        let key = p.feature;
        match groups.iter_mut().find(|(k, _, _)| *k == key) {
            Some((_, g, t)) => {
                *g += &contribution;
                t.push((along, contribution));
            }
            None => groups.push((key, contribution.clone(), vec![(along, contribution)])),
        }
    }
    let mut meat = DMatrix::zeros(n, n);
    let shift2 = params.line_shift_mm.powi(2);
    let tilt2 = (params.line_tilt_mm_per_m / 1000.0).powi(2);
    for (_, g, parts) in &groups {
        meat += g * g.transpose() * shift2;
        let mean = parts.iter().map(|(s, _)| s).sum::<f64>() / parts.len() as f64;
        let mut h = DVector::zeros(n);
        for (s, c) in parts {
            h += c * (s - mean);
        }
        meat += &h * h.transpose() * tilt2;
    }
    &a_inv * meat * &a_inv
}

/// Image displacement of a sample's residual per mm of sideways ground shift of its line.
pub(super) fn shift_sensitivity(view: &CameraView, p: &StripePoint) -> f64 {
    let side = Vector2::new(-p.direction.y, p.direction.x);
    displacement_sensitivity(view, p, side)
}

/// Change of a sample's residual per mm of ground displacement of its shape along `d`.
pub(super) fn displacement_sensitivity(view: &CameraView, p: &StripePoint, d: Vector2<f64>) -> f64 {
    let moved = StripePoint {
        ground: p.ground + d,
        ..*p
    };
    residual(view, p) - residual(view, &moved)
}

/// The covariance a stated placement prior adds: the robot really stands off its stated
/// placement by about the prior's σ, and the fit, held there by the prior's rows, carries
/// that error into the offset, A⁻¹·(Σ q⁴/σ²)·A⁻¹ for rows q·θ/σ. With q² the data's noise
/// per sample (as the fine stage sets it) the total is the Bayesian posterior's covariance.
pub(super) fn prior_uncertainty(
    j: &DMatrix<f64>,
    score: &Score,
    stated: &[(usize, f64)],
    params: &FitParams,
) -> DMatrix<f64> {
    let n = j.ncols();
    if stated.is_empty() {
        return DMatrix::zeros(n, n);
    }
    let Some(a_inv) = score.bread(j).try_inverse() else {
        return DMatrix::from_element(n, n, f64::INFINITY);
    };
    let q2 = params.prior_row_px.powi(2);
    let mut meat = DMatrix::zeros(n, n);
    for (i, sigma) in stated {
        meat[(*i, *i)] += q2 * q2 / sigma.powi(2);
    }
    &a_inv * meat * &a_inv
}

/// s²·A⁻¹ with A the score's bread (s²(JᵀWJ)⁻¹ for the ordinary fit), or s²·A⁻¹·M·A⁻¹ when
/// the score is not the ordinary one (M = UᵀW⁻¹U, `spread`), inflated by the
/// line-clustered sandwich ratio. The last `stated` rows are a stated prior's: they are no
/// measurements, so they count neither in s² nor in what s² multiplies (their uncertainty is
/// [`prior_uncertainty`]'s).
pub(super) fn covariance(
    j: &DMatrix<f64>,
    score: &Score,
    spread: Option<&DMatrix<f64>>,
    r: &DVector<f64>,
    w: &[f64],
    observations: &[Observation],
    stated: usize,
) -> (DMatrix<f64>, f64) {
    let n = j.ncols();
    let Some(a_inv) = score.bread(j).try_inverse() else {
        return (DMatrix::from_element(n, n, f64::INFINITY), 1.0);
    };
    let measured = r.len() - stated;
    let used = w[..measured].iter().filter(|&&x| x > 0.0).count();
    let dof = used.saturating_sub(n).max(1) as f64;
    let s2 = r
        .iter()
        .zip(w)
        .take(measured)
        .map(|(x, w)| w * x * x)
        .sum::<f64>()
        / dof;
    // What s² multiplies: the bread without the stated priors' rows.
    let data = if stated == 0 {
        a_inv.clone()
    } else {
        let rows = j.rows(0, measured).into_owned();
        let measured_bread = Score {
            rows: &rows,
            scale: &score.scale[..measured],
        }
        .bread(&rows);
        &a_inv * measured_bread * &a_inv
    };
    let standard = match spread {
        Some(m) => &a_inv * m * &a_inv * s2,
        None => data * s2,
    };
    // Clusters: one per (view, feature).
    let mut clusters: Vec<((usize, Feature), DVector<f64>)> = Vec::new();
    for (i, o) in observations.iter().enumerate() {
        if w[i] == 0.0 {
            continue;
        }
        let key = (o.view, o.point.feature);
        let score = score.of(i, r[i]);
        match clusters.iter_mut().find(|(k, _)| *k == key) {
            Some((_, s)) => *s += score,
            None => clusters.push((key, score)),
        }
    }
    let g = clusters.len() as f64;
    if g < 2.0 {
        return (standard, 1.0);
    }
    let mut meat = DMatrix::zeros(n, n);
    for (_, s) in &clusters {
        meat += s * s.transpose();
    }
    let clustered = &a_inv * meat * &a_inv * (g / (g - 1.0));
    // The mean of the parameters' ratios. A parameter the frames barely inform, held by a
    // stated prior, has a data variance near zero in both and a ratio of rounding noise: the
    // ratios are weighed by the share of each parameter's whole variance that is the data's
    // (all of it, and so today's plain mean, with no prior stated).
    let share = |k: usize| {
        if stated == 0 {
            1.0
        } else {
            (standard[(k, k)] / (s2 * a_inv[(k, k)]).max(1e-300)).clamp(0.0, 1.0)
        }
    };
    let ratio = (0..n)
        .map(|k| share(k) * clustered[(k, k)] / standard[(k, k)].max(1e-300))
        .sum::<f64>()
        / (0..n).map(share).sum::<f64>().max(1e-300);
    let effect = ratio.max(1.0);
    (standard * effect, effect)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::Freedom;
    use crate::sim::{plan_scenario, ScenarioParams};

    /// Catches a heading turned about the wrong point, in the wrong order with the shift or
    /// the offset, or in the wrong sense: the fit's pose with the hidden placement error and
    /// offset of a scene set down by eye is the pose its frames were rendered from.
    #[test]
    fn a_pose_with_the_hidden_heading_and_shift_is_the_true_pose() {
        let params = ScenarioParams {
            views: 4,
            placement: Freedom::Free,
            max_placement_error_mm: 300.0,
            max_heading_error_deg: 15.0,
            head_pitch_span_deg: 10.0,
            ..ScenarioParams::default()
        };
        let plan = plan_scenario(23, &params).unwrap();
        assert!(
            plan.heading_error_deg.abs() > 1.0,
            "{}",
            plan.heading_error_deg
        );
        let layout = Layout {
            translation: false,
            placement: true,
            heading: true,
            body: false,
            ..Layout::ROTATION
        };
        let mut theta = layout.from_offset(&plan.offset.to_isometry());
        let p = layout.placement_index();
        theta[p] = plan.placement_error_mm[0];
        theta[p + 1] = plan.placement_error_mm[1];
        theta[layout.heading_index()] = plan.heading_error_deg.to_radians();
        let views: Vec<_> = plan
            .nominal_poses
            .iter()
            .zip(&plan.torso_splits)
            .map(|(n, t)| (*n, Some(*t)))
            .collect();
        let pivot = placement_pivot(&views);
        assert!(
            (pivot[0] - plan.placement.x_mm).abs() < 1e-9
                && (pivot[1] - plan.placement.y_mm).abs() < 1e-9,
            "pivot {pivot:?} is not where the robot stands"
        );
        for (k, (nominal, truth)) in plan.nominal_poses.iter().zip(&plan.true_poses).enumerate() {
            let nominal = Nominal {
                camera: *nominal,
                torso: Some(plan.torso_splits[k]),
                pivot,
            };
            let pose = layout.pose(&theta, &nominal);
            let angle = (pose.inner.rotation.inverse() * truth.inner.rotation).angle();
            let distance = (pose.inner.translation.vector - truth.inner.translation.vector).norm();
            assert!(
                angle < 1e-9 && distance < 1e-6,
                "view {k}: {angle} rad, {distance} mm"
            );
        }
        // Without the heading the poses are off: the test sees it.
        theta[layout.heading_index()] = 0.0;
        let off = layout.pose(
            &theta,
            &Nominal {
                camera: plan.nominal_poses[0],
                torso: None,
                pivot,
            },
        );
        assert!((off.inner.rotation.inverse() * plan.true_poses[0].inner.rotation).angle() > 0.01);
    }

    /// Catches a layout that reads the heading where the shift or the body is, or steps it
    /// by a millimetre's worth (a radian-sized parameter needs the rotations' step).
    #[test]
    fn the_heading_is_the_last_placement_parameter_with_a_rotation_step() {
        let layout = Layout {
            translation: true,
            placement: true,
            heading: true,
            body: true,
            ..Layout::ROTATION
        };
        assert_eq!(layout.len(), 3 + 3 + 3 + 2);
        assert_eq!(layout.heading_index(), 8);
        assert_eq!(layout.body_index(), 9);
        assert_eq!(layout.steps()[8], 1e-6);
        assert_eq!(layout.steps()[6], 1e-3);
    }
}
