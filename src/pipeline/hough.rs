//! Stage c (thesis §4.2, chapter 3): standard Hough lines of the edge image with a low vote
//! threshold, so that even the shortest field-line edges get lines; the filters remove the
//! many near-duplicates this produces.

use super::detected::PolarLine;
use super::edges::Edges;
use crate::cv::mat_from_gray;
use opencv::core::{Mat, Vec2f};
use opencv::imgproc;
use opencv::prelude::*;

/// How Hough lines are voted.
#[derive(Debug, Clone, Copy)]
pub struct HoughParams {
    /// Ground length of the shortest edge to be found (mm); the vote threshold is this in px.
    /// A straight edge puts nearly all its pixels into one 1 px ρ bin.
    pub min_edge_mm: f64,
    /// ρ resolution (px).
    pub rho_step_px: f64,
    /// θ resolution (deg).
    pub theta_step_deg: f64,
    /// Fewest votes ever asked for, however coarse the view (px).
    pub min_votes: i32,
}

impl Default for HoughParams {
    fn default() -> Self {
        Self {
            min_edge_mm: 300.0,
            rho_step_px: 1.0,
            theta_step_deg: 1.0,
            min_votes: 15,
        }
    }
}

impl HoughParams {
    /// The vote threshold in a view of `mm_per_px`.
    pub fn votes(&self, mm_per_px: f64) -> i32 {
        ((self.min_edge_mm / mm_per_px).round() as i32).max(self.min_votes)
    }
}

/// All lines with at least [`HoughParams::votes`] edge pixels, strongest first.
pub fn hough_lines(
    edges: &Edges,
    mm_per_px: f64,
    params: &HoughParams,
) -> opencv::Result<Vec<PolarLine>> {
    let src = mat_from_gray(&edges.image)?;
    let mut out = Mat::default();
    let theta = params.theta_step_deg.to_radians();
    let pi = std::f64::consts::PI;
    let votes = params.votes(mm_per_px);
    imgproc::hough_lines(
        &src,
        &mut out,
        params.rho_step_px,
        theta,
        votes,
        0.0,
        0.0,
        0.0,
        pi,
    )?;
    if out.empty() {
        return Ok(Vec::new());
    }
    Ok(out
        .data_typed::<Vec2f>()?
        .iter()
        .map(|v| PolarLine {
            rho: v[0] as f64,
            theta: v[1] as f64,
        })
        .collect())
}

/// Lines across a picture in one colour (thesis figure 5.3a draws them over the edges).
pub fn draw_polar_lines(img: &mut image::RgbImage, lines: &[PolarLine], colour: [u8; 3]) {
    for l in lines {
        if let Some([a, b]) = l.clip_to(img.width(), img.height()) {
            crate::debug::draw_segment(img, (a.x, a.y), (b.x, b.y), colour);
        }
    }
}
