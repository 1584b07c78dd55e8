//! Steps 0 and 1 (thesis §4.2.1-4.2.2): truncate every Hough line by the dilated edge mask,
//! measure its mean distance to the edges, and drop lines that are too short or too far.
//! Cheap, and it leaves step 2's pairwise comparison far fewer lines.

use super::{Candidate, FilterParams, LineRejection};
use crate::pipeline::detected::{DetectedLine, PolarLine};
use crate::pipeline::voronoi::EdgeField;

/// Truncated and measured candidates that pass step 1.
pub(crate) fn run(
    field: &EdgeField,
    lines: &[PolarLine],
    min_length_px: f64,
    params: &FilterParams,
    rejected: &mut Vec<(DetectedLine, LineRejection)>,
) -> Vec<Candidate> {
    let mut out = Vec::with_capacity(lines.len());
    for polar in lines {
        // 1. Truncate; a line with no run along edges keeps a point for the record.
        let segment = field.truncate(polar);
        let line = DetectedLine {
            polar: *polar,
            segment: segment.unwrap_or([polar.foot(); 2]),
            edge_distance_px: segment.map_or(f64::INFINITY, |s| field.mean_distance(&s)),
            paint_toward_normal: false,
        };
        // 2. Too short, then too far.
        if segment.is_none() || line.length_px() < min_length_px {
            rejected.push((line, LineRejection::TooShort));
        } else if line.edge_distance_px > params.max_edge_distance_px {
            rejected.push((line, LineRejection::FarFromEdges));
        } else {
            out.push(Candidate {
                line,
                shares: Vec::new(),
            });
        }
    }
    out
}
