//! Stage e (thesis §4.2.2-4.2.6): filter steps 1-5 that reduce the many Hough lines to one
//! line per field-line edge. Step 0 (the Voronoi diagram) is [`super::voronoi`]; step 6
//! (the final check with relaxation) is [`super::lines`], since it re-runs Hough.
//!
//! Every line that goes carries its reason; the survivors are [`DetectedLine`]s.

mod step1_prefilter;
mod step2_shadows;
mod step3_crossings;
mod step4_groups;
mod step5_directions;

use super::detected::{DetectedLine, PolarLine};
use super::voronoi::EdgeField;
use image::RgbImage;

/// Thresholds of the filter steps (thesis chapter 5 values where it gives them).
#[derive(Debug, Clone, Copy)]
pub struct FilterParams {
    /// Step 0: truncated segments shorter than this are dropped (mm on the ground).
    pub min_segment_mm: f64,
    /// Step 1: largest mean distance of a segment to the edges (px; thesis 2.4).
    pub max_edge_distance_px: f64,
    /// Step 2: factor of eq. 4.1 (thesis 1.1).
    pub shadow_factor: f64,
    /// Spacing of the samples of line-to-line distances (px).
    pub sample_step_px: f64,
    /// Step 3: share of a segment's samples nearest to an edge piece for the piece to count
    /// as the line's (0-1). A true edge line crossing another edge at right angles gets only
    /// about 2·mask radius / length of it, under 0.1 for lines of 60 px and more.
    pub min_piece_share: f64,
    /// Step 3: lines nearer than this (px, closest approach of the segments) form triples.
    pub near_px: f64,
    /// Step 4: largest mean distance between lines of one group (px), from the shorter
    /// segment to the longer. Lines skewed a few degrees across one edge (about 1 px from it
    /// on average) survive steps 1-3 and must still fall into the group of its good line.
    pub group_distance_px: f64,
    /// Step 4: largest angle between lines of one group (deg).
    pub group_angle_deg: f64,
    /// Step 5: largest angle to the nearer principal direction (deg; thesis ±10).
    pub principal_tolerance_deg: f64,
}

impl Default for FilterParams {
    fn default() -> Self {
        Self {
            min_segment_mm: 250.0,
            max_edge_distance_px: 2.4,
            shadow_factor: 1.1,
            sample_step_px: 2.0,
            min_piece_share: 0.15,
            near_px: 8.0,
            group_distance_px: 6.0,
            group_angle_deg: 8.0,
            principal_tolerance_deg: 10.0,
        }
    }
}

/// Why a line was removed, in the order of the steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum LineRejection {
    /// Step 0: too little of it lies along edges.
    TooShort,
    /// Step 1: its mean distance to the edges is too large.
    FarFromEdges,
    /// Step 2 (eq. 4.1): it is as far from a better line as from the edges.
    ShadowOfBetterLine,
    /// Step 3: it runs from one edge to another, between two better lines.
    CrossesTwoEdges,
    /// Step 4: it was averaged into a group's line.
    MergedIntoGroup,
    /// Step 5: it is neither parallel nor perpendicular to the principal direction.
    OffPrincipalDirection,
}

impl LineRejection {
    /// The filter step that removes for this reason.
    pub fn step(self) -> u8 {
        self as u8
    }

    /// Overlay colour of lines removed for this reason.
    pub fn colour(self) -> [u8; 3] {
        match self {
            LineRejection::TooShort => [90, 90, 90],
            LineRejection::FarFromEdges => [255, 60, 60],
            LineRejection::ShadowOfBetterLine => [255, 160, 0],
            LineRejection::CrossesTwoEdges => [255, 0, 255],
            LineRejection::MergedIntoGroup => [0, 200, 255],
            LineRejection::OffPrincipalDirection => [255, 255, 0],
        }
    }
}

/// What the filters kept and removed.
#[derive(Debug, Clone, Default)]
pub struct FilterOutcome {
    /// One line per field-line edge, ideally.
    pub kept: Vec<DetectedLine>,
    /// Removed lines with the reason.
    pub rejected: Vec<(DetectedLine, LineRejection)>,
    /// The principal direction step 5 found (rad, [0, π/2)), if it ran.
    pub principal_rad: Option<f64>,
}

/// A line on its way through the steps.
#[derive(Debug, Clone)]
pub(crate) struct Candidate {
    pub line: DetectedLine,
    /// Edge pieces nearest to the segment with their shares, largest first (from step 3 on).
    pub shares: Vec<(u32, f64)>,
}

impl Candidate {
    /// The pieces that count as the line's.
    pub fn pieces(&self, min_share: f64) -> impl Iterator<Item = u32> + '_ {
        self.shares
            .iter()
            .filter(move |(l, s)| *l != 0 && *s >= min_share)
            .map(|(l, _)| *l)
    }
}

/// Runs steps 0-5 on Hough lines.
pub fn filter_lines(
    field: &EdgeField,
    lines: &[PolarLine],
    mm_per_px: f64,
    params: &FilterParams,
) -> FilterOutcome {
    let mut out = FilterOutcome::default();
    // 0 + 1. Truncate, measure, drop short and far lines.
    let min_len = params.min_segment_mm / mm_per_px;
    let c = step1_prefilter::run(field, lines, min_len, params, &mut out.rejected);
    // 2. Eq. 4.1: shadows of better lines.
    let drop = step2_shadows::run(&c, params);
    let mut c = split(
        c,
        &drop,
        LineRejection::ShadowOfBetterLine,
        &mut out.rejected,
    );
    // 3. Lines from one edge to another.
    for x in &mut c {
        x.shares = field.piece_shares(&x.line.segment);
    }
    let drop = step3_crossings::run(&c, params);
    let c = split(c, &drop, LineRejection::CrossesTwoEdges, &mut out.rejected);
    // 4. One line per group on one edge.
    let c = step4_groups::run(field, c, min_len, params, &mut out.rejected);
    // 5. Off both principal directions.
    let (principal, drop) = step5_directions::run(&c, params);
    out.principal_rad = principal;
    let c = split(
        c,
        &drop,
        LineRejection::OffPrincipalDirection,
        &mut out.rejected,
    );
    out.kept = c.into_iter().map(|c| c.line).collect();
    out
}

/// Moves the flagged candidates into `rejected` with `reason`, returns the others.
fn split(
    candidates: Vec<Candidate>,
    drop: &[bool],
    reason: LineRejection,
    rejected: &mut Vec<(DetectedLine, LineRejection)>,
) -> Vec<Candidate> {
    let mut kept = Vec::with_capacity(candidates.len());
    for (c, &d) in candidates.into_iter().zip(drop) {
        if d {
            rejected.push((c.line, reason));
        } else {
            kept.push(c);
        }
    }
    kept
}

/// The picture after `step` (thesis figures 5.3b-e): lines still in green, lines this step
/// removed in the colour of their reason, over `base` (the edge image, say).
pub fn draw_after_step(base: &RgbImage, outcome: &FilterOutcome, step: u8) -> RgbImage {
    let mut img = base.clone();
    let segment = |img: &mut RgbImage, l: &DetectedLine, colour| {
        let [a, b] = l.segment;
        crate::debug::draw_segment(img, (a.x, a.y), (b.x, b.y), colour);
    };
    for (l, why) in &outcome.rejected {
        if why.step() > step {
            segment(&mut img, l, [0, 220, 0]);
        } else if why.step() == step {
            segment(&mut img, l, why.colour());
        }
    }
    for l in &outcome.kept {
        segment(&mut img, l, [0, 220, 0]);
    }
    img
}

#[cfg(test)]
mod tests;
