//! What the line stages hand to the matching stage, and the small line geometry they share.

use nalgebra::{Point2, Vector2};

/// An infinite line in the bird's-eye view in OpenCV's Hough form: x·cosθ + y·sinθ = ρ (px),
/// pixel centres at integer coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolarLine {
    /// Signed distance from the image origin (px).
    pub rho: f64,
    /// Angle of the normal (rad, [0, π)).
    pub theta: f64,
}

impl PolarLine {
    /// The line through two distinct points, normalised to θ ∈ [0, π).
    pub fn through(a: &Point2<f64>, b: &Point2<f64>) -> Self {
        let d = b - a;
        Self::from_normal(Vector2::new(-d.y, d.x), a)
    }

    /// The line with normal `n` (any length, not zero) through `p`, normalised to θ ∈ [0, π).
    pub fn from_normal(n: Vector2<f64>, p: &Point2<f64>) -> Self {
        let n = n.normalize();
        let (n, rho) = (n, n.dot(&p.coords));
        let mut theta = n.y.atan2(n.x);
        let mut rho = rho;
        if theta < 0.0 {
            theta += std::f64::consts::PI;
            rho = -rho;
        }
        if theta >= std::f64::consts::PI {
            theta -= std::f64::consts::PI;
            rho = -rho;
        }
        Self { rho, theta }
    }

    /// Unit normal (cosθ, sinθ).
    pub fn normal(&self) -> Vector2<f64> {
        Vector2::new(self.theta.cos(), self.theta.sin())
    }

    /// Unit direction along the line (the normal turned by +90°).
    pub fn direction(&self) -> Vector2<f64> {
        Vector2::new(-self.theta.sin(), self.theta.cos())
    }

    /// Signed distance of a point from the line, positive toward the normal (px).
    pub fn signed_distance(&self, p: &Point2<f64>) -> f64 {
        self.normal().dot(&p.coords) - self.rho
    }

    /// The foot of the perpendicular from the origin.
    pub fn foot(&self) -> Point2<f64> {
        Point2::from(self.normal() * self.rho)
    }

    /// Angle between the two lines' directions (rad, [0, π/2]).
    pub fn angle_to(&self, other: &PolarLine) -> f64 {
        let d = (self.theta - other.theta).rem_euclid(std::f64::consts::PI);
        d.min(std::f64::consts::PI - d)
    }

    /// The stretch of the line inside a `width`×`height` image (px), if any.
    pub fn clip_to(&self, width: u32, height: u32) -> Option<[Point2<f64>; 2]> {
        let (w, h) = (width as f64 - 1.0, height as f64 - 1.0);
        let (p, d) = (self.foot(), self.direction());
        let (mut t0, mut t1) = (f64::MIN, f64::MAX);
        for (pc, dc, hi) in [(p.x, d.x, w), (p.y, d.y, h)] {
            if dc.abs() < 1e-12 {
                if pc < 0.0 || pc > hi {
                    return None;
                }
                continue;
            }
            let (a, b) = ((0.0 - pc) / dc, (hi - pc) / dc);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
        (t0 < t1).then(|| [p + d * t0, p + d * t1])
    }
}

/// A line that survived the filters: one field-line edge, truncated to where edges support it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectedLine {
    /// The infinite line (bird's-eye px).
    pub polar: PolarLine,
    /// Where edge pixels support it (bird's-eye px), after truncation by the dilated edge mask.
    pub segment: [Point2<f64>; 2],
    /// Mean distance of the segment to the nearest edge pixel (px).
    pub edge_distance_px: f64,
    /// Whether the paint lies on the side the normal (cosθ, sinθ) points to, so the matching
    /// stage can tell a line's two edges apart. Set for kept lines only (false otherwise).
    pub paint_toward_normal: bool,
}

impl DetectedLine {
    /// Length of the supported segment (px).
    pub fn length_px(&self) -> f64 {
        (self.segment[1] - self.segment[0]).norm()
    }
}

/// Distance from a point to a finite segment (px).
pub fn distance_to_segment(p: &Point2<f64>, segment: &[Point2<f64>; 2]) -> f64 {
    let (a, b) = (segment[0], segment[1]);
    let ab = b - a;
    let len2 = ab.norm_squared();
    if len2 < 1e-12 {
        return (p - a).norm();
    }
    let t = ((p - a).dot(&ab) / len2).clamp(0.0, 1.0);
    (p - (a + ab * t)).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Catches a sign slip when the normal points into θ < 0: ρ must flip with θ.
    #[test]
    fn a_line_through_two_points_contains_both_in_normal_form() {
        for (a, b) in [
            ((3.0, 4.0), (10.0, -2.0)),
            ((0.0, 5.0), (-7.0, 5.0)),
            ((2.0, 0.0), (2.0, 9.0)),
        ] {
            let (a, b) = (Point2::new(a.0, a.1), Point2::new(b.0, b.1));
            let l = PolarLine::through(&a, &b);
            assert!((0.0..std::f64::consts::PI).contains(&l.theta), "{l:?}");
            assert!(l.signed_distance(&a).abs() < 1e-9 && l.signed_distance(&b).abs() < 1e-9);
        }
    }

    /// Catches clipping that returns a stretch outside the picture.
    #[test]
    fn clipping_keeps_the_stretch_inside_the_image() {
        let l = PolarLine::through(&Point2::new(-5.0, -5.0), &Point2::new(50.0, 50.0));
        let [a, b] = l.clip_to(20, 10).unwrap();
        for p in [a, b] {
            assert!(p.x >= -1e-9 && p.x <= 19.0 + 1e-9 && p.y >= -1e-9 && p.y <= 9.0 + 1e-9);
        }
        assert!(((b - a).norm() - 9.0 * 2f64.sqrt()).abs() < 1e-9);
        assert!(PolarLine {
            rho: 100.0,
            theta: 0.0
        }
        .clip_to(20, 10)
        .is_none());
    }
}
