//! Stages b-e from the bird's-eye view to one line per field-line edge: edges, Hough, the
//! Voronoi step 0, filter steps 1-5, and step 6 (thesis §4.2.7), the final check.
//!
//! Step 6 counts the kept lines in each principal direction against the edges the field
//! model expects there (resolved and long enough). Where fewer survive, it relaxes the Hough
//! vote threshold and the threshold of the step that removed the most promising missing line,
//! and re-runs Hough and the filters, a bounded number of times. Relaxed thresholds also let
//! junk through, so the round whose counts disagree least with the model (missing plus
//! unexplained lines) wins, the earliest on ties. It never asks a person. Where more survive than the model explains, they
//! are kept and counted in [`LineDetection::surplus`]: the matching stage picks.

mod check;
mod draw;

pub use check::{CheckParams, DirectionCount, Relaxed, Round};
pub use draw::{draw_stages, save_stages};

use super::detected::{DetectedLine, PolarLine};
use super::edges::{detect_edges, CannyThresholds, EdgeParams, Edges};
use super::expected::ExpectedEdge;
use super::filters::{filter_lines, FilterOutcome, FilterParams, LineRejection};
use super::hough::{hough_lines, HoughParams};
use super::voronoi::{edge_field, samples, FieldParams};
use super::warp::BirdsEye;

/// Parameters of every stage from edges to lines. Default: the thesis values, lengths in mm
/// so they follow the view's scale.
#[derive(Debug, Clone, Copy, Default)]
pub struct LineParams {
    /// Stage b.
    pub edges: EdgeParams,
    /// Stage c.
    pub hough: HoughParams,
    /// Step 0.
    pub field: FieldParams,
    /// Steps 1-5.
    pub filters: FilterParams,
    /// Step 6.
    pub check: CheckParams,
}

/// Everything the line stages found, kept and rejected.
#[derive(Debug, Clone)]
pub struct LineDetection {
    /// One line per field-line edge, ideally.
    pub kept: Vec<DetectedLine>,
    /// Lines removed in the winning round, with the reason.
    pub rejected: Vec<(DetectedLine, LineRejection)>,
    /// The Hough lines of the winning round.
    pub hough: Vec<PolarLine>,
    /// The cleaned edge image, with its Canny thresholds and removal counts.
    pub edges: Edges,
    /// Principal direction of the kept lines (rad, [0, π/2)).
    pub principal_rad: Option<f64>,
    /// Every round run; the first used the given params.
    pub rounds: Vec<Round>,
    /// Index into `rounds` of the round whose lines these are.
    pub chosen_round: usize,
    /// Kept lines beyond what the model expects in their direction.
    pub surplus: usize,
    /// Expected edges without a kept line in their direction.
    pub shortfall: usize,
}

impl LineDetection {
    /// The Canny thresholds used.
    pub fn thresholds(&self) -> CannyThresholds {
        self.edges.thresholds
    }
}

/// Why no lines could be found.
#[derive(Debug, thiserror::Error)]
pub enum LineError {
    /// Canny found nothing that looks like paint.
    #[error(
        "no edges found in the bird's-eye view ({valid_px} valid px, Canny thresholds {low:.0}/{high:.0})"
    )]
    NoEdges {
        /// Pixels of the view that see the frame.
        valid_px: usize,
        /// Low Canny threshold used.
        low: f64,
        /// High Canny threshold used.
        high: f64,
    },
    /// Hough found no line in any round.
    #[error("no Hough line has {votes} votes in the edge image ({edge_px} edge px), even after relaxing")]
    NoLines {
        /// The lowest vote threshold tried.
        votes: i32,
        /// Edge pixels in the image.
        edge_px: usize,
    },
    /// OpenCV refused.
    #[error("line detection failed in OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

/// Runs stages b-e on a bird's-eye view; `expected` is what the nominal pose should show.
pub fn find_lines(
    birds_eye: &BirdsEye,
    expected: &[ExpectedEdge],
    params: &LineParams,
) -> Result<LineDetection, LineError> {
    let mm = birds_eye.mm_per_px;
    // b. Edges, once: relaxation does not change them.
    let edges = detect_edges(&birds_eye.image, &birds_eye.valid, mm, &params.edges)?;
    if edges.count == 0 {
        return Err(LineError::NoEdges {
            valid_px: birds_eye.valid.as_raw().iter().filter(|&&v| v > 0).count(),
            low: edges.thresholds.low,
            high: edges.thresholds.high,
        });
    }
    // d. Step 0: the Voronoi diagram, once, beside the first round's Hough lines.
    let (field, first_lines) = super::parallel::join(
        || edge_field(&edges, &params.field),
        || hough_lines(&edges, mm, &params.hough),
    );
    let mut first_lines = Some(first_lines?);
    // c, e and 6. Hough and the filters, relaxed and re-run while lines are missing.
    let (mut hough, mut filters) = (params.hough, params.filters);
    let mut best: Option<(usize, usize, Vec<PolarLine>, FilterOutcome)> = None;
    let mut rounds = Vec::new();
    let max = params.check.max_relaxations;
    for round in 0..=max {
        let votes = hough.votes(mm);
        let lines = match first_lines.take() {
            Some(lines) => lines,
            None => hough_lines(&edges, mm, &hough)?,
        };
        let outcome = filter_lines(&field, &lines, mm, &filters);
        let counts = check::count(&outcome, expected, mm, &params.check);
        let shortfall = counts.iter().map(|c| c.shortfall()).sum::<usize>();
        // Relaxing also lets junk through: a round must agree better with the model overall.
        let misfit = shortfall + counts.iter().map(|c| c.surplus()).sum::<usize>();
        let relaxed = (shortfall > 0 && round < max)
            .then(|| check::relax(&outcome, &counts, &params.check, &mut hough, &mut filters));
        rounds.push(Round {
            votes,
            hough_lines: lines.len(),
            kept: outcome.kept.len(),
            counts,
            relaxed,
        });
        if best.as_ref().is_none_or(|b| misfit < b.1 || b.2.is_empty()) {
            best = Some((round as usize, misfit, lines, outcome));
        }
        if relaxed.is_none() {
            break;
        }
    }
    let Some((chosen_round, _, lines, mut outcome)) = best.filter(|b| !b.2.is_empty()) else {
        return Err(LineError::NoLines {
            votes: hough.votes(mm),
            edge_px: edges.count,
        });
    };
    // Which side the paint is on, for the matching stage.
    for l in &mut outcome.kept {
        l.paint_toward_normal = paint_toward_normal(birds_eye, l);
    }
    let chosen = &rounds[chosen_round].counts;
    let surplus = chosen.iter().map(|c| c.surplus()).sum();
    let shortfall = chosen.iter().map(|c| c.shortfall()).sum();
    Ok(LineDetection {
        kept: outcome.kept,
        rejected: outcome.rejected,
        hough: lines,
        edges,
        principal_rad: outcome.principal_rad,
        rounds,
        chosen_round,
        surplus,
        shortfall,
    })
}

/// Offset of the brightness probes from the line (px).
const PAINT_PROBE_PX: f64 = 2.0;

/// Whether the view is brighter on the normal's side of the segment.
fn paint_toward_normal(birds_eye: &BirdsEye, line: &DetectedLine) -> bool {
    let n = line.polar.normal() * PAINT_PROBE_PX;
    let (w, h) = birds_eye.size();
    let at = |p: nalgebra::Point2<f64>| {
        let (x, y) = (p.x.round(), p.y.round());
        if x >= 0.0 && y >= 0.0 && x < w as f64 && y < h as f64 {
            birds_eye.image.get_pixel(x as u32, y as u32).0[0] as f64
        } else {
            0.0
        }
    };
    let balance: f64 = samples(&line.segment, 2.0)
        .map(|p| at(p + n) - at(p - n))
        .sum();
    balance > 0.0
}

#[cfg(test)]
mod tests;
