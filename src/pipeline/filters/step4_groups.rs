//! Step 4 (thesis §4.2.5): lines left on one edge are grouped (close, nearly parallel, with
//! the same dominant edge piece) and each group becomes one line.
//!
//! The thesis makes that line the members' average weighted by closeness to the edge. Lines
//! skewed a few degrees across an edge (about 1 px from it on average) survive steps 1-3, and
//! any weight they get tilts the average. So we fit the line to the edge itself: a total
//! least-squares fit to the pixels of the pieces that count for the group's best member,
//! near it (also taking out the Hough grid's 1 px / 1° quantisation). All its pieces, not
//! only the dominant one: a blurred far edge zigzags and splits into several. The weighted average, with weight
//! 1 / (edge distance + [`WEIGHT_FLOOR_PX`]), remains where too few pixels support a fit.

use super::{Candidate, FilterParams, LineRejection};
use crate::pipeline::detected::{DetectedLine, PolarLine};
use crate::pipeline::voronoi::{line_to_line_upto_px, EdgeField};
use nalgebra::Vector2;

/// Half-width of the band of edge pixels a group's line is fitted to (px).
const REFIT_BAND_PX: f64 = 2.0;

/// Distance added in [`support`] (px): a perfect line counts as half a pixel off.
const SUPPORT_DISTANCE_PX: f64 = 0.5;

/// Keeps a perfect line's weight finite (px).
const WEIGHT_FLOOR_PX: f64 = 0.1;

/// One candidate per group. The group's line is a new line (the fit), so all members it
/// replaces go to `rejected`, singletons included.
pub(crate) fn run(
    field: &EdgeField,
    c: Vec<Candidate>,
    min_length_px: f64,
    params: &FilterParams,
    rejected: &mut Vec<(DetectedLine, LineRejection)>,
) -> Vec<Candidate> {
    // 1. Leaders in order of support; each takes the unassigned lines that lie on its edge.
    //    Leader-based, so a chain of near pairs cannot drift across edges.
    let share = params.min_piece_share;
    let mut order: Vec<usize> = (0..c.len()).collect();
    order.sort_by(|&a, &b| support(&c[b].line).total_cmp(&support(&c[a].line)));
    let mut leader: Vec<Option<usize>> = vec![None; c.len()];
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (k, &i) in order.iter().enumerate() {
        if leader[i].is_some() {
            continue;
        }
        leader[i] = Some(groups.len());
        let mut g = vec![i];
        for &j in &order[k + 1..] {
            if leader[j].is_none() && together(&c[i], &c[j], share, params) {
                leader[j] = Some(groups.len());
                g.push(j);
            }
        }
        groups.push(g);
    }
    let mut out: Vec<Candidate> = Vec::new();
    for g in groups {
        // 2. One line per group: refit to the edge along the leader, else the average.
        let leader = &c[g[0]];
        let pieces: Vec<u32> = leader.pieces(share).collect();
        let polar = field
            .refit(&leader.line.segment, &pieces, REFIT_BAND_PX)
            .unwrap_or_else(|| weighted_average(g.iter().map(|&i| &c[i].line)));
        let fitted = field
            .truncate(&polar)
            .map(|segment| DetectedLine {
                polar,
                segment,
                edge_distance_px: field.mean_distance(&segment),
                paint_toward_normal: false,
            })
            .filter(|l| l.length_px() >= min_length_px);
        let line = fitted.unwrap_or(leader.line);
        let line = Candidate {
            shares: field.piece_shares(&line.segment),
            line,
        };
        // 3. A skewed leader's fit can land on an edge another group already holds.
        let duplicate = out.iter().any(|o| together(o, &line, share, params));
        // Every member the group's line replaces is on record; a kept leader is not.
        let keeps_leader = fitted.is_none() && !duplicate;
        for &i in &g[usize::from(keeps_leader)..] {
            rejected.push((c[i].line, LineRejection::MergedIntoGroup));
        }
        if !duplicate {
            out.push(line);
        }
    }
    out
}

/// How well a line is supported: its length discounted by its distance to the edges, so
/// that neither a short close fragment nor a long skewed line leads the true edge's group.
fn support(l: &DetectedLine) -> f64 {
    l.length_px() / (l.edge_distance_px + SUPPORT_DISTANCE_PX)
}

/// Whether a line lies on the edge of a group's leader.
fn together(a: &Candidate, b: &Candidate, share: f64, params: &FilterParams) -> bool {
    let (la, lb) = (&a.line, &b.line);
    let (short, long) = if la.length_px() < lb.length_px() {
        (la, lb)
    } else {
        (lb, la)
    };
    la.polar.angle_to(&lb.polar) <= params.group_angle_deg.to_radians()
        && dominant(a, share).is_some()
        && dominant(a, share) == dominant(b, share)
        // Measured from the shorter segment: the longer one's overhang says nothing.
        && line_to_line_upto_px(
            &short.segment,
            &long.segment,
            params.sample_step_px,
            params.group_distance_px,
        ) <= params.group_distance_px
}

/// The piece nearest to most of the line, if it has one at all.
fn dominant(c: &Candidate, share: f64) -> Option<u32> {
    c.pieces(share).next()
}

/// The weighted mean line: normals aligned to the first member, then averaged with ρ.
fn weighted_average<'a>(lines: impl Iterator<Item = &'a DetectedLine>) -> PolarLine {
    let (mut n_sum, mut p_sum, mut w_sum) = (Vector2::zeros(), Vector2::zeros(), 0.0);
    let mut reference: Option<Vector2<f64>> = None;
    for l in lines {
        let w = 1.0 / (l.edge_distance_px + WEIGHT_FLOOR_PX);
        let n = l.polar.normal();
        let n = match reference {
            Some(r) if r.dot(&n) < 0.0 => -n,
            Some(_) => n,
            None => *reference.insert(n),
        };
        let mid = nalgebra::center(&l.segment[0], &l.segment[1]);
        // A point on the line: the segment midpoint is on it by construction.
        n_sum += n * w;
        p_sum += mid.coords * w;
        w_sum += w;
    }
    PolarLine::from_normal(n_sum / w_sum, &nalgebra::Point2::from(p_sum / w_sum))
}
