//! Step 6 (thesis §4.2.7): count kept lines per principal direction against the model's
//! expectation, and choose what to relax when lines are missing.

use crate::pipeline::expected::ExpectedEdge;
use crate::pipeline::filters::{FilterOutcome, FilterParams, LineRejection};
use crate::pipeline::hough::HoughParams;
use crate::pipeline::voronoi::line_to_line_upto_px;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// How the final check judges and relaxes.
#[derive(Debug, Clone, Copy)]
pub struct CheckParams {
    /// Re-runs allowed after the first (the thesis needed at most two in practice).
    pub max_relaxations: u32,
    /// Expected edges with less resolved visible length are not demanded (mm on the ground).
    pub min_expected_mm: f64,
    /// Each relaxation multiplies a threshold by this (or divides, whichever loosens).
    pub relax_factor: f64,
    /// A rejected line this close to a kept one (mean, px) is its duplicate, not a missing line.
    pub duplicate_px: f64,
}

impl Default for CheckParams {
    fn default() -> Self {
        Self {
            max_relaxations: 3,
            min_expected_mm: 500.0,
            relax_factor: 0.8,
            duplicate_px: 3.0,
        }
    }
}

/// Expected and kept lines in one principal direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectionCount {
    /// The direction's normal angle θ (rad, [0, π)).
    pub theta: f64,
    /// Expected edges long and resolved enough to be demanded.
    pub expected: usize,
    /// Kept lines.
    pub kept: usize,
}

impl DirectionCount {
    /// Expected edges without a line.
    pub fn shortfall(&self) -> usize {
        self.expected.saturating_sub(self.kept)
    }
    /// Lines the model does not explain.
    pub fn surplus(&self) -> usize {
        self.kept.saturating_sub(self.expected)
    }
}

/// What a round loosened for the next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Relaxed {
    /// Only the Hough votes: the missing line was never detected.
    Hough,
    /// The Hough votes and the threshold of the step that removed the missing line.
    HoughAnd(LineRejection),
}

/// One run of Hough and the filters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Round {
    /// Vote threshold used.
    pub votes: i32,
    /// Hough lines found.
    pub hough_lines: usize,
    /// Lines kept.
    pub kept: usize,
    /// Per direction: principal, then perpendicular.
    pub counts: [DirectionCount; 2],
    /// What was loosened after this round, if it was re-run.
    pub relaxed: Option<Relaxed>,
}

/// Which of the two directions a line of normal angle θ belongs to.
fn class(theta: f64, principal: f64) -> usize {
    let d = (theta - principal).rem_euclid(PI);
    usize::from(d.min(PI - d) >= FRAC_PI_4)
}

/// Counts per direction; without kept lines the longest expected edge sets the direction.
pub(crate) fn count(
    outcome: &FilterOutcome,
    expected: &[ExpectedEdge],
    mm_per_px: f64,
    params: &CheckParams,
) -> [DirectionCount; 2] {
    let demanded = || {
        expected
            .iter()
            .filter(|e| e.resolved_length_px * mm_per_px >= params.min_expected_mm)
    };
    let principal = outcome.principal_rad.unwrap_or_else(|| {
        demanded()
            .max_by(|a, b| a.resolved_length_px.total_cmp(&b.resolved_length_px))
            .map_or(0.0, |e| e.polar.theta.rem_euclid(FRAC_PI_2))
    });
    let mut counts = [0, 1].map(|k| DirectionCount {
        theta: principal + k as f64 * FRAC_PI_2,
        expected: 0,
        kept: 0,
    });
    for e in demanded() {
        counts[class(e.polar.theta, principal)].expected += 1;
    }
    for l in &outcome.kept {
        counts[class(l.polar.theta, principal)].kept += 1;
    }
    counts
}

/// Loosens the Hough votes, and the step that removed the most promising missing line: of the
/// rejected lines in a short direction that duplicate no kept line, the one that got furthest
/// through the steps (then the longest). Steps run in order, so a line a late step removed
/// passed all the earlier ones; its own shadows, removed earlier, do not count against it.
pub(crate) fn relax(
    outcome: &FilterOutcome,
    counts: &[DirectionCount; 2],
    params: &CheckParams,
    hough: &mut HoughParams,
    filters: &mut FilterParams,
) -> Relaxed {
    let f = params.relax_factor;
    hough.min_edge_mm *= f;
    let short = |theta: f64| counts[class(theta, counts[0].theta)].shortfall() > 0;
    let duplicate = |l: &crate::pipeline::detected::DetectedLine| {
        outcome.kept.iter().any(|k| {
            line_to_line_upto_px(&l.segment, &k.segment, 2.0, params.duplicate_px)
                <= params.duplicate_px
        })
    };
    let culprit = outcome
        .rejected
        .iter()
        .filter(|(l, why)| *why != LineRejection::MergedIntoGroup && short(l.polar.theta))
        .filter(|(l, _)| !duplicate(l))
        .max_by(|a, b| {
            (a.1, a.0.length_px())
                .partial_cmp(&(b.1, b.0.length_px()))
                .unwrap_or(std::cmp::Ordering::Equal)
        })
        .map(|(_, why)| *why);
    match culprit {
        None => Relaxed::Hough,
        Some(why) => {
            match why {
                LineRejection::TooShort => filters.min_segment_mm *= f,
                LineRejection::FarFromEdges => filters.max_edge_distance_px /= f,
                LineRejection::ShadowOfBetterLine => filters.shadow_factor *= f,
                LineRejection::CrossesTwoEdges => filters.min_piece_share /= f,
                LineRejection::OffPrincipalDirection => filters.principal_tolerance_deg /= f,
                LineRejection::MergedIntoGroup => {}
            }
            Relaxed::HoughAnd(why)
        }
    }
}
