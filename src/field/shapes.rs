//! The shapes a field is made of: painted straight lines and rings, each knowing where its
//! paint is, and goal posts.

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
