//! Stage k: the quality gate. A result that fails it is an error with the reason and the
//! numbers, never an answer: a wrong offset is worse than none.

use super::fit::Observation;
use super::{GateOptions, OffsetSigma, PlacementPrior};
use crate::field::FieldModel;
use crate::geometry::Offset;
use crate::pipeline::contrast::StripeContrast;
use crate::pipeline::measure::Feature;

/// Why an answer was refused: the kind, for tests, the JSON's `reason` and the journal's
/// field; the message, one line with the numbers and the fix, for a person.
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    /// What kind of bound the answer broke.
    pub kind: RefusalKind,
    /// The one-line message.
    pub message: String,
}

impl Refusal {
    fn new(kind: RefusalKind, message: String) -> Self {
        Self { kind, message }
    }
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

/// The kinds of refusal, named in the JSON as [`RefusalKind::name`] gives them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RefusalKind {
    /// The reprojection RMS is beyond its bound: the lines do not fit the model.
    Rms,
    /// Too few fitted points along or across the field.
    TooFewPoints,
    /// Too few fitted points where the frame shows a stripe brighter than the carpet.
    UnseenStripes,
    /// The frames support too small a share of the model in view.
    Support,
    /// The placement or heading cannot be told from the camera's rotation.
    PlacementOpen,
    /// The rotation cannot be told from the translation.
    TranslationOpen,
    /// An offset angle beyond its bound.
    RotationTooLarge,
    /// An offset translation beyond its bound.
    TranslationTooLarge,
    /// An offset's 1σ beyond its bound.
    Uncertainty,
    /// Two different answers fit the frames about equally well.
    Ambiguous,
    /// A view left out for disagreeing calibrates alone clearly away from the answer.
    Contradicted,
}

impl RefusalKind {
    /// The kind's name in the JSON and the journal.
    pub fn name(self) -> &'static str {
        match self {
            Self::Rms => "rms",
            Self::TooFewPoints => "too_few_points",
            Self::UnseenStripes => "unseen_stripes",
            Self::Support => "support",
            Self::PlacementOpen => "placement_open",
            Self::TranslationOpen => "translation_open",
            Self::RotationTooLarge => "rotation_too_large",
            Self::TranslationTooLarge => "translation_too_large",
            Self::Uncertainty => "uncertainty",
            Self::Ambiguous => "ambiguous",
            Self::Contradicted => "contradicted",
        }
    }
}

/// What the gate looks at.
#[derive(Debug, Clone, Copy)]
pub struct GateInput<'a> {
    /// The measured offset.
    pub offset: &'a Offset,
    /// Its 1σ.
    pub sigma: &'a OffsetSigma,
    /// RMS of the accepted residuals (px).
    pub rms_px: f64,
    /// Image width, to scale pixel bounds from 640 px.
    pub width_px: u32,
    /// The fit's accepted observations.
    pub observations: &'a [Observation],
    /// Robust weights of the observations (0 = rejected).
    pub weights: &'a [f64],
    /// Whether the translation was fitted.
    pub translation_free: bool,
    /// Model sample positions in view at the fitted pose, all views.
    pub model_samples: usize,
    /// With placement free: the offset's 1σ had the robot's heading been known, and had its
    /// whole placement (position and heading) been known. When these pass where [`Self::sigma`]
    /// does not, the placement is what the views leave open, and the refusal says so.
    pub sigma_if_known: Option<PlacementKnown>,
    /// With the translation fitted: the offset's 1σ had its translation been known. When
    /// this passes where [`Self::sigma`] does not, the rotation is open only because the
    /// views cannot tell it from a translation (docs/pitfalls.md §1), and the refusal says so.
    pub sigma_if_translation_known: Option<OffsetSigma>,
    /// With the translation fitted: its 1σ (mm) had the rotation been known. When this
    /// passes where the translation's σ does not, the translation is open only because the
    /// views cannot tell it from a rotation, and the refusal says so.
    pub translation_if_rotation_known: Option<[f64; 3]>,
    /// How bright each fitted feature's stripe is against the carpet beside it at the fitted
    /// pose, by view (the fit's numbering, as in the observations).
    pub contrast: &'a [(usize, StripeContrast)],
    /// The scene's index of each of the fit's views, for messages.
    pub scene_views: &'a [usize],
    /// What the scene or config states of the placement, for messages.
    pub prior: &'a PlacementPrior,
}

/// The offset's 1σ under a placement taken as known (the conditional covariance).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacementKnown {
    /// 1σ with the heading known (position still fitted).
    pub heading: OffsetSigma,
    /// 1σ with position and heading known.
    pub placement: OffsetSigma,
    /// How far the views' nominal camera pitches spread (deg): a heading error and a camera
    /// yaw look alike from views at one pitch, and make the fit singular (σ not a number).
    pub camera_pitch_span_deg: f64,
}

/// Why the offset's rotation is open when a known translation would close it: from one view,
/// or from views at nearby head poses, a small turn and a centimetre of camera shift look
/// alike (docs/pitfalls.md §1).
fn translation_left_open(input: &GateInput, gate: &GateOptions) -> Option<Refusal> {
    let known = input.sigma_if_translation_known?;
    let bound = gate.max_sigma_rotation_deg;
    let (s, k) = (input.sigma, known);
    let (name, open, closed) = [
        ("yaw", s.yaw_deg, k.yaw_deg),
        ("pitch", s.pitch_deg, k.pitch_deg),
        ("roll", s.roll_deg, k.roll_deg),
    ]
    .into_iter()
    .find(|(_, v, _)| !within(*v, bound))?;
    if !angles_within(&known, bound) {
        return None;
    }
    // NaN when the fit is singular: said so, not shown as a number.
    let open = if open.is_nan() {
        "not determined".to_string()
    } else {
        format!("{open:.3}°")
    };
    Some(Refusal::new(RefusalKind::TranslationOpen, format!(
        "offset {name} uncertainty {open} exceeds {bound:.3}° because these views cannot tell the camera's rotation from its translation (translation_mm; {closed:.3}° had the translation been known): add views at other head yaws, or fit rotation only (translation = \"fixed\")"
    )))
}

/// Views whose camera pitches spread less than this (deg) are at one head pitch.
pub const ONE_PITCH_SPAN_DEG: f64 = 2.0;

/// Whether all three angle σ are within the bound.
fn angles_within(s: &OffsetSigma, bound: f64) -> bool {
    [s.yaw_deg, s.pitch_deg, s.roll_deg]
        .iter()
        .all(|v| within(*v, bound))
}

/// Why the offset's rotation is open when a known placement would close it: a heading
/// error turns the views about the world vertical, as a camera yaw does at one head pitch.
fn placement_left_open(input: &GateInput, gate: &GateOptions) -> Option<Refusal> {
    let known = input.sigma_if_known?;
    let bound = gate.max_sigma_rotation_deg;
    let s = input.sigma;
    if angles_within(s, bound) {
        return None;
    }
    // NaN when the fit is singular: said so, not shown as a small number.
    let angles = [s.yaw_deg, s.pitch_deg, s.roll_deg];
    let worst = if angles.iter().any(|v| v.is_nan()) {
        "not determined".to_string()
    } else {
        format!("{:.2}°", angles.iter().fold(0.0f64, |a, b| a.max(*b)))
    };
    let span = known.camera_pitch_span_deg;
    let stated = input.prior;
    let open = |message: String| Refusal::new(RefusalKind::PlacementOpen, message);
    if stated.position_mm.is_some() || stated.heading_deg.is_some() {
        // The placement is known as well as stated, no better: the frames would have to
        // tell it from the camera's rotation.
        let show = |v: Option<f64>| v.map_or("free".to_string(), |v| format!("±{v}"));
        return angles_within(&known.placement, bound).then(|| {
            open(format!(
                "the robot's placement as stated ({} mm, heading {}°) leaves the camera's rotation open in these views (offset uncertainty {worst}, {bound:.2}° allowed): add views at other head yaws and pitches, or state the placement more closely ([placement] sigma_mm, sigma_heading_deg)",
                show(stated.position_mm),
                show(stated.heading_deg)
            ))
        });
    }
    if span < ONE_PITCH_SPAN_DEG {
        Some(open(format!(
            "the robot's heading and the camera's yaw cannot be told apart from views at one head pitch (offset uncertainty {worst}, {bound:.2}° allowed): add views at other head pitches, or, if the robot faces exactly as placed, set heading = \"fixed\""
        )))
    } else if angles_within(&known.heading, bound) {
        Some(open(format!(
            "the robot's heading and the camera's yaw are told apart only weakly by views {span:.0}° apart in head pitch (offset uncertainty {worst}, {bound:.2}° allowed): add views at head pitches farther apart, or, if the robot faces exactly as placed, set heading = \"fixed\""
        )))
    } else if angles_within(&known.placement, bound) {
        Some(open(format!(
            "the robot's placement (position and heading) and the camera's rotation cannot be told apart from these views (offset uncertainty {worst}, {bound:.2}° allowed): add views at other head yaws and pitches, or, if the robot faces exactly as placed, set heading = \"fixed\""
        )))
    } else {
        None
    }
}

/// Accepted points along field x and field y (centre-circle points count half to each).
pub fn points_per_direction(
    model: &FieldModel,
    observations: &[Observation],
    weights: &[f64],
) -> [f64; 2] {
    count_per_direction(model, observations, weights, |_| true)
}

/// A feature's stripe counts as seen when, at the fitted pose, it is brighter than the
/// carpet on one side at least by this much (grey levels; as the image line-edge stage asks
/// of a stripe)...
pub const MIN_STRIPE_CONTRAST: f64 = 8.0;
/// ... beyond this many standard errors.
pub const STRIPE_SIGMAS: f64 = 3.0;

/// Whether the frame shows the feature as a painted stripe where the fit draws it.
pub fn is_seen(contrast: &StripeContrast) -> bool {
    contrast.brighter_side(STRIPE_SIGMAS) >= MIN_STRIPE_CONTRAST
}

/// [`points_per_direction`] on the features seen as painted stripes at the fitted pose
/// (`contrast`, by view): a fit that followed a shadow's edge or the carpet's noise finds
/// its lines no brighter there than the carpet beside them.
pub fn seen_points_per_direction(
    model: &FieldModel,
    observations: &[Observation],
    weights: &[f64],
    contrast: &[(usize, StripeContrast)],
) -> [f64; 2] {
    count_per_direction(model, observations, weights, |o| {
        contrast
            .iter()
            .any(|(v, c)| *v == o.view && c.feature == o.point.feature && is_seen(c))
    })
}

/// Accepted points per direction among the observations `keep` keeps.
fn count_per_direction(
    model: &FieldModel,
    observations: &[Observation],
    weights: &[f64],
    keep: impl Fn(&Observation) -> bool,
) -> [f64; 2] {
    let mut counts = [0.0, 0.0];
    for (o, &w) in observations.iter().zip(weights) {
        if w == 0.0 || !keep(o) {
            continue;
        }
        let straight = match o.point.feature {
            Feature::Line(i) => &model.lines[i],
            Feature::Mark(i) => &model.marks[i],
            Feature::Circle => {
                counts[0] += 0.5;
                counts[1] += 0.5;
                continue;
            }
        };
        let d = straight.direction();
        counts[if d.x.abs() >= d.y.abs() { 0 } else { 1 }] += 1.0;
    }
    counts
}

/// The fitted features not seen as stripes, most points first, with their contrast on each
/// side: "view 2 halfway line −4.0 / +2.2 grey levels".
fn unseen_features(model: &FieldModel, input: &GateInput) -> String {
    let mut unseen: Vec<&(usize, StripeContrast)> =
        input.contrast.iter().filter(|(_, c)| !is_seen(c)).collect();
    unseen.sort_by_key(|(_, c)| std::cmp::Reverse(c.samples));
    let named: Vec<String> = unseen
        .iter()
        .take(2)
        .map(|(v, c)| {
            let name = match c.feature {
                Feature::Line(i) => model.lines[i].name.clone(),
                Feature::Mark(_) => "penalty mark".to_string(),
                Feature::Circle => "centre circle".to_string(),
            };
            let view = match input.scene_views {
                [_] => String::new(),
                views => format!("view {} ", views.get(*v).map_or(*v, |i| *i) + 1),
            };
            format!(
                "{view}{name} {:+.1} / {:+.1} grey levels",
                c.mean[0], c.mean[1]
            )
        })
        .collect();
    if named.is_empty() {
        "no stripe measured".to_string()
    } else {
        named.join(", ")
    }
}

/// Share of the model's sample positions (`samples`) where the fit accepted a measured
/// point (the observations' `weights` above zero).
pub fn model_support(weights: &[f64], samples: usize) -> f64 {
    weights.iter().filter(|w| **w > 0.0).count() as f64 / samples.max(1) as f64
}

/// Whether `value` is at most `bound`; false for NaN, so a broken number never passes.
fn within(value: f64, bound: f64) -> bool {
    value <= bound
}

/// Checks a result against the bounds; the error says what failed, with the numbers.
pub fn check(model: &FieldModel, input: &GateInput, gate: &GateOptions) -> Result<(), Refusal> {
    let scale = crate::geometry::resolution_scale(input.width_px);
    let max_rms = gate.max_rms_px * scale;
    if !within(input.rms_px, max_rms) {
        return Err(Refusal::new(RefusalKind::Rms, format!(
            "reprojection RMS {:.2} px exceeds {:.2} px: the lines do not fit the field model (wrong field preset, intrinsics or placement?)",
            input.rms_px, max_rms
        )));
    }
    let [nx, ny] = points_per_direction(model, input.observations, input.weights);
    let need = gate.min_points_per_direction as f64;
    if nx < need || ny < need {
        return Err(Refusal::new(RefusalKind::TooFewPoints, format!(
            "only {nx:.0} points on lines along the field and {ny:.0} across it, {need:.0} needed in each: point the camera where lines of both directions are in view"
        )));
    }
    let [sx, sy] =
        seen_points_per_direction(model, input.observations, input.weights, input.contrast);
    if sx < need || sy < need {
        return Err(Refusal::new(RefusalKind::UnseenStripes, format!(
            "only {sx:.0} points on lines along the field and {sy:.0} across it lie where the frame shows a stripe brighter than the carpet beside it, {need:.0} needed in each ({}): the fit followed a shadow's edge or the frame's noise; calibrate with more light on the field, or where more lines are in view",
            unseen_features(model, input)
        )));
    }
    // The weights past the observations belong to the fit's priors, not to the frames.
    let weights = &input.weights[..input.observations.len()];
    let accepted = weights.iter().filter(|w| **w > 0.0).count();
    let support = model_support(weights, input.model_samples);
    if support < gate.min_model_support {
        return Err(Refusal::new(RefusalKind::Support, format!(
            "the frames show only {:.0} % of the field model in view ({accepted} of {} sample positions), {:.0} % needed: the fit may have locked onto shadows, boards or wrong lines; calibrate where more lines are in view and unoccluded",
            100.0 * support,
            input.model_samples,
            100.0 * gate.min_model_support
        )));
    }
    // Before the offset's size: a heading taken up by the yaw makes the yaw large, too.
    if let Some(reason) = placement_left_open(input, gate) {
        return Err(reason);
    }
    // Before the offset's size too: a rotation traded for a translation can be large.
    if let Some(reason) = translation_left_open(input, gate) {
        return Err(reason);
    }
    let o = input.offset;
    for (name, v) in [
        ("yaw", o.yaw_deg),
        ("pitch", o.pitch_deg),
        ("roll", o.roll_deg),
    ] {
        if !within(v.abs(), gate.max_rotation_deg) {
            return Err(Refusal::new(RefusalKind::RotationTooLarge, format!(
                "offset {name} {v:.2}° is beyond ±{:.1}°: the camera cannot sit that far off; check the robot's placement and head joints",
                gate.max_rotation_deg
            )));
        }
    }
    for (axis, v) in ["x", "y", "z"].iter().zip(o.translation_mm) {
        if !within(v.abs(), gate.max_translation_mm) {
            return Err(Refusal::new(
                RefusalKind::TranslationTooLarge,
                format!(
                    "offset translation {axis} {v:.1} mm is beyond ±{:.0} mm",
                    gate.max_translation_mm
                ),
            ));
        }
    }
    let s = input.sigma;
    for (name, v) in [
        ("yaw", s.yaw_deg),
        ("pitch", s.pitch_deg),
        ("roll", s.roll_deg),
    ] {
        if !within(v, gate.max_sigma_rotation_deg) {
            return Err(Refusal::new(RefusalKind::Uncertainty, format!(
                "offset {name} uncertainty {v:.3}° exceeds {:.3}°: too few or too short lines in view",
                gate.max_sigma_rotation_deg
            )));
        }
    }
    if input.translation_free {
        let bound = gate.max_sigma_translation_mm;
        let known = input.translation_if_rotation_known;
        for (k, (axis, v)) in ["x", "y", "z"].iter().zip(s.translation_mm).enumerate() {
            if within(v, bound) {
                continue;
            }
            // Open only for want of the rotation: the same trade as above, seen from the
            // translation's side (docs/pitfalls.md §1).
            return Err(match known.filter(|t| t.iter().all(|t| within(*t, bound))) {
                Some(t) => Refusal::new(RefusalKind::TranslationOpen, format!(
                    "translation {axis} uncertainty {v:.1} mm exceeds {bound:.1} mm because these views cannot tell the camera's rotation from its translation ({:.1} mm had the rotation been known): add views at other head yaws, or fit rotation only (translation = \"fixed\")",
                    t[k]
                )),
                None => Refusal::new(RefusalKind::Uncertainty, format!(
                    "translation {axis} uncertainty {v:.1} mm exceeds {bound:.1} mm: add views at other head yaws or fit rotation only"
                )),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Offset;

    fn sigma(angle_deg: f64) -> OffsetSigma {
        OffsetSigma {
            yaw_deg: angle_deg,
            pitch_deg: 0.02,
            roll_deg: 0.02,
            translation_mm: [0.0; 3],
        }
    }

    /// Catches a refusal that blames one head pitch for a heading whose uncertainty the
    /// scene states: the stated placement, not the missing pitch, leaves the yaw open.
    #[test]
    fn a_yaw_left_open_by_a_stated_placement_says_so_and_names_its_keys() {
        let open = sigma(0.24);
        let known = PlacementKnown {
            heading: sigma(0.23),
            placement: sigma(0.05),
            camera_pitch_span_deg: 0.0,
        };
        let input = |prior| GateInput {
            offset: &Offset::ZERO,
            sigma: &open,
            rms_px: 0.3,
            width_px: 640,
            observations: &[],
            weights: &[],
            translation_free: false,
            model_samples: 0,
            sigma_if_known: Some(known),
            sigma_if_translation_known: None,
            translation_if_rotation_known: None,
            contrast: &[],
            scene_views: &[0],
            prior,
        };
        let gate = GateOptions::default();
        let stated = PlacementPrior {
            position_mm: Some(40.0),
            heading_deg: Some(1.0),
            ..PlacementPrior::NONE
        };
        let reason = placement_left_open(&input(&stated), &gate).unwrap();
        assert_eq!(reason.kind, RefusalKind::PlacementOpen);
        let reason = reason.message;
        assert!(
            reason.contains("placement as stated (±40 mm, heading ±1°)")
                && reason.contains("sigma_heading_deg"),
            "{reason}"
        );
        let unstated = placement_left_open(&input(&PlacementPrior::NONE), &gate).unwrap();
        assert_eq!(unstated.kind, RefusalKind::PlacementOpen);
        let unstated = unstated.message;
        assert!(unstated.contains("one head pitch"), "{unstated}");
    }
}
