//! The painted field: straight lines, the centre circle and penalty marks on the ground, and
//! goal posts standing on the goal lines. `is_painted` is the one definition of where paint is;
//! the renderer draws with it and the edges are derived from it.

use super::dimensions::FieldDimensions;
use super::edges::{junctions, straight_edges, Junction, ModelEdge};
use super::shapes::{GoalPost, PaintedCircle, PaintedLine};
use nalgebra::Point2;

/// Everything painted on or standing on the field.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldModel {
    /// The dimensions it was made from.
    pub dimensions: FieldDimensions,
    /// Straight lines (penalty-mark bars excluded).
    pub lines: Vec<PaintedLine>,
    /// The centre circle, if the field has one.
    pub circle: Option<PaintedCircle>,
    /// The bars of the penalty marks (two per mark), too short for line matching.
    pub marks: Vec<PaintedLine>,
    /// The four goal posts.
    pub posts: Vec<GoalPost>,
    /// The straight edges of the lines, derived once (see [`FieldModel::straight_edges`]).
    edges: Vec<ModelEdge>,
}

impl FieldModel {
    /// The model of a field.
    pub fn new(d: FieldDimensions) -> Self {
        let (hl, hw, w) = (d.length_mm / 2.0, d.width_mm / 2.0, d.line_width_mm);
        let line = |name: String, a: (f64, f64), b: (f64, f64)| PaintedLine {
            name,
            start: Point2::new(a.0, a.1),
            end: Point2::new(b.0, b.1),
            width_mm: w,
        };
        let mut lines = vec![
            line("left touch line".into(), (-hl, hw), (hl, hw)),
            line("right touch line".into(), (-hl, -hw), (hl, -hw)),
            line("own goal line".into(), (-hl, -hw), (-hl, hw)),
            line("opponent goal line".into(), (hl, -hw), (hl, hw)),
            line("halfway line".into(), (0.0, -hw), (0.0, hw)),
        ];
        let mut marks = Vec::new();
        let mut posts = Vec::new();
        for (side, name) in [(-1.0, "own"), (1.0, "opponent")] {
            for (box_name, depth, width) in [
                (
                    "penalty area",
                    d.penalty_area_length_mm,
                    d.penalty_area_width_mm,
                ),
                ("goal area", d.goal_area_length_mm, d.goal_area_width_mm),
            ] {
                if depth <= 0.0 || width <= 0.0 {
                    continue;
                }
                let front = side * (hl - depth);
                let goal = side * hl;
                let half = width / 2.0;
                lines.push(line(
                    format!("{name} {box_name} front line"),
                    (front, -half),
                    (front, half),
                ));
                lines.push(line(
                    format!("{name} {box_name} left line"),
                    (front, half),
                    (goal, half),
                ));
                lines.push(line(
                    format!("{name} {box_name} right line"),
                    (front, -half),
                    (goal, -half),
                ));
            }
            if d.penalty_mark_distance_mm > 0.0 && d.penalty_mark_size_mm > 0.0 {
                let x = side * (hl - d.penalty_mark_distance_mm);
                let s = (d.penalty_mark_size_mm - w) / 2.0;
                marks.push(line(
                    format!("{name} penalty mark"),
                    (x - s, 0.0),
                    (x + s, 0.0),
                ));
                marks.push(line(format!("{name} penalty mark"), (x, -s), (x, s)));
            }
            let post_x = side * (hl + w / 2.0 + d.goal_post_diameter_mm / 2.0);
            let post_y = d.goal_inner_width_mm / 2.0 + d.goal_post_diameter_mm / 2.0;
            for y in [post_y, -post_y] {
                posts.push(GoalPost {
                    centre: Point2::new(post_x, y),
                    diameter_mm: d.goal_post_diameter_mm,
                    height_mm: d.goal_height_mm,
                });
            }
        }
        let circle = (d.center_circle_diameter_mm > 0.0).then_some(PaintedCircle {
            centre: Point2::origin(),
            radius_mm: d.center_circle_diameter_mm / 2.0,
            width_mm: w,
        });
        let edges = straight_edges(&lines, &marks, circle.as_ref());
        Self {
            dimensions: d,
            lines,
            circle,
            marks,
            posts,
            edges,
        }
    }

    /// The two straight edges of every painted line, cut where other paint covers them.
    pub fn straight_edges(&self) -> &[ModelEdge] {
        &self.edges
    }

    /// Where line centres meet, with the kind of meeting.
    pub fn junctions(&self) -> Vec<Junction> {
        junctions(&self.lines)
    }

    /// Whether a ground point is painted white.
    pub fn is_painted(&self, p: &Point2<f64>) -> bool {
        self.lines.iter().any(|l| l.contains(p))
            || self.marks.iter().any(|l| l.contains(p))
            || self.circle.is_some_and(|c| c.contains(p))
    }

    /// Whether a ground point lies on the carpet (field plus border strip).
    pub fn on_carpet(&self, p: &Point2<f64>) -> bool {
        let d = &self.dimensions;
        p.x.abs() <= d.length_mm / 2.0 + d.border_strip_width_mm
            && p.y.abs() <= d.width_mm / 2.0 + d.border_strip_width_mm
    }
}
