//! Step 0 of the Hough filtering (thesis §4.2.1): the Voronoi diagram of the edge image (a
//! distance field plus, per pixel, the label of the nearest edge piece), the dilated edge mask
//! that truncates lines, and the sampled distances the filter steps compare.
//!
//! Labels: the thesis labels the nearest *connected component*. On a field the paint's edges
//! form few components: both edges of a line join round its end, and a T junction joins
//! three lines. Step 3 must tell the two edges of one line apart, so we split components into
//! *pieces*: region growing over 8-connected edge pixels whose gradient direction (signed,
//! toward the paint) is within [`FieldParams::piece_angle_deg`] of the seed's. The two edges
//! of a line then differ (opposite gradients) and corners split.
//!
//! The truncation mask is the set of pixels within the mask radius of an edge, which is the
//! thesis' dilation by a disc.
//!
//! Line-to-line distances are sampled point-to-segment, not read from one distance field per
//! line, which the thesis found expensive.

use super::detected::{distance_to_segment, PolarLine};
use super::edges::Edges;
use nalgebra::Point2;
use pieces::split_pieces;

mod pieces;

/// How the distance field and the truncation mask are made.
#[derive(Debug, Clone, Copy)]
pub struct FieldParams {
    /// Radius of the circular element that dilates edges into the truncation mask (px);
    /// segments are shortened by it at both ends.
    pub mask_radius_px: u32,
    /// How far from edges distances are computed (px); farther pixels read this value.
    /// Every truncated segment lies within the mask radius, so a little more is enough.
    pub reach_px: u32,
    /// Largest gradient turn inside one edge piece (deg).
    pub piece_angle_deg: f64,
}

impl Default for FieldParams {
    fn default() -> Self {
        Self {
            mask_radius_px: 3,
            reach_px: 4,
            piece_angle_deg: 30.0,
        }
    }
}

/// Distance field, nearest-piece labels and truncation mask of one edge image.
#[derive(Debug, Clone)]
pub struct EdgeField {
    width: u32,
    height: u32,
    /// Distance to the nearest edge pixel (px, capped at the reach), row-major.
    distance_px: Vec<f32>,
    /// Label of the nearest edge piece (1-based; 0 beyond the reach), row-major.
    piece: Vec<u32>,
    /// Piece label of each edge pixel (0 off edges), row-major.
    edge_piece: Vec<u32>,
    /// Edge pieces found.
    pub pieces: usize,
    /// The mask radius used (px).
    pub mask_radius_px: f64,
}

/// Builds the field of an edge image.
///
/// The Voronoi diagram is only needed near edges, so instead of a full-image distance
/// transform each edge pixel stamps a disc of exact Euclidean distances (its piece label
/// with them) out to the reach: O(edge pixels · reach²), a tenth of OpenCV's transform here.
pub fn edge_field(edges: &Edges, params: &FieldParams) -> EdgeField {
    let (w, h) = edges.image.dimensions();
    // 1. Pieces of edges with one direction.
    let (piece_of_px, pieces) = split_pieces(edges, params.piece_angle_deg.to_radians() as f32);
    // 2. Stamp discs, nearest first.
    let reach = params.reach_px as i64;
    let disc: Vec<(i64, i64, f32)> = (-reach..=reach)
        .flat_map(|y| (-reach..=reach).map(move |x| (x, y, ((x * x + y * y) as f32).sqrt())))
        .filter(|&(_, _, d)| d <= reach as f32)
        .collect();
    let mut distance_px = vec![reach as f32; (w * h) as usize];
    let mut piece = vec![0u32; (w * h) as usize];
    let (wi, hi) = (w as i64, h as i64);
    for (i, &label) in piece_of_px.iter().enumerate() {
        if label == 0 {
            continue;
        }
        let (x, y) = (i as i64 % wi, i as i64 / wi);
        for &(ox, oy, d) in &disc {
            let (nx, ny) = (x + ox, y + oy);
            if nx >= 0 && ny >= 0 && nx < wi && ny < hi {
                let j = (ny * wi + nx) as usize;
                if d < distance_px[j] || (d == distance_px[j] && piece[j] == 0) {
                    distance_px[j] = d;
                    piece[j] = label;
                }
            }
        }
    }
    EdgeField {
        width: w,
        height: h,
        distance_px,
        piece,
        edge_piece: piece_of_px,
        pieces,
        mask_radius_px: params.mask_radius_px as f64,
    }
}

/// `v` rounded to the nearest integer (halves away from zero) when that lies in `0..n`:
/// `f64::round` without the library call, which dominated the per-pixel walks here.
fn round_index(v: f64, n: usize) -> Option<usize> {
    if v > -0.5 {
        let i = (v + 0.5) as usize;
        (i < n).then_some(i)
    } else {
        None
    }
}

/// Fewest edge pixels a refit line may rest on.
pub const MIN_REFIT_PX: usize = 10;

/// Points every `step_px` from `a` to `b`, both ends included.
pub fn samples(seg: &[Point2<f64>; 2], step_px: f64) -> impl Iterator<Item = Point2<f64>> {
    let [a, b] = *seg;
    let n = sample_count(seg, step_px) - 1;
    (0..=n).map(move |i| a + (b - a) * (i as f64 / n as f64))
}

/// How many points [`samples`] gives.
fn sample_count(seg: &[Point2<f64>; 2], step_px: f64) -> usize {
    let [a, b] = *seg;
    ((b - a).norm() / step_px).ceil().max(1.0) as usize + 1
}

/// Mean over samples of `from` (every `step_px`) of the distance to the segment `to` (px),
/// where it is at most `cap`, else infinity: the filters only compare it with a limit, and
/// summing stops as soon as the sum settles that (distances are never negative, so once the
/// sum passes cap·n the mean cannot come back under it).
pub fn line_to_line_upto_px(
    from: &[Point2<f64>; 2],
    to: &[Point2<f64>; 2],
    step_px: f64,
    cap: f64,
) -> f64 {
    let n = sample_count(from, step_px);
    let budget = cap * n as f64;
    let mut sum = 0.0;
    for p in samples(from, step_px) {
        sum += distance_to_segment(&p, to);
        if sum > budget {
            return f64::INFINITY;
        }
    }
    sum / n as f64
}

impl EdgeField {
    fn index(&self, p: &Point2<f64>) -> Option<usize> {
        let x = round_index(p.x, self.width as usize)?;
        let y = round_index(p.y, self.height as usize)?;
        Some(y * self.width as usize + x)
    }

    /// Distance to the nearest edge pixel at a point (px); infinite outside the image.
    pub fn distance_at(&self, p: &Point2<f64>) -> f64 {
        self.index(p)
            .map_or(f64::INFINITY, |i| self.distance_px[i] as f64)
    }

    /// Label of the nearest edge piece at a point (0 outside the image).
    pub fn piece_at(&self, p: &Point2<f64>) -> u32 {
        self.index(p).map_or(0, |i| self.piece[i])
    }

    /// The line's longest run inside the dilated edge mask, shortened by the mask radius at
    /// both ends; `None` when nothing is left. Other runs are dropped: the longest carries
    /// the edge, short runs are crossings of other edges.
    pub fn truncate(&self, line: &PolarLine) -> Option<[Point2<f64>; 2]> {
        let [a, b] = line.clip_to(self.width, self.height)?;
        let (len, d) = ((b - a).norm(), (b - a).normalize());
        let n = len.floor() as usize;
        let (mut best, mut start) = ((0.0, 0.0), None);
        for i in 0..=n + 1 {
            let inside = i <= n && self.distance_at(&(a + d * i as f64)) <= self.mask_radius_px;
            match (inside, start) {
                (true, None) => start = Some(i as f64),
                (false, Some(s)) => {
                    let e = (i - 1) as f64;
                    if e - s > best.1 - best.0 {
                        best = (s, e);
                    }
                    start = None;
                }
                _ => {}
            }
        }
        let (s, e) = (best.0 + self.mask_radius_px, best.1 - self.mask_radius_px);
        (e > s).then(|| [a + d * s, a + d * e])
    }

    /// Total least-squares line through the pixels of the edge `pieces` within `band_px` of
    /// the segment; `None` with fewer than [`MIN_REFIT_PX`] of them.
    pub fn refit(&self, seg: &[Point2<f64>; 2], pieces: &[u32], band_px: f64) -> Option<PolarLine> {
        // 1. Collect the piece's pixels in a band across the segment.
        let [a, b] = *seg;
        let n = PolarLine::through(&a, &b).normal();
        let mut px: Vec<usize> = Vec::new();
        let steps = band_px.ceil() as i64;
        for p in samples(seg, 1.0) {
            for k in -steps..=steps {
                let q = p + n * k as f64;
                if let Some(i) = self
                    .index(&q)
                    .filter(|&i| pieces.contains(&self.edge_piece[i]))
                {
                    px.push(i);
                }
            }
        }
        px.sort_unstable();
        px.dedup();
        if px.len() < MIN_REFIT_PX {
            return None;
        }
        // 2. Centroid and scatter; the normal is the scatter's minor axis.
        let w = self.width as usize;
        let pts: Vec<Point2<f64>> = px
            .iter()
            .map(|&i| Point2::new((i % w) as f64, (i / w) as f64))
            .collect();
        let c = pts
            .iter()
            .fold(nalgebra::Vector2::zeros(), |s, p| s + p.coords)
            / pts.len() as f64;
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for p in &pts {
            let d = p.coords - c;
            sxx += d.x * d.x;
            sxy += d.x * d.y;
            syy += d.y * d.y;
        }
        // Major-axis angle of the scatter, then its perpendicular.
        let major = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        let normal = nalgebra::Vector2::new(-major.sin(), major.cos());
        Some(PolarLine::from_normal(normal, &Point2::from(c)))
    }

    /// Mean distance-field value along a segment (px), sampled every pixel.
    pub fn mean_distance(&self, seg: &[Point2<f64>; 2]) -> f64 {
        let (mut sum, mut n) = (0.0, 0.0);
        for p in samples(seg, 1.0) {
            sum += self.distance_at(&p);
            n += 1.0;
        }
        sum / n
    }

    /// The pieces nearest to a segment's samples with the share of samples each (sums to 1),
    /// largest share first.
    pub fn piece_shares(&self, seg: &[Point2<f64>; 2]) -> Vec<(u32, f64)> {
        let mut counts: Vec<(u32, f64)> = Vec::new();
        let mut n = 0.0;
        for p in samples(seg, 1.0) {
            let label = self.piece_at(&p);
            n += 1.0;
            match counts.iter_mut().find(|(l, _)| *l == label) {
                Some(c) => c.1 += 1.0,
                None => counts.push((label, 1.0)),
            }
        }
        counts.iter_mut().for_each(|c| c.1 /= n);
        counts.sort_by(|a, b| b.1.total_cmp(&a.1));
        counts
    }
}

#[cfg(test)]
mod tests;
