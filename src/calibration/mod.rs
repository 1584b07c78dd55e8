//! Calibration: from views (frames with nominal poses) to the camera offset, its 1σ and a
//! quality report, through the pipeline stages and the gate.

mod frame_check;

pub use frame_check::{
    check_frame, check_sees_ground, ground_percent, FrameProblem, PoseProblem, GROUND_RANGE_MM,
    MIN_GROUND_PERCENT,
};

mod answer;
mod choose;
mod coarse;
mod consensus;
mod fine;
pub mod fit;
pub mod gate;
mod left_out;
mod levers;
pub use levers::LeverParams;
mod params;
pub use params::CalibrationParams;
pub mod placement;
pub mod refine;
mod shared_lines;
mod solve;
mod uncertainty;
pub mod view;

use crate::debug::DebugSink;
use crate::field::FieldModel;
use crate::geometry::{Camera, Intrinsics, Isometry, Offset, PoseRecord, World};
use crate::kinematics::TorsoSplit;
use image::GrayImage;

/// Most views one calibration takes. The daemon collects 10 by default (five head poses
/// determine the offset; more only repeat them), and each view adds its line pass (about
/// 30 ms) and its share of every fit: twenty bounds a scene's run to seconds.
pub const MAX_VIEWS: usize = 20;

/// Whether a part of the model may change in the fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Freedom {
    /// Kept as the nominal pose says.
    #[default]
    Fixed,
    /// Fitted.
    Free,
}

/// How well the robot's placement is known before the frames are seen (1σ, each part
/// optional): a stated part is fitted with a Gaussian prior of that width, so the frames
/// correct it where they can, and its own uncertainty enters the reported σ where they
/// cannot (one head pitch cannot tell a heading error from a camera yaw). The gate judges
/// the frames' part alone: whether they determine the answer given the placement as stated.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlacementPrior {
    /// The ground position, each of x and y (mm); needs `placement = "free"`.
    pub position_mm: Option<f64>,
    /// The heading (deg); needs `heading = "free"`.
    pub heading_deg: Option<f64>,
    /// The robot's height (mm): its posture, hence its camera's height, when no leg joints
    /// say it. Stating it fits the height.
    pub height_mm: Option<f64>,
    /// The torso's roll and pitch as the IMU gives them (deg, each); needs `body = "free"`.
    /// An IMU's angles carry a bias that drifts between stops, which one head yaw cannot
    /// tell from a camera tilt.
    pub tilt_deg: Option<f64>,
}

impl PlacementPrior {
    /// How far the height of a robot whose posture nothing says may be from the ready
    /// stance's (1σ, mm): from standing with straight legs (19 mm higher) to crouching (a
    /// real NAO V6 crouched about 90 mm lower, docs/measurements.md "Real frames").
    pub const UNKNOWN_POSTURE_MM: f64 = 60.0;

    /// Nothing stated: the placement is fitted freely where asked, else taken as exact.
    pub const NONE: PlacementPrior = PlacementPrior {
        position_mm: None,
        heading_deg: None,
        height_mm: None,
        tilt_deg: None,
    };
}

/// What the calibration may change (`[fit]`, docs/conventions.md#scene-file).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FitOptions {
    /// `fixed`: the offset is a rotation; `free`: also `translation_mm` (6-DoF).
    pub translation: Freedom,
    /// `free`: also a shift (dx, dy) of the robot on the ground, common to all views.
    pub placement: Freedom,
    /// `free` (with placement free; our addition to `[fit]`, docs/conventions.md#scene-file): also a heading turn
    /// of the robot about the vertical through its nominal ground position, for a robot set
    /// down by eye. A heading error turns the views as a camera yaw does when they share one
    /// head pitch, so it is told apart only by views at different head pitches.
    pub heading: Freedom,
    /// `free`: also a roll and pitch correction of the torso (the IMU's tilt), common to all
    /// views; needs views whose pose comes from the kinematics, at head yaws far enough apart
    /// to tell a torso tilt from a camera tilt.
    pub body: Freedom,
    /// How well the placement is known beforehand (the scene's or config's `[placement]`
    /// sigmas).
    pub prior: PlacementPrior,
}

/// Bounds of the quality gate; a result outside them is an error, never an answer. Also the
/// daemon's `[gate]` table, key for key.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GateOptions {
    /// Largest accepted reprojection RMS (px, at 640×480; scaled with the width): 0.9 px,
    /// twice what right fits of real NAO frames reach once their posture is fitted (0.27-
    /// 0.46 px; right fits on motion-blurred frames in a dark hall reach 0.85 px in the
    /// suite). A wrong lock can fit its few lines at a small σ: a penalty-mark view fitted
    /// from its true pose ended 1.35° off at σ 0.13° and 0.99 px, which this bound refuses and
    /// 1.5 px would not.
    pub max_rms_px: f64,
    /// Largest accepted offset angle, each of yaw, pitch, roll (deg).
    pub max_rotation_deg: f64,
    /// Largest accepted offset translation, each component (mm).
    pub max_translation_mm: f64,
    /// Largest accepted 1σ of an offset angle (deg).
    pub max_sigma_rotation_deg: f64,
    /// Largest accepted 1σ of a translation component (mm).
    pub max_sigma_translation_mm: f64,
    /// Fewest measured edge points needed along each of the two line directions (measured
    /// about 2 px apart at 640 px width): a sanity floor, 5 (10 px of line), far below what
    /// an answer needs. Whether the lines in view determine the answer is the σ bounds'
    /// to say: the reference thesis' own view from the penalty mark sees only a short piece
    /// of a box side along the field, and calibrates from it within its σ.
    pub min_points_per_direction: usize,
    /// Least share of the model's sample positions in view (at the fitted pose) where the
    /// frame shows its stripe: a fit locked onto shadows, boards or a wrong line leaves most
    /// of the projected model on bare carpet (0-1).
    pub min_model_support: f64,
}

impl Default for GateOptions {
    fn default() -> Self {
        Self {
            max_rms_px: 0.9,
            max_rotation_deg: 10.0,
            max_translation_mm: 50.0,
            max_sigma_rotation_deg: 0.2,
            max_sigma_translation_mm: 15.0,
            min_points_per_direction: 5,
            min_model_support: 0.5,
        }
    }
}

/// One frame with the pose kinematics gives for it.
#[derive(Debug, Clone)]
pub struct ViewInput {
    /// How reports name the view (the image file name).
    pub name: String,
    /// The frame's brightness (luma), at the intrinsics' resolution.
    pub frame: GrayImage,
    /// Nominal `world_from_camera`.
    pub nominal: Isometry<World, Camera>,
    /// The same pose split at the torso, when it comes from the kinematics (needed to fit a
    /// body correction).
    pub torso: Option<TorsoSplit>,
}

/// Everything one calibration needs.
#[derive(Debug, Clone)]
pub struct CalibrationInput {
    /// Camera intrinsics, common to all views.
    pub intrinsics: Intrinsics,
    /// The field the robot stands on.
    pub field: FieldModel,
    /// What is fitted.
    pub fit: FitOptions,
    /// Gate bounds.
    pub gate: GateOptions,
    /// One or more views of the same camera.
    pub views: Vec<ViewInput>,
    /// The steps' tuning; the defaults unless a test or bench studies one.
    pub params: CalibrationParams,
}

impl CalibrationInput {
    /// The gate's RMS bound at this camera's width (px; the bound is set at 640 px).
    pub fn rms_bound_px(&self) -> f64 {
        self.gate.max_rms_px * self.intrinsics.resolution_scale()
    }

    /// View `i`'s nominal pose for the fit, turning about the views' common `pivot`.
    pub(crate) fn nominal(&self, i: usize, pivot: [f64; 2]) -> fit::Nominal {
        fit::Nominal {
            camera: self.views[i].nominal,
            torso: self.views[i].torso,
            pivot,
        }
    }
}

/// 1σ of each offset value, in the offset's units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffsetSigma {
    /// σ of yaw (deg).
    pub yaw_deg: f64,
    /// σ of pitch (deg).
    pub pitch_deg: f64,
    /// σ of roll (deg).
    pub roll_deg: f64,
    /// σ of each translation component (mm); zero when translation is fixed.
    pub translation_mm: [f64; 3],
}

impl OffsetSigma {
    /// The rotation's 1σ as one angle (deg): the three angles' σ in quadrature.
    pub fn rotation_deg(&self) -> f64 {
        (self.yaw_deg.powi(2) + self.pitch_deg.powi(2) + self.roll_deg.powi(2)).sqrt()
    }
}

/// The fitted roll and pitch correction of the torso: the true torso is the nominal one
/// (IMU tilt applied) turned by `Ry(pitch) · Rx(roll)` in the torso frame, as B-Human's
/// `bodyRotationCorrection` (x = roll, y = pitch) is applied.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BodyCorrection {
    /// Roll about the torso's x axis (deg).
    pub roll_deg: f64,
    /// Pitch about the torso's y axis (deg), positive leans forward.
    pub pitch_deg: f64,
    /// 1σ of the roll (deg).
    pub sigma_roll_deg: f64,
    /// 1σ of the pitch (deg).
    pub sigma_pitch_deg: f64,
}

/// Overall quality of an accepted result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quality {
    /// RMS of the final edge residuals over all used views (px).
    pub reprojection_rms_px: f64,
    /// Measured edge points used in the final fit.
    pub points: usize,
    /// Views that contributed.
    pub views_used: usize,
}

/// What became of one view.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewReport {
    /// The view's name.
    pub name: String,
    /// The nominal pose it used.
    pub nominal_pose: PoseRecord,
    /// Whether it contributed to the fit.
    pub used: bool,
    /// Lines matched to the model.
    pub lines: usize,
    /// Edge points in the final fit.
    pub points: usize,
    /// RMS of its final residuals (px), if it got that far.
    pub reprojection_rms_px: Option<f64>,
    /// Why it was left out.
    pub failure: Option<ViewFailure>,
}

/// Why a view was left out of the fit: the kind, for tests, the JSON's `failure_reason` and
/// the journal; the message, one line for a person.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewFailure {
    /// What kept the view out.
    pub kind: ViewFailureKind,
    /// The one-line message.
    pub message: String,
}

impl ViewFailure {
    /// A failure of `kind` with its message.
    pub fn new(kind: ViewFailureKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
        }
    }
}

impl std::fmt::Display for ViewFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

/// The kinds of view failure, named in the JSON as [`ViewFailureKind::name`] gives them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewFailureKind {
    /// The view does not fit the input: its frame's size, or a body fit without its joints.
    Input,
    /// The coarse stages found no pose: too few lines matched, or a stage failed.
    NoCoarsePose,
    /// Its coarse pose implies an offset far from the other views'.
    Disagrees,
    /// The fine fit kept none of its points.
    NoPointsFitted,
}

impl ViewFailureKind {
    /// The kind's name in the JSON and the journal.
    pub fn name(self) -> &'static str {
        match self {
            Self::Input => "input",
            Self::NoCoarsePose => "no_coarse_pose",
            Self::Disagrees => "disagrees",
            Self::NoPointsFitted => "no_points_fitted",
        }
    }
}

impl ViewReport {
    /// A view before the calibration tried it.
    fn untried(v: &ViewInput) -> Self {
        Self {
            name: v.name.clone(),
            nominal_pose: PoseRecord::of(&v.nominal),
            used: false,
            lines: 0,
            points: 0,
            reprojection_rms_px: None,
            failure: None,
        }
    }
}

/// An accepted calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The measured offset (docs/conventions.md#offsets).
    pub offset: Offset,
    /// Its 1σ.
    pub sigma: OffsetSigma,
    /// Ground-plane correction of the robot's position (mm), with `placement = "free"`.
    pub placement_mm: Option<[f64; 2]>,
    /// 1σ of the placement correction (mm).
    pub placement_sigma_mm: Option<[f64; 2]>,
    /// Heading correction of the robot (deg, positive turns it left about the vertical
    /// through its nominal ground position), with `heading = "free"`.
    pub placement_heading_deg: Option<f64>,
    /// 1σ of the heading correction (deg).
    pub placement_heading_sigma_deg: Option<f64>,
    /// The robot's height correction and its 1σ (mm, positive up), with a stated height
    /// uncertainty ([`PlacementPrior::height_mm`]).
    pub placement_height_mm: Option<[f64; 2]>,
    /// The offset's 1σ from the frames alone, the placement taken as stated: what the gate
    /// judged. Equals `sigma` when no placement uncertainty is stated.
    pub sigma_frames: OffsetSigma,
    /// Torso roll and pitch correction, with `body = "free"`.
    pub body: Option<BodyCorrection>,
    /// Overall quality.
    pub quality: Quality,
    /// One report per input view, in input order.
    pub views: Vec<ViewReport>,
}

/// Why a calibration gives no answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// The input has no view.
    #[error("no view to calibrate from: the scene needs at least one [[view]]")]
    NoViews,
    /// Every view failed; each reason is given.
    #[error("no view could be used: {}", .reasons.join("; "))]
    NoUsableView {
        /// One reason per view, prefixed with its name.
        reasons: Vec<String>,
    },
    /// The fit finished but failed the quality gate.
    #[error("result rejected by the quality gate: {reason}")]
    Gate {
        /// What was out of bounds: its kind, and the message with the numbers.
        reason: gate::Refusal,
        /// The per-view reports, for the JSON.
        views: Vec<ViewReport>,
    },
}

/// Measures the camera offset from the views.
pub fn calibrate(
    input: &CalibrationInput,
    debug: &mut dyn DebugSink,
) -> Result<Calibration, CalibrationError> {
    solve::run(input, debug)
}
