//! Scenarios with known truth: a robot placed where a team would calibrate, a hidden camera
//! offset (and placement error), one or four views rendered from the true camera, and the
//! nominal poses the kinematics would report. Everything follows from the seed and params.
//!
//! Definitions (docs/conventions.md#offsets):
//! `T_true = Translate(dx, dy, 0) · Turn(dθ) · T_nominal · T_offset`,
//! where (dx, dy, dθ) is the placement error: the robot stands at its nominal placement plus
//! (dx, dy), turned by dθ about the vertical through its nominal ground point (`Turn`, zero
//! unless a heading error is asked for).

use super::dressing::{draw_boards, draw_render_options, place_occluders, EffectLevel};
use super::options::RenderOptions;
use super::placement::{draw_stance, head_yaws_deg, on_field, Site, Stance};
use super::props::Props;
use super::render::render_frame;
use super::rng::Rng;
use super::visibility::{is_calibratable, visible_lines, DirectionVisibility};
use crate::calibration::{FitOptions, Freedom};
use crate::field::{FieldDimensions, FieldModel, UnknownPreset};
use crate::geometry::{Camera, CameraView, EulerZyx, Intrinsics, Isometry, Offset, World};
use crate::kinematics::{world_from_camera, BodyState, CameraName, Placement, TorsoSplit};
use image::GrayImage;
use nalgebra::Point2;
use serde::{Deserialize, Serialize};

/// Stance draws before falling back to the documented default stance.
const STANCE_ATTEMPTS: usize = 400;
/// The true robot position keeps this far inside the outer lines (mm).
const FIELD_MARGIN_MM: f64 = 150.0;

/// What a scenario contains; the seed decides the rest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioParams {
    /// Field preset, "spl2020" or "spl2019".
    pub preset: String,
    /// Frame width (px): 640 or 1280; the height is three quarters of it.
    pub width_px: u32,
    /// Views of the same placement: 1, or 4 at head yaws spread over about ±35°.
    pub views: usize,
    /// Whether the offset has a translation (`free`) or is a rotation (`fixed`).
    pub translation: Freedom,
    /// Whether the robot stands off its nominal placement (`free`).
    pub placement: Freedom,
    /// Largest offset angle, each of yaw, pitch, roll (deg).
    pub max_rotation_deg: f64,
    /// Largest offset translation component when translation is free (mm).
    pub max_translation_mm: f64,
    /// Largest placement error in x and y when placement is free (mm).
    pub max_placement_error_mm: f64,
    /// Camera and field imperfections.
    pub effects: EffectLevel,
    /// Whether the lens has distortion (k1 in [-0.1, 0.05], small k2, p1, p2).
    pub distortion: bool,
    /// Goals, the room and boards beyond the carpet.
    pub clutter: bool,
    /// Robots standing in view.
    pub robots: usize,
    /// Balls lying in view.
    pub balls: usize,
    /// Where the robot stands; random when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub site: Option<Site>,
    /// Largest error of the torso's roll and pitch as the IMU reports them (deg); the body
    /// correction a multi-view calibration with `body = "free"` should measure. 0: none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub max_body_error_deg: f64,
    /// People (their legs) standing in view, with clutter.
    #[serde(default, skip_serializing_if = "is_none")]
    pub people: usize,
    /// Largest error of the robot's heading when placement is free (deg): a robot set down
    /// by eye. 0: none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub max_heading_error_deg: f64,
    /// Head pitch span of a 4-view scene (deg): the views alternate between the stance's
    /// pitch minus and plus half of it, so that a heading error can be told from a camera
    /// yaw. 0: all views at one pitch.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub head_pitch_span_deg: f64,
    /// A hall's harsh light over whatever camera and field `effects` draws: sun stripes or
    /// shadows, at times a dark hall and motion blur ([`EffectLevel::Harsh`] always has it,
    /// over a strong camera and a worn field).
    #[serde(default, skip_serializing_if = "is_false")]
    pub harsh_light: bool,
    /// How much higher the robot truly stands than the ready stance its nominal poses
    /// assume (mm; a crouching robot is lower): a posture the scene leaves unknown, so that
    /// the calibration fits the height within [`crate::calibration::PlacementPrior::
    /// UNKNOWN_POSTURE_MM`]. 0: the posture is known.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub height_error_mm: f64,
}

fn is_none(v: &usize) -> bool {
    *v == 0
}

fn is_false(v: &bool) -> bool {
    !*v
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl Default for ScenarioParams {
    fn default() -> Self {
        Self {
            preset: "spl2020".to_string(),
            width_px: 640,
            views: 1,
            translation: Freedom::Fixed,
            placement: Freedom::Fixed,
            max_rotation_deg: 5.0,
            max_translation_mm: 20.0,
            max_placement_error_mm: 100.0,
            effects: EffectLevel::Mild,
            distortion: false,
            clutter: true,
            robots: 1,
            balls: 1,
            site: None,
            max_body_error_deg: 0.0,
            people: 0,
            max_heading_error_deg: 0.0,
            head_pitch_span_deg: 0.0,
            harsh_light: false,
            height_error_mm: 0.0,
        }
    }
}

/// One rendered view with its truth.
#[derive(Debug, Clone)]
pub struct ScenarioView {
    /// The frame the true camera sees.
    pub frame: GrayImage,
    /// The camera's true `world_from_camera`.
    pub true_pose: Isometry<World, Camera>,
    /// What the kinematics report for it (the scene file's pose).
    pub nominal_pose: Isometry<World, Camera>,
    /// The nominal pose split at the torso.
    pub torso: TorsoSplit,
    /// HeadYaw joint (deg).
    pub head_yaw_deg: f64,
    /// HeadPitch joint (deg).
    pub head_pitch_deg: f64,
    /// Visible line length per direction from the true camera, occluders included.
    pub visibility: Vec<DirectionVisibility>,
}

/// A scenario: frames, nominal poses and the hidden truth.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The seed it came from.
    pub seed: u64,
    /// The params it came from.
    pub params: ScenarioParams,
    /// Intrinsics of the frames (known to the calibration).
    pub intrinsics: Intrinsics,
    /// Field preset name.
    pub preset: String,
    /// What the calibration should fit.
    pub fit: FitOptions,
    /// The hidden camera offset.
    pub offset: Offset,
    /// The hidden placement error (dx, dy) (mm); zero when placement is fixed.
    pub placement_error_mm: [f64; 2],
    /// The hidden heading error (deg, positive turns the robot left about the vertical
    /// through its nominal ground point); zero unless asked for.
    pub heading_error_deg: f64,
    /// The hidden torso roll and pitch error (deg): true torso = nominal · Ry(pitch)·Rx(roll).
    pub body_error_deg: [f64; 2],
    /// Where the robot stands.
    pub site: Site,
    /// The robot's nominal placement (its true one is this plus the placement error).
    pub placement: Placement,
    /// What stands in the scene.
    pub props: Props,
    /// The views, in head-yaw order.
    pub views: Vec<ScenarioView>,
}

/// Everything about a scenario except its frames: cheap to compute, so the suite's checks
/// need not render.
#[derive(Debug, Clone)]
pub struct ScenarioPlan {
    /// Intrinsics of the frames.
    pub intrinsics: Intrinsics,
    /// The hidden camera offset.
    pub offset: Offset,
    /// The hidden placement error (mm).
    pub placement_error_mm: [f64; 2],
    /// The hidden heading error (deg).
    pub heading_error_deg: f64,
    /// The hidden torso roll and pitch error (deg).
    pub body_error_deg: [f64; 2],
    /// Where the robot stands.
    pub site: Site,
    /// The robot's nominal placement.
    pub placement: Placement,
    /// HeadPitch joint of the stance (deg): of every view, unless the params ask for a
    /// pitch span.
    pub head_pitch_deg: f64,
    /// HeadYaw joint per view (deg).
    pub head_yaws_deg: Vec<f64>,
    /// HeadPitch joint per view (deg).
    pub head_pitches_deg: Vec<f64>,
    /// Nominal `world_from_camera` per view.
    pub nominal_poses: Vec<Isometry<World, Camera>>,
    /// The nominal poses split at the torso.
    pub torso_splits: Vec<TorsoSplit>,
    /// True `world_from_camera` per view.
    pub true_poses: Vec<Isometry<World, Camera>>,
    /// What stands in the scene.
    pub props: Props,
    /// Render options per view (exposure differs a little between views).
    pub options: Vec<RenderOptions>,
    /// Visible line length per direction per view, from the true camera with the props.
    pub visibility: Vec<Vec<DirectionVisibility>>,
}

/// Plans the scenario of a seed: truth, stance, props and options. Fails only for an unknown
/// preset.
pub fn plan_scenario(seed: u64, params: &ScenarioParams) -> Result<ScenarioPlan, UnknownPreset> {
    let dimensions = FieldDimensions::preset(&params.preset)?;
    let model = FieldModel::new(dimensions);
    let mut rng = Rng::new(seed);
    // 1. Intrinsics and the hidden truth.
    let width = if params.width_px >= 1280 { 1280 } else { 640 };
    let intrinsics = draw_intrinsics(width, params.distortion, &mut rng);
    let offset = draw_offset(params, &mut rng);
    let placement_error_mm = match params.placement {
        Freedom::Free => {
            let e = params.max_placement_error_mm.abs();
            [rng.uniform(-e, e), rng.uniform(-e, e)]
        }
        Freedom::Fixed => [0.0; 2],
    };
    // Drawn only when asked for, so that scenes without it keep their random stream.
    let body_error_deg = if params.max_body_error_deg > 0.0 {
        let e = params.max_body_error_deg;
        [rng.uniform(-e, e), rng.uniform(-e, e)]
    } else {
        [0.0; 2]
    };
    // Likewise the heading error, only with placement free.
    let heading_error_deg =
        if params.max_heading_error_deg > 0.0 && params.placement == Freedom::Free {
            let e = params.max_heading_error_deg;
            rng.uniform(-e, e)
        } else {
            0.0
        };
    // 2. A stance whose every true view sees two line directions.
    let base = Props {
        goals: params.clutter,
        room: params.clutter,
        boards: if params.clutter {
            draw_boards(&model, params.effects, &mut rng)
        } else {
            Vec::new()
        },
        ..Props::default()
    };
    let views = if params.views >= 4 { 4 } else { 1 };
    let (site, stance, poses) = draw_views(
        &model,
        params,
        views,
        &intrinsics,
        &offset,
        (placement_error_mm, heading_error_deg),
        body_error_deg,
        &base,
        &mut rng,
    );
    // 3. Occluders that leave the lines mostly visible.
    let cameras: Vec<_> = poses
        .iter()
        .map(|p| CameraView::new(intrinsics, p.1))
        .collect();
    let own = Point2::new(
        stance.placement.x_mm + placement_error_mm[0],
        stance.placement.y_mm + placement_error_mm[1],
    );
    let counts = if params.clutter {
        (params.robots, params.balls, params.people)
    } else {
        (0, 0, 0)
    };
    let (props, visibility) = place_occluders(
        &model,
        &cameras,
        (own, site),
        base,
        counts,
        params.effects,
        &mut rng,
    );
    // 4. Effects, each view with its own slight exposure change.
    let options = draw_render_options(params.effects, params.harsh_light, width, &mut rng);
    let options = (0..views)
        .map(|_| {
            let mut o = options;
            if params.effects != EffectLevel::Clean {
                o.exposure_gain *= rng.uniform(0.95, 1.05);
            }
            o
        })
        .collect();
    Ok(ScenarioPlan {
        intrinsics,
        offset,
        placement_error_mm,
        heading_error_deg,
        body_error_deg,
        site,
        placement: stance.placement,
        head_pitch_deg: stance.head_pitch_deg,
        head_yaws_deg: poses.iter().map(|p| p.2).collect(),
        head_pitches_deg: poses.iter().map(|p| p.4).collect(),
        nominal_poses: poses.iter().map(|p| p.0).collect(),
        torso_splits: poses.iter().map(|p| p.3).collect(),
        true_poses: poses.iter().map(|p| p.1).collect(),
        props,
        options,
        visibility,
    })
}

/// Renders the scenario of a seed. Fails only for an unknown preset.
pub fn render_scenario(seed: u64, params: &ScenarioParams) -> Result<Scenario, UnknownPreset> {
    let plan = plan_scenario(seed, params)?;
    let model = FieldModel::new(FieldDimensions::preset(&params.preset)?);
    let views = (0..plan.true_poses.len())
        .map(|i| {
            let camera = CameraView::new(plan.intrinsics, plan.true_poses[i]);
            let frame_seed = seed.wrapping_mul(0x9E37_79B9).wrapping_add(i as u64);
            ScenarioView {
                frame: render_frame(&model, &camera, &plan.props, &plan.options[i], frame_seed),
                true_pose: plan.true_poses[i],
                nominal_pose: plan.nominal_poses[i],
                torso: plan.torso_splits[i],
                head_yaw_deg: plan.head_yaws_deg[i],
                head_pitch_deg: plan.head_pitches_deg[i],
                visibility: plan.visibility[i].clone(),
            }
        })
        .collect();
    Ok(Scenario {
        seed,
        params: params.clone(),
        intrinsics: plan.intrinsics,
        preset: params.preset.clone(),
        fit: FitOptions {
            translation: params.translation,
            placement: params.placement,
            heading: if params.placement == Freedom::Free && params.max_heading_error_deg > 0.0 {
                Freedom::Free
            } else {
                Freedom::Fixed
            },
            body: if params.max_body_error_deg > 0.0 {
                Freedom::Free
            } else {
                Freedom::Fixed
            },
            prior: crate::calibration::PlacementPrior {
                height_mm: (params.height_error_mm != 0.0)
                    .then_some(crate::calibration::PlacementPrior::UNKNOWN_POSTURE_MM),
                ..crate::calibration::PlacementPrior::NONE
            },
        },
        offset: plan.offset,
        placement_error_mm: plan.placement_error_mm,
        heading_error_deg: plan.heading_error_deg,
        body_error_deg: plan.body_error_deg,
        site: plan.site,
        placement: plan.placement,
        props: plan.props,
        views,
    })
}

/// NAO V6 upper-camera intrinsics with the spread between robots, and optional distortion.
fn draw_intrinsics(width: u32, distortion: bool, rng: &mut Rng) -> Intrinsics {
    let s = crate::geometry::resolution_scale(width);
    let fx = rng.uniform(600.0, 620.0);
    let mut k = Intrinsics {
        fx: fx * s,
        fy: fx * rng.uniform(0.995, 1.0) * s,
        cx: (320.0 + rng.uniform(-4.0, 4.0)) * s,
        cy: (240.0 + rng.uniform(-4.0, 4.0)) * s,
        ..Intrinsics::nao_v6_upper(width, width * 3 / 4)
    };
    if distortion {
        k.distortion = [
            rng.uniform(-0.1, 0.05),
            rng.uniform(-0.02, 0.02),
            rng.uniform(-0.001, 0.001),
            rng.uniform(-0.001, 0.001),
            0.0,
        ];
    }
    k
}

/// The hidden offset: each angle within ±max, translation only when free.
fn draw_offset(params: &ScenarioParams, rng: &mut Rng) -> Offset {
    let r = params.max_rotation_deg.abs();
    let t = match params.translation {
        Freedom::Free => params.max_translation_mm.abs(),
        Freedom::Fixed => 0.0,
    };
    Offset {
        yaw_deg: rng.uniform(-r, r),
        pitch_deg: rng.uniform(-r, r),
        roll_deg: rng.uniform(-r, r),
        translation_mm: [rng.uniform(-t, t), rng.uniform(-t, t), rng.uniform(-t, t)],
    }
}

/// (nominal, true, head yaw, torso split, head pitch) of every view.
type ViewPoses = Vec<(
    Isometry<World, Camera>,
    Isometry<World, Camera>,
    f64,
    TorsoSplit,
    f64,
)>;

/// The head pitch of view `i` of a stance: alternating half the span below and above.
fn head_pitch_of(stance: &Stance, params: &ScenarioParams, views: usize, i: usize) -> f64 {
    if views > 1 && params.head_pitch_span_deg > 0.0 {
        let half = params.head_pitch_span_deg / 2.0;
        stance.head_pitch_deg + if i.is_multiple_of(2) { -half } else { half }
    } else {
        stance.head_pitch_deg
    }
}

/// Draws stances until every view's true camera sees enough lines.
#[allow(clippy::too_many_arguments)]
fn draw_views(
    model: &FieldModel,
    params: &ScenarioParams,
    views: usize,
    intrinsics: &Intrinsics,
    offset: &Offset,
    (error_mm, heading_deg): ([f64; 2], f64),
    body_error_deg: [f64; 2],
    base: &Props,
    rng: &mut Rng,
) -> (Site, Stance, ViewPoses) {
    let d = &model.dimensions;
    let poses_of = |stance: &Stance| -> ViewPoses {
        // Turned about the robot's nominal ground point, then shifted.
        let (px, py) = (stance.placement.x_mm, stance.placement.y_mm);
        let there: Isometry<World, World> =
            Isometry::translation(px + error_mm[0], py + error_mm[1], 0.0);
        let back: Isometry<World, World> = Isometry::translation(-px, -py, 0.0);
        let turn = EulerZyx::from_degrees(heading_deg, 0.0, 0.0).rotation();
        // Without a heading error exactly the plain shift, so older scenes render as before.
        let shift = if heading_deg == 0.0 {
            Isometry::translation(error_mm[0], error_mm[1], params.height_error_mm)
        } else {
            Isometry::translation(0.0, 0.0, params.height_error_mm)
                * there
                * Isometry::rotation(turn)
                * back
        };
        head_yaws_deg(stance, views)
            .into_iter()
            .enumerate()
            .map(|(i, yaw)| {
                let pitch = head_pitch_of(stance, params, views, i);
                let body = BodyState::standing(yaw, pitch);
                let nominal = world_from_camera(&stance.placement, &body, CameraName::Top);
                let split = TorsoSplit::of(&stance.placement, &body, CameraName::Top);
                let tilt = EulerZyx::from_degrees(0.0, body_error_deg[1], body_error_deg[0]);
                let tilted = split.world_from_camera(&Isometry::rotation(tilt.rotation()));
                (nominal, shift * offset.apply(&tilted), yaw, split, pitch)
            })
            .collect()
    };
    for _ in 0..STANCE_ATTEMPTS {
        let site = params.site.unwrap_or_else(|| Site::draw(rng));
        let stance = draw_stance(site, d, views, rng);
        let truly_at = Point2::new(
            stance.placement.x_mm + error_mm[0],
            stance.placement.y_mm + error_mm[1],
        );
        if !on_field(d, &truly_at, FIELD_MARGIN_MM) {
            continue;
        }
        let poses = poses_of(&stance);
        let all_see_lines = poses.iter().all(|(_, truth, _, _, _)| {
            let view = CameraView::new(*intrinsics, *truth);
            is_calibratable(
                &visible_lines(model, &view, base),
                intrinsics.width,
                site.min_line_length(),
            )
        });
        if all_see_lines {
            return (site, stance, poses);
        }
    }
    // Fallback, reached only if hundreds of draws failed: the thesis stance, 1.4 m in front
    // of the own goal looking at it, which sees the goal line and the box lines.
    let stance = Stance {
        placement: Placement {
            x_mm: -d.length_mm / 2.0 + d.penalty_area_length_mm + 800.0 - error_mm[0],
            y_mm: -error_mm[1],
            theta_deg: 180.0,
        },
        head_pitch_deg: 20.0 - crate::kinematics::TOP_CAMERA_PITCH_DEG,
        centre_yaw_deg: 0.0,
    };
    let poses = poses_of(&stance);
    (Site::PenaltyArea, stance, poses)
}

/// The nominal pose that a true pose, offset and placement error (without a heading error)
/// imply:
/// `T_nominal = Translate(-dx, -dy, 0) · T_true · T_offset⁻¹`.
pub fn nominal_from_truth(
    true_pose: &Isometry<World, Camera>,
    offset: &Offset,
    error_mm: [f64; 2],
) -> Isometry<World, Camera> {
    let unshift: Isometry<World, World> = Isometry::translation(-error_mm[0], -error_mm[1], 0.0);
    unshift * *true_pose * offset.to_isometry().inverse()
}

impl Scenario {
    /// What the calibration is given: the frames, nominal poses, intrinsics, field and fit,
    /// and nothing of the truth. Views are named `frame-N.png`.
    pub fn calibration_input(&self) -> Result<crate::calibration::CalibrationInput, UnknownPreset> {
        Ok(crate::calibration::CalibrationInput {
            params: crate::calibration::CalibrationParams::default(),
            intrinsics: self.intrinsics,
            field: FieldModel::new(FieldDimensions::preset(&self.preset)?),
            fit: self.fit,
            gate: crate::calibration::GateOptions::default(),
            views: self
                .views
                .iter()
                .enumerate()
                .map(|(i, v)| crate::calibration::ViewInput {
                    name: format!("frame-{i}.png"),
                    frame: v.frame.clone(),
                    nominal: v.nominal_pose,
                    torso: Some(v.torso),
                })
                .collect(),
        })
    }
}
