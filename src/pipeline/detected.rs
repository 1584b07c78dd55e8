//! What the line stages hand to the matching stage.

use nalgebra::Point2;

/// An infinite line in the bird's-eye view in OpenCV's Hough form: x·cosθ + y·sinθ = ρ (px).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolarLine {
    /// Signed distance from the image origin (px).
    pub rho: f64,
    /// Angle of the normal (rad, [0, π)).
    pub theta: f64,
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
}
