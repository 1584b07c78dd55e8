//! Step 3 (thesis §4.2.4): lines that run from one edge to another. Such a line lies close to
//! both edges on average, so steps 1 and 2 keep it (typically a slightly skewed line from
//! one edge of a painted line to its other edge). In a triple of close lines (X, A, B) where
//! X shares edge piece a with A and piece b with B, and A and B share no piece, X is the
//! crossing one. A piece counts for a line only when a large enough share of the line is
//! nearest to it, so crossing an edge at right angles does not count. X must also be worse
//! (farther from the edges) than A and B, so that a good line is never removed for its own
//! shorter duplicates.

use super::step2_shadows::closest_approach;
use super::{Candidate, FilterParams};

/// Which candidates cross two edges.
pub(crate) fn run(c: &[Candidate], params: &FilterParams) -> Vec<bool> {
    let share = params.min_piece_share;
    let pieces: Vec<Vec<u32>> = c.iter().map(|x| x.pieces(share).collect()).collect();
    let near = |i: usize, j: usize| closest_approach(&c[i].line, &c[j].line) <= params.near_px;
    let better = |i: usize, x: usize| c[i].line.edge_distance_px < c[x].line.edge_distance_px;
    (0..c.len())
        .map(|x| {
            if pieces[x].len() < 2 {
                return false;
            }
            // Partners: better, near lines holding one of X's pieces but not another.
            let partners: Vec<usize> = (0..c.len())
                .filter(|&i| {
                    i != x && better(i, x) && pieces[i].iter().any(|p| pieces[x].contains(p))
                })
                .filter(|&i| near(i, x))
                .collect();
            partners.iter().enumerate().any(|(k, &a)| {
                // Both partners share a piece with X; disjoint partners share different ones.
                partners[k + 1..]
                    .iter()
                    .any(|&b| !pieces[a].iter().any(|p| pieces[b].contains(p)))
            })
        })
        .collect()
}
