//! Where the calibrating robot stands and where it looks: sites around the penalty and goal
//! areas (the thesis case: in front of the 2019 penalty area, looking at it), the centre
//! circle, the halfway line and the touch lines. A site gives a ground region and an aim
//! point; the robot's heading and head yaw turn the camera toward the aim.

use super::rng::Rng;
use crate::field::FieldDimensions;
use crate::kinematics::{Placement, TOP_CAMERA_PITCH_DEG};
use nalgebra::Point2;
use serde::{Deserialize, Serialize};

/// A family of robot placements.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Site {
    /// In or just in front of the penalty area, looking at it and the goal (the thesis case).
    PenaltyArea,
    /// Near the goal area, looking at its corners, the goal or the penalty area's side.
    GoalArea,
    /// Before the centre circle, looking at it and the halfway line.
    CentreCircle,
    /// Beside the halfway line, looking along it or at a T junction.
    Halfway,
    /// Near a touch line, looking along it or at the penalty area's side line.
    TouchLine,
    /// On or beside the penalty mark, looking at the goal (the reference thesis' own view):
    /// the goal line and the box fronts across the view, only short side lines along it.
    /// Drawn only when asked for, so that random sites keep their seeds.
    PenaltyMark,
}

impl Site {
    /// The site of a [`Site::name`], if it is one.
    pub fn named(name: &str) -> Option<Site> {
        [
            Site::PenaltyArea,
            Site::GoalArea,
            Site::CentreCircle,
            Site::Halfway,
            Site::TouchLine,
            Site::PenaltyMark,
        ]
        .into_iter()
        .find(|site| site.name() == name)
    }

    /// The site's name as the scene's truth and `render --site` write it.
    pub fn name(self) -> &'static str {
        match self {
            Site::PenaltyArea => "penalty-area",
            Site::GoalArea => "goal-area",
            Site::CentreCircle => "centre-circle",
            Site::Halfway => "halfway",
            Site::TouchLine => "touch-line",
            Site::PenaltyMark => "penalty-mark",
        }
    }

    /// How much visible line of each of two directions a view from here must have (mm on
    /// the ground, px at 640 wide): [`super::visibility::MIN_LENGTH_MM`] and
    /// [`super::visibility::MIN_LENGTH_PX`], but on the penalty mark the only lines along the
    /// field are the goal area's or the 2019 box's 600 mm sides, often cut by the frame's
    /// edge: there a short piece of one must do, as in the reference thesis' own view.
    pub fn min_line_length(self) -> (f64, f64) {
        match self {
            Site::PenaltyMark => (250.0, 30.0),
            _ => (
                super::visibility::MIN_LENGTH_MM,
                super::visibility::MIN_LENGTH_PX,
            ),
        }
    }

    /// A random site for a field: boxes twice as often as the rest.
    pub fn draw(rng: &mut Rng) -> Site {
        const WEIGHTED: [Site; 7] = [
            Site::PenaltyArea,
            Site::PenaltyArea,
            Site::GoalArea,
            Site::GoalArea,
            Site::CentreCircle,
            Site::Halfway,
            Site::TouchLine,
        ];
        WEIGHTED[rng.below(WEIGHTED.len())]
    }
}

/// A robot placement with the point the camera should look at, and the head pitch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stance {
    /// Where the robot stands (nominal, as its localisation says).
    pub placement: Placement,
    /// The HeadPitch joint (deg) that makes the camera look 15-25° down.
    pub head_pitch_deg: f64,
    /// Camera yaw of the middle view relative to the robot heading (deg).
    pub centre_yaw_deg: f64,
}

/// Camera pitch below the horizon the stance aims for (deg).
const CAMERA_PITCH_DEG: (f64, f64) = (15.0, 25.0);

/// Draws a stance at `site` on a field, on the own half or mirrored onto the other.
pub fn draw_stance(site: Site, d: &FieldDimensions, views: usize, rng: &mut Rng) -> Stance {
    let (hl, hw) = (d.length_mm / 2.0, d.width_mm / 2.0);
    let (pa_len, pa_half) = (d.penalty_area_length_mm, d.penalty_area_width_mm / 2.0);
    let (ga_len, ga_half) = (d.goal_area_length_mm, d.goal_area_width_mm / 2.0);
    let side = if rng.unit() < 0.5 { -1.0 } else { 1.0 };
    // 1. Position and aim on the own half (x < 0), y mirrored at random.
    let (x, y, aim) = match site {
        Site::PenaltyArea => {
            let x = rng
                .uniform(-hl + pa_len - 600.0, -hl + pa_len + 1300.0)
                .max(-hl + 400.0);
            let y = rng.uniform(-0.45, 0.45) * pa_half.max(800.0);
            let aims = [
                (-hl + pa_len, side * pa_half),
                (-hl + pa_len, rng.uniform(-0.5, 0.5) * pa_half),
                (-hl, side * pa_half * rng.uniform(0.3, 1.0)),
            ];
            (x, y, aims[rng.below(aims.len())])
        }
        Site::GoalArea => {
            let depth = if ga_len > 0.0 { ga_len } else { pa_len };
            let half = if ga_len > 0.0 { ga_half } else { pa_half };
            let x = rng.uniform(-hl + depth + 200.0, -hl + depth + 1400.0);
            let y = side * rng.uniform(0.0, half + 600.0);
            let aims = [
                (-hl + depth, side * half),
                (-hl + depth, -side * half),
                (-hl + pa_len, side * pa_half),
            ];
            (x, y, aims[rng.below(aims.len())])
        }
        Site::CentreCircle => {
            let x = rng.uniform(-2200.0, -900.0);
            let y = rng.uniform(-1000.0, 1000.0);
            (x, y, (0.0, rng.uniform(-700.0, 700.0)))
        }
        Site::Halfway => {
            let x = rng.uniform(-1600.0, -500.0);
            let y = side * rng.uniform(1000.0, hw - 500.0);
            let aims = [(0.0, side * hw), (0.0, y * 0.4)];
            (x, y, aims[rng.below(aims.len())])
        }
        Site::PenaltyMark => {
            // Aimed at the goal line anywhere across the inner box (the goal area, or the
            // 2019 penalty area), so that a view may hold one of its short sides.
            let half = if ga_len > 0.0 { ga_half } else { pa_half };
            let x = -hl + d.penalty_mark_distance_mm + rng.uniform(-300.0, 300.0);
            let y = rng.uniform(-400.0, 400.0);
            (x, y, (-hl, rng.uniform(-1.0, 1.0) * half))
        }
        Site::TouchLine => {
            let x = rng.uniform(-hl + 1200.0, -600.0);
            let y = side * rng.uniform(hw - 1200.0, hw - 400.0);
            let aims = [
                (x + rng.uniform(-2500.0, -1200.0), side * hw),
                (-hl + pa_len, side * pa_half),
            ];
            (x, y, aims[rng.below(aims.len())])
        }
    };
    // 2. Heading: the camera's middle yaw points at the aim, give or take a few degrees.
    let bearing = (aim.1 - y).atan2(aim.0 - x).to_degrees();
    let centre_yaw_deg = if views > 1 {
        rng.uniform(-12.0, 12.0)
    } else {
        rng.uniform(-30.0, 30.0)
    };
    let heading = bearing - centre_yaw_deg + rng.uniform(-8.0, 8.0);
    let pitch = rng.uniform(CAMERA_PITCH_DEG.0, CAMERA_PITCH_DEG.1);
    // 3. Half the stances on the opponent half: turn the whole picture by 180°.
    let (x, y, heading) = if rng.unit() < 0.5 {
        (x, y, heading)
    } else {
        (-x, -y, heading + 180.0)
    };
    Stance {
        placement: Placement {
            x_mm: x,
            y_mm: y,
            theta_deg: (heading + 180.0).rem_euclid(360.0) - 180.0,
        },
        head_pitch_deg: pitch - TOP_CAMERA_PITCH_DEG,
        centre_yaw_deg,
    }
}

/// Head yaws of the views of a stance: one view at the centre yaw, or four spread over
/// about ±35° around it.
pub fn head_yaws_deg(stance: &Stance, views: usize) -> Vec<f64> {
    if views <= 1 {
        vec![stance.centre_yaw_deg]
    } else {
        let spread = [-35.0, -12.0, 12.0, 35.0];
        (0..views)
            .map(|i| stance.centre_yaw_deg + spread[i % spread.len()])
            .collect()
    }
}

/// Whether a ground point is on the field, `margin_mm` inside the outer lines.
pub fn on_field(d: &FieldDimensions, p: &Point2<f64>, margin_mm: f64) -> bool {
    p.x.abs() <= d.length_mm / 2.0 - margin_mm && p.y.abs() <= d.width_mm / 2.0 - margin_mm
}
