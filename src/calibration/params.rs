//! The tuning of the calibration's steps in one place: every number that trades one way of
//! failing against another, with what it trades. Carried by [`super::CalibrationInput`], so a
//! test or a bench can change one and see what it does; the defaults are what the accuracy
//! suite, the real posed stops and the daemon run with.
//!
//! Pixel bounds elsewhere are stated for a 640 px wide frame and scaled with
//! [`crate::geometry::resolution_scale`].

use super::levers::LeverParams;
use super::placement::HeadingSearch;
use super::refine::FineParams;
use super::view::CoarseParams;

/// The steps' tuning (coarse hypotheses, fine restarts, the choice, the left-out views), and
/// the stages' settings the steps hand down.
#[derive(Debug, Clone, Copy)]
pub struct CalibrationParams {
    /// The coarse stages of one view (alignment, line passes, their own tuning).
    pub coarse: CoarseParams,
    /// The fine stage: its rounds' windows, the stripe measurement and the robust fit.
    pub fine: FineParams,
    /// The grid a robot's heading error is searched on (placement guesses, the views'
    /// consensus).
    pub heading_search: HeadingSearch,
    /// What makes a lever of a 6-DoF fit, followed from where the fit would be without it.
    pub levers: LeverParams,
    /// Headings (deg) of the extra starts tried when no view matched confidently from the
    /// nominal pose: the coarse stages search about ±5.5° around a start.
    pub turned_starts_deg: [f64; 2],
    /// Placement guesses that differ by less than this heading (deg) and this shift (mm)
    /// are one guess: more would repeat the same coarse stages.
    pub same_guess_heading_deg: f64,
    /// Placement guesses closer than this (mm) with headings as close are one guess.
    pub same_guess_shift_mm: f64,
    /// Most placement hypotheses tried, one per distinct confident view: each costs every
    /// other view's coarse stages again.
    pub max_placement_guesses: usize,
    /// Height steps from which the coarse stages start again with an uncertain posture, in
    /// units of the stated σ: a coarse stage started 30-40 mm off the height still finds the
    /// lines, so a crouching robot (90 mm below its standing height) is found from a step.
    pub height_steps_sigma: [f64; 4],
    /// The widest height step (mm); more steps where the σ asks for wider ones.
    pub max_height_step_mm: f64,
    /// How far a view's coarse offset may turn from the views' medoid (deg) before it is left
    /// out: tighter leaves out views a harsh hall only shifted; wider keeps wrong matches.
    pub max_view_disagreement_deg: f64,
    /// Below this share of the model supported (0-1), the fine stage runs once more from
    /// where it ended: a fit supported nearly everywhere has no line left to relock.
    pub refit_below_support: f64,
    /// Shifts of the placement (mm, x and y) from which the fine stage of a lone view with
    /// its placement fitted starts again.
    pub placement_restarts_mm: [[f64; 2]; 8],
    /// A fit from a shifted placement about as well supported as the first replaces it when
    /// its RMS is at most this share of the first's.
    pub restart_rms_ratio: f64,
    /// A fit from another start (a lever's, or the rotation's first) replaces the first when
    /// its RMS is lower by at least this share: the same lines measured anew, fitted clearly
    /// better. Within this share either way it is a rival.
    pub lever_rms_gain: f64,
    /// ...and keeps all but at most this share of the first's points: one that lost a line
    /// out of its windows fits the rest better, which says nothing.
    pub lever_points_lost: f64,
    /// How far the fine fit may turn the camera from its start (deg): its windows span well
    /// under a degree, so a larger move means it followed something else.
    pub max_fine_move_deg: f64,
    /// Fits whose offsets differ by more than this (deg) are different answers.
    pub different_answer_deg: f64,
    /// A fit whose support exceeds another's by less than this share (0-1) does not beat it.
    pub support_margin: f64,
    /// A rival fits the frames alike when its cost (Σ r² in units of the best fit's noise per
    /// effective sample) exceeds the best's by less than this: 3σ of a χ² step. Larger
    /// refuses more views as ambiguous.
    pub rival_chi2: f64,
    /// How many of their σ a left-out view's own answer may lie from the answer beyond
    /// `different_answer_deg` before it contradicts it.
    pub sigmas_apart: f64,
}

impl Default for CalibrationParams {
    fn default() -> Self {
        Self {
            coarse: CoarseParams::default(),
            fine: FineParams::default(),
            heading_search: HeadingSearch::default(),
            levers: LeverParams::default(),
            turned_starts_deg: [10.0, -10.0],
            same_guess_heading_deg: 1.5,
            same_guess_shift_mm: 60.0,
            max_placement_guesses: 3,
            height_steps_sigma: [-1.5, -0.75, 0.75, 1.5],
            max_height_step_mm: 60.0,
            max_view_disagreement_deg: 1.5,
            refit_below_support: 0.95,
            placement_restarts_mm: [
                [60.0, 0.0],
                [-60.0, 0.0],
                [0.0, 60.0],
                [0.0, -60.0],
                [120.0, 0.0],
                [-120.0, 0.0],
                [0.0, 120.0],
                [0.0, -120.0],
            ],
            restart_rms_ratio: 0.7,
            lever_rms_gain: 0.05,
            lever_points_lost: 0.03,
            max_fine_move_deg: 6.0,
            different_answer_deg: 0.5,
            support_margin: 0.1,
            rival_chi2: 9.0,
            sigmas_apart: 3.0,
        }
    }
}
