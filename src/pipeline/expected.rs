//! The field-line edges the nominal pose expects in a bird's-eye view: each model edge's
//! visible stretches mapped to bird's-eye pixels and clipped to the valid region. Step 6 of
//! the line filters counts them per direction; the matching stage pairs them with detections.
//!
//! Resolution: far away a 50 mm line spans less than a frame pixel, its two edges blur into
//! one ridge and Canny cannot place either. [`ExpectedEdge::resolved_length_px`] counts only
//! the stretch where the paint spans at least [`RESOLVED_FRAME_PX`] frame pixels across.

use super::detected::PolarLine;
use super::warp::BirdsEye;
use crate::field::{FieldModel, Side};
use crate::geometry::{CameraView, Point};
use nalgebra::Point2;

/// Frame pixels the painted width must span for an edge to count as resolved.
pub const RESOLVED_FRAME_PX: f64 = 2.0;

/// One model edge as the bird's-eye view should show it.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpectedEdge {
    /// Index into [`FieldModel::straight_edges`].
    pub edge: usize,
    /// Index into [`FieldModel::lines`].
    pub line: usize,
    /// Which side of its painted line.
    pub side: Side,
    /// The infinite edge line (bird's-eye px).
    pub polar: PolarLine,
    /// Visible stretches inside the valid region (bird's-eye px), in order along the edge.
    pub pieces: Vec<[Point2<f64>; 2]>,
    /// Total length of `pieces` (px).
    pub visible_length_px: f64,
    /// The part of that length where the paint is resolved in the frame (px).
    pub resolved_length_px: f64,
    /// Whether the paint lies on the side `polar`'s normal points to.
    pub paint_toward_normal: bool,
}

/// The model's straight edges that the view sees, with at least one pixel inside the valid
/// region; in the order of [`FieldModel::straight_edges`].
pub fn expected_edges(model: &FieldModel, birds_eye: &BirdsEye) -> Vec<ExpectedEdge> {
    edges_seen_by(model, birds_eye, &birds_eye.view, |g| {
        Some(birds_eye.px_of(g))
    })
}

/// The edges as a camera `view` sees them, placed into the bird's-eye view by `to_px` (ground
/// point to bird's-eye px). With the view's own pose this is [`expected_edges`]; tests pass a
/// true pose that differs from the nominal one the view was warped with.
pub(crate) fn edges_seen_by(
    model: &FieldModel,
    birds_eye: &BirdsEye,
    view: &CameraView,
    to_px: impl Fn(&Point2<f64>) -> Option<Point2<f64>>,
) -> Vec<ExpectedEdge> {
    let step_mm = birds_eye.mm_per_px;
    let mut out = Vec::new();
    for (index, edge) in model.straight_edges().iter().enumerate() {
        let width_mm = model.lines[edge.line].width_mm;
        // The line through two points of the first visible stretch, 1 m apart at most.
        let (s0, s1) = edge.visible.first().copied().unwrap_or((0.0, 1000.0));
        let s1 = s1.min(s0 + 1000.0);
        let (Some(a), Some(b)) = (to_px(&edge.at(s0)), to_px(&edge.at(s1))) else {
            continue;
        };
        let polar = PolarLine::through(&a, &b);
        let Some(inward) = to_px(&(edge.at(s0) - edge.outward * width_mm / 2.0)) else {
            continue;
        };
        let paint_toward_normal = polar.signed_distance(&inward) > 0.0;
        let (mut pieces, mut resolved) = (Vec::new(), 0.0);
        for &(s0, s1) in &edge.visible {
            // 1. Sample the stretch once per pixel; runs inside the valid region are pieces.
            let n = ((s1 - s0) / step_mm).ceil().max(1.0) as usize;
            let mut run: Option<(Point2<f64>, Point2<f64>)> = None;
            for i in 0..=n {
                let g = edge.at(s0 + (s1 - s0) * i as f64 / n as f64);
                let p = to_px(&g);
                if let Some(p) = p.filter(|p| inside_valid(birds_eye, p)) {
                    run = Some(run.map_or((p, p), |(start, _)| (start, p)));
                    // 2. Resolved where the painted width spans enough frame pixels.
                    if frame_width_px(view, &g, &(g - edge.outward * width_mm)) >= RESOLVED_FRAME_PX
                    {
                        resolved += (s1 - s0) / n as f64 / step_mm;
                    }
                } else if let Some((start, end)) = run.take() {
                    pieces.push([start, end]);
                }
            }
            if let Some((start, end)) = run {
                pieces.push([start, end]);
            }
        }
        pieces.retain(|[a, b]| (b - a).norm() > 0.0);
        if pieces.is_empty() {
            continue;
        }
        let visible_length_px = pieces.iter().map(|[a, b]| (b - a).norm()).sum();
        out.push(ExpectedEdge {
            edge: index,
            line: edge.line,
            side: edge.side,
            polar,
            pieces,
            visible_length_px,
            resolved_length_px: resolved.min(visible_length_px),
            paint_toward_normal,
        });
    }
    out
}

/// Whether a bird's-eye pixel is inside the image and sees the frame.
fn inside_valid(birds_eye: &BirdsEye, p: &Point2<f64>) -> bool {
    let (w, h) = birds_eye.size();
    let (x, y) = (p.x.round(), p.y.round());
    x >= 0.0
        && y >= 0.0
        && x < w as f64
        && y < h as f64
        && birds_eye.valid.get_pixel(x as u32, y as u32).0[0] > 0
}

/// Frame-pixel distance between the images of two ground points (0 if either is unseen).
fn frame_width_px(view: &CameraView, a: &Point2<f64>, b: &Point2<f64>) -> f64 {
    let project = |g: &Point2<f64>| view.project(&Point::new(g.x, g.y, 0.0));
    match (project(a), project(b)) {
        (Some(pa), Some(pb)) => (pa.x - pb.x).hypot(pa.y - pb.y),
        _ => 0.0,
    }
}

/// Expected edges drawn over a picture: resolved pieces in `colour`.
pub fn draw_expected(img: &mut image::RgbImage, expected: &[ExpectedEdge], colour: [u8; 3]) {
    for e in expected {
        for [a, b] in &e.pieces {
            crate::debug::draw_segment(img, (a.x, a.y), (b.x, b.y), colour);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::scenes;
    use crate::pipeline::voronoi::samples;

    /// Catches pieces outside the view, polar lines off their pieces, and a flipped paint
    /// side: on each realistic view every piece is valid, on its line, with paint on the side
    /// the flag says (brighter 2 px that way in the rendered view).
    #[test]
    fn expected_edges_lie_on_their_lines_inside_the_view_with_paint_on_the_flagged_side() {
        for (label, preset, pose) in scenes::views() {
            let s = scenes::scene(preset, pose, pose);
            let b = &s.birds_eye;
            assert!(!s.expected.is_empty(), "{label}");
            for e in &s.expected {
                let n = e.polar.normal() * if e.paint_toward_normal { 2.0 } else { -2.0 };
                let (mut paint, mut carpet) = (0.0, 0.0);
                for p in e.pieces.iter().flat_map(|seg| samples(seg, 1.0)) {
                    assert!(inside_valid(b, &p), "{label}: {p:?} outside");
                    assert!(e.polar.signed_distance(&p).abs() < 1e-6);
                    let at = |q: Point2<f64>| {
                        let (x, y) = (q.x.round().max(0.0) as u32, q.y.round().max(0.0) as u32);
                        let (w, h) = b.size();
                        b.image.get_pixel(x.min(w - 1), y.min(h - 1)).0[0] as f64
                    };
                    paint += at(p + n);
                    carpet += at(p - n);
                }
                // A few pixels at the view's rim read the black beyond it.
                if e.visible_length_px >= 10.0 {
                    assert!(paint > carpet, "{label}: edge {} paint side", e.edge);
                }
                assert!(e.resolved_length_px <= e.visible_length_px + 1e-9);
            }
        }
    }

    /// Catches far, unresolvable edges being demanded: looking down the field, lines 6 m
    /// away span under 2 frame px and must not count as resolved.
    #[test]
    fn far_edges_are_visible_but_not_resolved() {
        let p = scenes::pose(-3500.0, 0.0, 0.0, 8.0);
        let s = scenes::scene("spl2020", p, p);
        let far = s
            .expected
            .iter()
            .find(|e| e.resolved_length_px + 1.0 < e.visible_length_px);
        assert!(far.is_some(), "{:?}", s.expected);
    }
}
