//! How much of each line direction a camera sees, from the model: the straight lines'
//! centre lines are sampled on the ground, projected, kept when inside the image, near enough
//! and not hidden by a prop, and summed per direction. Scenario placement uses it to accept
//! only views a calibration can work with (two directions, enough length each).

use super::options::RenderOptions;
use super::props::Props;
use super::tracer::Tracer;
use crate::field::FieldModel;
use crate::geometry::{CameraView, Pixel, Point, World};

/// Spacing of the samples along each line (mm).
const STEP_MM: f64 = 25.0;
/// Samples closer than this to the image border do not count (px at 640 wide).
const BORDER_PX: f64 = 8.0;
/// Lines farther than this from the camera do not count (mm): too thin to measure.
pub const MAX_DISTANCE_MM: f64 = 6500.0;
/// Directions closer than this are one direction (deg).
const SAME_DIRECTION_DEG: f64 = 10.0;
/// What "enough" line means per direction: ground length (mm) and image length (px at 640).
pub const MIN_LENGTH_MM: f64 = 700.0;
/// See [`MIN_LENGTH_MM`].
pub const MIN_LENGTH_PX: f64 = 100.0;

/// Visible line of one direction.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DirectionVisibility {
    /// Direction of the lines on the ground, in [0°, 180°).
    pub direction_deg: f64,
    /// Visible length on the ground (mm).
    pub length_mm: f64,
    /// Visible length in the image (px).
    pub length_px: f64,
}

/// Visible straight-line length per direction, longest first; props hide what they cover.
pub fn visible_lines(
    model: &FieldModel,
    view: &CameraView,
    props: &Props,
) -> Vec<DirectionVisibility> {
    let options = RenderOptions::default();
    let tracer = Tracer::new(model, props, &options, 0, view.centre().inner.coords);
    let scale = view.intrinsics.resolution_scale();
    let centre = view.centre();
    let mut out: Vec<DirectionVisibility> = Vec::new();
    for line in &model.lines {
        // 1. Sample the centre line; a sample counts when the camera sees that ground point.
        let steps = (line.length() / STEP_MM).ceil() as usize;
        let mut previous: Option<Pixel> = None;
        let (mut length_mm, mut length_px) = (0.0, 0.0);
        for i in 0..=steps {
            let g = line.start + line.direction() * (i as f64 * STEP_MM).min(line.length());
            let p = Point::<World>::new(g.x, g.y, 0.0);
            let horizontal = (g - centre.inner.xy()).norm();
            let seen = view
                .project(&p)
                .filter(|_| horizontal <= MAX_DISTANCE_MM)
                .filter(|px| view.intrinsics.contains(px, BORDER_PX * scale))
                .filter(|_| {
                    let sample = tracer.trace(&(p.inner - centre.inner));
                    sample.ground.is_some_and(|s| (s - g).norm() < 5.0) && !sample.through_net()
                });
            // 2. Consecutive seen samples add their ground and image distance.
            if let (Some(a), Some(b)) = (previous, seen) {
                length_mm += STEP_MM.min(line.length());
                length_px += (b - a).norm();
            }
            previous = seen;
        }
        if length_mm <= 0.0 {
            continue;
        }
        // 3. Sum per direction.
        let d = line.direction();
        let direction_deg = d.y.atan2(d.x).to_degrees().rem_euclid(180.0);
        let same = |a: f64| {
            let diff = (a - direction_deg).rem_euclid(180.0);
            diff.min(180.0 - diff) < SAME_DIRECTION_DEG
        };
        match out.iter_mut().find(|v| same(v.direction_deg)) {
            Some(v) => {
                v.length_mm += length_mm;
                v.length_px += length_px;
            }
            None => out.push(DirectionVisibility {
                direction_deg,
                length_mm,
                length_px,
            }),
        }
    }
    out.sort_by(|a, b| b.length_mm.total_cmp(&a.length_mm));
    out
}

/// Whether a view sees at least two line directions with enough length each: at least
/// `min_length` (mm on the ground, px at 640 wide; the site's,
/// [`super::Site::min_line_length`]).
pub fn is_calibratable(
    visibility: &[DirectionVisibility],
    width_px: u32,
    (min_length_mm, min_length_px): (f64, f64),
) -> bool {
    let min_px = min_length_px * crate::geometry::resolution_scale(width_px);
    visibility
        .iter()
        .filter(|v| v.length_mm >= min_length_mm && v.length_px >= min_px)
        .count()
        >= 2
}
