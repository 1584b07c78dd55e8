//! The painted field: straight lines, the centre circle and penalty marks on the ground, and
//! goal posts standing on the goal lines. `is_painted` is the one definition of where paint is;
//! the renderer draws with it and the edges are derived from it.

use super::dimensions::FieldDimensions;
use nalgebra::{Point2, Vector2};

/// A straight painted line, given by its centre line.
#[derive(Debug, Clone, PartialEq)]
pub struct PaintedLine {
    /// What the rules call it, e.g. "own goal line".
    pub name: String,
    /// One end of the centre line (mm, world).
    pub start: Point2<f64>,
    /// The other end.
    pub end: Point2<f64>,
    /// Painted width (mm).
    pub width_mm: f64,
}

impl PaintedLine {
    /// Unit direction from start to end.
    pub fn direction(&self) -> Vector2<f64> {
        (self.end - self.start).normalize()
    }
    /// Unit normal, to the left of the direction.
    pub fn normal(&self) -> Vector2<f64> {
        let d = self.direction();
        Vector2::new(-d.y, d.x)
    }
    /// Length of the centre line (mm).
    pub fn length(&self) -> f64 {
        (self.end - self.start).norm()
    }
    /// Whether the point lies on the paint; the paint reaches half a width past each end so
    /// that corners are filled.
    pub fn contains(&self, p: &Point2<f64>) -> bool {
        let d = self.direction();
        let rel = p - self.start;
        let along = rel.dot(&d);
        let across = rel.dot(&self.normal());
        let h = self.width_mm / 2.0;
        along >= -h && along <= self.length() + h && across.abs() <= h
    }
}

/// A painted ring such as the centre circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaintedCircle {
    /// Centre (mm, world).
    pub centre: Point2<f64>,
    /// Radius of the ring's centre line (mm).
    pub radius_mm: f64,
    /// Painted width (mm).
    pub width_mm: f64,
}

impl PaintedCircle {
    /// Whether the point lies on the ring.
    pub fn contains(&self, p: &Point2<f64>) -> bool {
        ((p - self.centre).norm() - self.radius_mm).abs() <= self.width_mm / 2.0
    }
}

/// A goal post: a white vertical cylinder standing on the ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalPost {
    /// Centre of the post's foot (mm, world).
    pub centre: Point2<f64>,
    /// Diameter (mm).
    pub diameter_mm: f64,
    /// Height (mm).
    pub height_mm: f64,
}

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
    edges: Vec<super::edges::ModelEdge>,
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
        let mut model = Self {
            dimensions: d,
            lines,
            circle,
            marks,
            posts,
            edges: Vec::new(),
        };
        model.edges = model.derive_straight_edges();
        model
    }

    /// The two straight edges of every painted line, cut where other paint covers them.
    pub fn straight_edges(&self) -> &[super::edges::ModelEdge] {
        &self.edges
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
