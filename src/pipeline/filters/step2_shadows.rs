//! Step 2 (thesis §4.2.3, eq. 4.1): a line is a shadow of a better one when it lies as far
//! from that line as from the edges, i.e. the edge it hugs is the other line's:
//! d(line2→line1) < factor · d(line2→edges) and d(line2→edges) > d(line1→edges) ⇒ drop line2.
//! Decided for all lines against the step's input, so the order of lines does not matter and
//! the best line of a cluster always stays.

use super::{Candidate, FilterParams};
use crate::pipeline::detected::{distance_to_segment, DetectedLine};
use crate::pipeline::voronoi::line_to_line_upto_px;

/// Which candidates are shadows.
pub(crate) fn run(c: &[Candidate], params: &FilterParams) -> Vec<bool> {
    (0..c.len())
        .map(|i| {
            let l2 = &c[i].line;
            let limit = params.shadow_factor * l2.edge_distance_px;
            c.iter().enumerate().any(|(j, l1)| {
                let l1 = &l1.line;
                j != i
                    && l2.edge_distance_px > l1.edge_distance_px
                    // The closest approach bounds the mean from below: skip far pairs cheaply.
                    && closest_approach(l2, l1) < limit
                    && line_to_line_upto_px(&l2.segment, &l1.segment, params.sample_step_px, limit) < limit
            })
        })
        .collect()
}

/// Closest distance between two segments (px).
pub(crate) fn closest_approach(a: &DetectedLine, b: &DetectedLine) -> f64 {
    let ([a0, a1], [b0, b1]) = (a.segment, b.segment);
    let cross = |p: nalgebra::Point2<f64>, q: nalgebra::Point2<f64>, r: nalgebra::Point2<f64>| {
        (q - p).perp(&(r - p))
    };
    let intersects =
        cross(a0, a1, b0) * cross(a0, a1, b1) < 0.0 && cross(b0, b1, a0) * cross(b0, b1, a1) < 0.0;
    if intersects {
        return 0.0;
    }
    [
        distance_to_segment(&a0, &b.segment),
        distance_to_segment(&a1, &b.segment),
        distance_to_segment(&b0, &a.segment),
        distance_to_segment(&b1, &a.segment),
    ]
    .into_iter()
    .fold(f64::INFINITY, f64::min)
}
