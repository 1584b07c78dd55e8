//! Stage g, first half (thesis §4.3.1): point correspondences from matched lines. Two
//! matched edges that cross give a corner: the crossing of the detected lines in the
//! bird's-eye view, taken back to the frame, is the image of the crossing of the two model
//! edges, whatever the pose error (a homography keeps crossings). Points between two corners
//! of one line are added as the thesis does, to steady the PnP.

use super::detected::DetectedLine;
use super::matching::LineMatch;
use super::warp::BirdsEye;
use crate::field::ModelEdge;
use crate::geometry::{Camera, CameraView, Isometry, Pixel, World};
use nalgebra::{Matrix2, Point2, Vector2};

/// What kind of point a correspondence is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointKind {
    /// The crossing of two matched edges.
    Corner,
    /// A point between two corners of one edge.
    Between,
}

/// A frame pixel with the world ground point it shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correspondence {
    /// Where it is in the frame (px).
    pub pixel: Pixel,
    /// Where it is on the field (world ground, mm).
    pub world: Point2<f64>,
    /// Corner or in-between point.
    pub kind: PointKind,
}

/// How corners are chosen.
#[derive(Debug, Clone, Copy)]
pub struct CornerParams {
    /// Smallest angle between two edges whose crossing is used (deg).
    pub min_angle_deg: f64,
    /// How far beyond both detected segments a crossing may lie (bird's-eye px).
    pub max_reach_px: f64,
    /// Points added between each pair of neighbouring corners of one edge.
    pub between: usize,
}

impl Default for CornerParams {
    fn default() -> Self {
        Self {
            min_angle_deg: 30.0,
            max_reach_px: 150.0,
            between: 3,
        }
    }
}

/// Corners of the matched lines and points between them.
pub fn correspondences(
    lines: &[DetectedLine],
    matches: &[LineMatch],
    edges: &[ModelEdge],
    birds_eye: &BirdsEye,
    pose: &Isometry<World, Camera>,
    params: &CornerParams,
) -> Vec<Correspondence> {
    // In-between points are placed on the field through the matching's pose: between two
    // corners the bird's-eye view and the field are related by a perspective map, not a
    // straight-line blend, unless the bird's-eye pose is exact.
    let matched_view = CameraView::new(birds_eye.view.intrinsics, *pose);
    let mut out = Vec::new();
    // Corners per match, as (bird's-eye point, world point), to place the in-between points.
    let mut on_line: Vec<Vec<(Point2<f64>, Point2<f64>)>> = vec![Vec::new(); matches.len()];
    for a in 0..matches.len() {
        for b in a + 1..matches.len() {
            let (ea, eb) = (&edges[matches[a].edge], &edges[matches[b].edge]);
            let cos = ea.direction.dot(&eb.direction).abs();
            if cos > params.min_angle_deg.to_radians().cos() {
                continue;
            }
            let (la, lb) = (&lines[matches[a].detected], &lines[matches[b].detected]);
            let Some(q) = crossing(
                la.segment[0],
                la.segment[1] - la.segment[0],
                lb.segment[0],
                lb.segment[1] - lb.segment[0],
            ) else {
                continue;
            };
            if reach(la, &q) > params.max_reach_px || reach(lb, &q) > params.max_reach_px {
                continue;
            }
            let Some(g) = crossing(ea.origin, ea.direction, eb.origin, eb.direction) else {
                continue;
            };
            let Some(pixel) = birds_eye.frame_pixel_of(&q) else {
                continue;
            };
            if !birds_eye.view.intrinsics.contains(&pixel, 1.0) {
                continue;
            }
            out.push(Correspondence {
                pixel,
                world: g,
                kind: PointKind::Corner,
            });
            on_line[a].push((q, g));
            on_line[b].push((q, g));
        }
    }
    for (m, corners) in on_line.iter_mut().enumerate() {
        let dir = edges[matches[m].edge].direction;
        corners.sort_by(|x, y| x.1.coords.dot(&dir).total_cmp(&y.1.coords.dot(&dir)));
        for pair in corners.windows(2) {
            let ((qa, _), (qb, _)) = (pair[0], pair[1]);
            let edge = &edges[matches[m].edge];
            for k in 1..=params.between {
                let t = k as f64 / (params.between + 1) as f64;
                let q = qa + (qb - qa) * t;
                let Some(pixel) = birds_eye.frame_pixel_of(&q) else {
                    continue;
                };
                let Some(g) = matched_view.ground_point(&pixel, f64::INFINITY) else {
                    continue;
                };
                // The foot on the model edge: the point of the edge this pixel shows.
                let along = (g - edge.origin).dot(&edge.direction);
                out.push(Correspondence {
                    pixel,
                    world: edge.at(along),
                    kind: PointKind::Between,
                });
            }
        }
    }
    out
}

/// Crossing of two lines given by a point and a direction.
fn crossing(
    p: Point2<f64>,
    d: Vector2<f64>,
    q: Point2<f64>,
    e: Vector2<f64>,
) -> Option<Point2<f64>> {
    let m = Matrix2::new(d.x, -e.x, d.y, -e.y);
    let t = m.try_inverse()? * (q - p);
    Some(p + d * t.x)
}

/// How far a point lies beyond the ends of a detected segment, along it (px).
fn reach(line: &DetectedLine, q: &Point2<f64>) -> f64 {
    let [a, b] = line.segment;
    let len = (b - a).norm().max(1e-9);
    let s = (q - a).dot(&((b - a) / len));
    (-s).max(s - len).max(0.0)
}

/// Corners and in-between points over the frame (thesis figure 5.3f).
pub fn draw_correspondences(
    frame: &image::GrayImage,
    points: &[Correspondence],
) -> image::RgbImage {
    let mut img = crate::debug::to_rgb(frame);
    for p in points {
        let (colour, r) = match p.kind {
            PointKind::Corner => ([255, 40, 40], 3),
            PointKind::Between => ([255, 200, 0], 2),
        };
        crate::debug::draw_dot(&mut img, (p.pixel.x, p.pixel.y), r, colour);
    }
    img
}
