//! Stage i, first half: sub-pixel measurements of the painted lines in the original frame.
//!
//! The bird's-eye stages find which line is which; this stage measures where they are. Each
//! painted line (and the centre circle, and each bar of the penalty marks once across each
//! arm) is sampled along its centre line; at each sample the
//! brightness profile across the projected stripe is read along the *image* normal of the
//! projected line (docs/pitfalls.md §2), the two edges of the stripe are located at the gradient
//! extremes with parabolic sub-pixel interpolation, and their midpoint is the measurement:
//! each edge alone is biased outward on thin far lines, the midpoint is not (§3).
//! Samples near junctions and goal posts are left out (§4), and the search window is
//! kept below half the image distance to the next parallel line (§5).

use crate::field::FieldModel;
use crate::geometry::{CameraView, Pixel, Point};
use image::GrayImage;
use nalgebra::{Point2, Vector2};

/// How the stripes are sampled and searched.
#[derive(Debug, Clone, Copy)]
pub struct MeasureParams {
    /// Distance between samples along a line in the image (px). 2 px, not wider: halving it
    /// from 4 px took the suite's rotation-only median from 0.028° to 0.020° (the fit's
    /// line-clustered covariance keeps σ honest for neighbouring samples sharing blur). The
    /// fine stage's early rounds use twice this.
    pub spacing_px: f64,
    /// Half-width of the search across a stripe, beyond its expected half width (px).
    pub window_px: f64,
    /// Samples closer than this to a junction or line end are left out (mm).
    pub junction_clearance_mm: f64,
    /// Samples closer than this to a goal post are left out (mm).
    pub post_clearance_mm: f64,
    /// Weakest accepted edge gradient (grey levels per px).
    pub min_gradient: f64,
    /// Samples this close to the image border are left out (px).
    pub border_px: f64,
    /// Farthest sampled ground from the camera (mm).
    pub max_distance_mm: f64,
}

impl Default for MeasureParams {
    fn default() -> Self {
        Self {
            spacing_px: 2.0,
            window_px: 6.0,
            junction_clearance_mm: 120.0,
            post_clearance_mm: 250.0,
            min_gradient: 6.0,
            border_px: 3.0,
            max_distance_mm: 7000.0,
        }
    }
}

/// Which painted shape a measurement belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Feature {
    /// A straight line, by index into [`FieldModel::lines`].
    Line(usize),
    /// The centre circle.
    Circle,
    /// A bar of a penalty mark, by index into [`FieldModel::marks`].
    Mark(usize),
}

/// A point of the model's centre line with where it was measured in the frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StripePoint {
    /// The shape it belongs to.
    pub feature: Feature,
    /// The model centre-line point it was sampled at (world ground, mm).
    pub ground: Point2<f64>,
    /// Unit ground direction of the centre line there.
    pub direction: Vector2<f64>,
    /// Half the painted width (mm): the measurement is the midpoint of the stripe's two
    /// edges, which under perspective is not the projection of the centre line.
    pub half_width_mm: f64,
    /// The measured stripe centre in the frame (px).
    pub pixel: Pixel,
    /// Weaker of the two edge gradients (grey levels per px).
    pub gradient: f64,
}

/// A frame as floats for bilinear reads.
pub struct FrameSampler {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

impl FrameSampler {
    /// Converts the frame once.
    pub fn new(frame: &GrayImage) -> Self {
        Self {
            width: frame.width() as usize,
            height: frame.height() as usize,
            data: frame.as_raw().iter().map(|&v| v as f32).collect(),
        }
    }

    /// Bilinear brightness at a pixel position; the caller keeps it inside.
    pub(crate) fn at(&self, x: f64, y: f64) -> f64 {
        let x = x.clamp(0.0, (self.width - 2) as f64);
        let y = y.clamp(0.0, (self.height - 2) as f64);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
        let i = y0 * self.width + x0;
        let d = &self.data;
        let top = d[i] * (1.0 - fx) + d[i + 1] * fx;
        let bottom = d[i + self.width] * (1.0 - fx) + d[i + self.width + 1] * fx;
        (top * (1.0 - fy) + bottom * fy) as f64
    }
}

/// A stretch of centre line to sample: `point(s)` for s in [from, to] (mm along it).
struct Stretch {
    feature: Feature,
    from: f64,
    to: f64,
}

/// Measures every visible painted line of the model in the frame, seen from `view`.
pub fn measure_stripes(
    frame: &FrameSampler,
    model: &FieldModel,
    view: &CameraView,
    params: &MeasureParams,
) -> Vec<StripePoint> {
    sample_model(model, view, params, |local, window| {
        find_stripe(frame, local, window, params.min_gradient)
    })
}

/// The same samples as [`measure_stripes`], placed exactly where `view` projects the model:
/// what a perfect measurement would give if `view` were true. Used to carry a pose over into
/// the fitted parameters.
pub fn model_points(
    model: &FieldModel,
    view: &CameraView,
    params: &MeasureParams,
) -> Vec<StripePoint> {
    sample_model(model, view, params, |_, _| Some((0.0, 0.0)))
}

/// Every stretch of the model sampled, each sample placed by `measure` (offset across the
/// stripe, gradient) or dropped.
fn sample_model(
    model: &FieldModel,
    view: &CameraView,
    params: &MeasureParams,
    measure: impl Fn(&Local, f64) -> Option<(f64, f64)> + Sync,
) -> Vec<StripePoint> {
    let stretches = stretches(model, params);
    // Every other stretch on each core (neighbouring stretches are alike in length); the
    // points come out in stretch order, as one core would give them.
    let halves = crate::pipeline::parallel::map(2, |half| {
        let mut out: Vec<(usize, Vec<StripePoint>)> = Vec::new();
        for (i, stretch) in stretches.iter().enumerate().skip(half).step_by(2) {
            let mut points = Vec::new();
            sample_stretch(model, view, params, stretch, &mut points, &measure);
            out.push((i, points));
        }
        out
    });
    let mut by_stretch: Vec<(usize, Vec<StripePoint>)> = halves.into_iter().flatten().collect();
    by_stretch.sort_by_key(|(i, _)| *i);
    by_stretch.into_iter().flat_map(|(_, p)| p).collect()
}

/// Ground point and unit direction of a feature's centre line at `s`.
fn centre_line(model: &FieldModel, feature: Feature, s: f64) -> (Point2<f64>, Vector2<f64>) {
    match feature {
        Feature::Line(i) => {
            let l = &model.lines[i];
            (l.start + l.direction() * s, l.direction())
        }
        Feature::Mark(i) => {
            let l = &model.marks[i];
            (l.start + l.direction() * s, l.direction())
        }
        Feature::Circle => {
            let c = model
                .circle
                .expect("circle stretches exist only with a circle");
            let a = s / c.radius_mm;
            (
                c.centre + Vector2::new(a.cos(), a.sin()) * c.radius_mm,
                Vector2::new(-a.sin(), a.cos()),
            )
        }
    }
}

/// Where both edges of a shape are visible, shrunk by the junction clearance.
fn stretches(model: &FieldModel, params: &MeasureParams) -> Vec<Stretch> {
    let mut out = Vec::new();
    let edges = model.straight_edges();
    for (i, _) in model.lines.iter().enumerate() {
        let sides: Vec<_> = edges.iter().filter(|e| e.line == i).collect();
        if sides.len() != 2 {
            continue;
        }
        // Both edges share the line's direction and start, so their stretch parameters agree.
        for &(a0, a1) in &sides[0].visible {
            for &(b0, b1) in &sides[1].visible {
                let (from, to) = (
                    a0.max(b0) + params.junction_clearance_mm,
                    a1.min(b1) - params.junction_clearance_mm,
                );
                if to > from {
                    out.push(Stretch {
                        feature: Feature::Line(i),
                        from,
                        to,
                    });
                }
            }
        }
    }
    // Each bar of a penalty mark, once across each arm beyond the crossing bar. The crossing
    // bar's paint covers half a width each side of the mark's centre, and a bar's paint
    // reaches half a width past its centre line's ends, so each arm runs from half a width
    // to half the centre line plus half a width from the centre; its middle lies half a
    // width plus a quarter of the centre line out.
    for (i, bar) in model.marks.iter().enumerate() {
        let (half, w) = (bar.length() / 2.0, bar.width_mm);
        if half < MIN_MARK_ARM_MM {
            continue;
        }
        for side in [-1.0, 1.0] {
            let s = half + side * (w / 2.0 + half / 2.0);
            out.push(Stretch {
                feature: Feature::Mark(i),
                from: s,
                to: s,
            });
        }
    }
    if let Some(c) = model.circle {
        // The circle is covered where straight lines cross it; sample the rest.
        let steps = 720;
        let mut open: Option<f64> = None;
        let half = c.width_mm / 2.0 + params.junction_clearance_mm;
        for k in 0..=steps {
            let s = k as f64 / steps as f64 * std::f64::consts::TAU * c.radius_mm;
            let (g, _) = centre_line(model, Feature::Circle, s);
            let clear = model.lines.iter().all(|l| {
                let rel = g - l.start;
                let along = rel.dot(&l.direction());
                along < -half || along > l.length() + half || rel.dot(&l.normal()).abs() > half
            });
            match (clear, open) {
                (true, None) => open = Some(s),
                (false, Some(from)) => {
                    out.push(Stretch {
                        feature: Feature::Circle,
                        from,
                        to: s,
                    });
                    open = None;
                }
                _ => {}
            }
        }
        if let Some(from) = open {
            out.push(Stretch {
                feature: Feature::Circle,
                from,
                to: std::f64::consts::TAU * c.radius_mm,
            });
        }
    }
    out
}

/// Penalty-mark arms shorter than this (mm) are not measured: the profile across them would
/// read the crossing bar.
const MIN_MARK_ARM_MM: f64 = 15.0;

/// Samples one stretch at about `spacing_px` in the image.
fn sample_stretch(
    model: &FieldModel,
    view: &CameraView,
    params: &MeasureParams,
    stretch: &Stretch,
    out: &mut Vec<StripePoint>,
    measure: impl Fn(&Local, f64) -> Option<(f64, f64)>,
) {
    let centre = view.centre();
    let width_mm = model.dimensions.line_width_mm;
    let mut s = stretch.from;
    while s <= stretch.to {
        let (g, dir) = centre_line(model, stretch.feature, s);
        let step = match local_geometry(view, g, dir, width_mm) {
            Some(local) => {
                let near =
                    (g - Point2::new(centre.x(), centre.y())).norm() <= params.max_distance_mm;
                let clear = model
                    .posts
                    .iter()
                    .all(|p| (p.centre - g).norm() > params.post_clearance_mm);
                if near
                    && clear
                    && view.intrinsics.contains(
                        &local.pixel,
                        params.border_px + params.window_px + local.width_px,
                    )
                {
                    let window = params.window_px.min(
                        0.45 * neighbour_spacing_px(model, view, stretch.feature, g, &local)
                            - local.width_px / 2.0,
                    );
                    if window >= 1.0 {
                        if let Some((offset, gradient)) = measure(&local, window) {
                            out.push(StripePoint {
                                feature: stretch.feature,
                                ground: g,
                                direction: dir,
                                half_width_mm: width_mm / 2.0,
                                pixel: local.pixel + local.normal * offset,
                                gradient,
                            });
                        }
                    }
                }
                (params.spacing_px / local.px_per_mm).clamp(10.0, 400.0)
            }
            None => 100.0,
        };
        s += step;
    }
}

/// The projected stripe around one sample.
pub(crate) struct Local {
    /// The projected centre-line point (px).
    pub pixel: Pixel,
    /// Unit image normal of the projected centre line.
    pub normal: Vector2<f64>,
    /// Expected stripe width across the normal (px).
    pub width_px: f64,
    /// Image length per ground mm along the line.
    pub px_per_mm: f64,
}

/// Tangent offset used to find the image direction of a projected line (mm).
const TANGENT_MM: f64 = 10.0;

pub(crate) fn local_geometry(
    view: &CameraView,
    g: Point2<f64>,
    dir: Vector2<f64>,
    width_mm: f64,
) -> Option<Local> {
    let p = |q: Point2<f64>| view.project(&Point::new(q.x, q.y, 0.0));
    let pixel = p(g)?;
    let ahead = p(g + dir * TANGENT_MM)?;
    let behind = p(g - dir * TANGENT_MM)?;
    let t = ahead - behind;
    let len = t.norm();
    if len < 1e-6 {
        return None;
    }
    let tangent = t / len;
    let normal = Vector2::new(-tangent.y, tangent.x);
    let across = Vector2::new(-dir.y, dir.x) * (width_mm / 2.0);
    let width_px = (p(g + across)? - p(g - across)?).dot(&normal).abs();
    Some(Local {
        pixel,
        normal,
        width_px,
        px_per_mm: len / (2.0 * TANGENT_MM),
    })
}

/// Image distance along the normal to the nearest other painted line running alongside (px).
pub(crate) fn neighbour_spacing_px(
    model: &FieldModel,
    view: &CameraView,
    own: Feature,
    g: Point2<f64>,
    local: &Local,
) -> f64 {
    let mut best = f64::INFINITY;
    for (i, l) in model.lines.iter().enumerate() {
        if own == Feature::Line(i) {
            continue;
        }
        let rel = g - l.start;
        let along = rel.dot(&l.direction());
        if along < 0.0 || along > l.length() {
            continue;
        }
        let foot = l.start + l.direction() * along;
        if let Some(q) = view.project(&Point::new(foot.x, foot.y, 0.0)) {
            let d = (q - local.pixel).dot(&local.normal).abs();
            // Only lines that cross the search line nearby matter, not ones far along it.
            if (q - local.pixel).norm() < 3.0 * d.max(1.0) + 10.0 {
                best = best.min(d);
            }
        }
    }
    best
}

/// Profile step across the stripe (px).
const PROFILE_STEP_PX: f64 = 0.5;

/// Finds the stripe along the normal: a rising edge then a falling edge about one stripe
/// width apart; returns the midpoint's offset from the projected centre (px) and the weaker
/// edge gradient.
fn find_stripe(
    frame: &FrameSampler,
    local: &Local,
    window: f64,
    min_gradient: f64,
) -> Option<(f64, f64)> {
    let reach = window + local.width_px / 2.0 + 2.0;
    let n = (2.0 * reach / PROFILE_STEP_PX).ceil() as usize + 1;
    let offset = |k: usize| -reach + k as f64 * PROFILE_STEP_PX;
    let profile: Vec<f64> = (0..n)
        .map(|k| {
            let q = local.pixel + local.normal * offset(k);
            frame.at(q.x, q.y)
        })
        .collect();
    // Gradient over one pixel (two profile steps).
    let grad: Vec<f64> = (0..n)
        .map(|k| {
            if k == 0 || k + 1 >= n {
                0.0
            } else {
                profile[k + 1] - profile[k - 1]
            }
        })
        .collect();
    let peaks = |sign: f64| -> Vec<(usize, f64)> {
        (1..n - 1)
            .filter(|&k| {
                let g = sign * grad[k];
                g >= min_gradient && g >= sign * grad[k - 1] && g > sign * grad[k + 1]
            })
            .map(|k| (k, sign * grad[k]))
            .collect()
    };
    let (rising, falling) = (peaks(1.0), peaks(-1.0));
    let (lo, hi) = (0.3 * local.width_px - 1.0, 2.0 * local.width_px + 2.5);
    let mut best: Option<(f64, f64, f64)> = None;
    for &(i, gi) in &rising {
        for &(j, gj) in &falling {
            let sep = (j as f64 - i as f64) * PROFILE_STEP_PX;
            if sep <= 0.0 || sep < lo || sep > hi {
                continue;
            }
            let mid = (refine_peak(&grad, i) + refine_peak(&grad, j)) / 2.0;
            let centre = offset(0) + mid * PROFILE_STEP_PX;
            if centre.abs() > window {
                continue;
            }
            let strength = gi.min(gj);
            if best.is_none_or(|b| strength > b.1) {
                best = Some((centre, strength, sep));
            }
        }
    }
    best.map(|(c, s, _)| (c, s / (2.0 * PROFILE_STEP_PX)))
}

/// Sub-sample position of an extremum by a parabola through three samples.
fn refine_peak(v: &[f64], k: usize) -> f64 {
    let (a, b, c) = (v[k - 1], v[k], v[k + 1]);
    let denom = a - 2.0 * b + c;
    if denom.abs() < 1e-12 {
        k as f64
    } else {
        k as f64 + (0.5 * (a - c) / denom).clamp(-0.5, 0.5)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::FieldDimensions;
    use crate::geometry::{Intrinsics, PoseRecord};
    use crate::sim::{render_field, Materials};

    /// The penalty mark's bars are measured on both arms beyond the crossing bar, and each
    /// measurement sits where the true pose draws that bar (rendered truth, clean frame).
    #[test]
    fn penalty_mark_arms_are_measured_where_the_mark_lies() {
        let model = FieldModel::new(FieldDimensions::preset("spl2020").unwrap());
        let intrinsics = Intrinsics::nao_v6_upper(640, 480);
        // 1.5 m in front of the own penalty mark, looking at it.
        let mark_x = model.marks[0].start.x.max(model.marks[0].end.x);
        let pose = PoseRecord {
            x_mm: mark_x.signum() * (mark_x.abs() - 1500.0),
            y_mm: 0.0,
            z_mm: 505.0,
            yaw_deg: if mark_x < 0.0 { 180.0 } else { 0.0 },
            pitch_deg: 20.0,
            roll_deg: 0.0,
        }
        .to_isometry();
        let view = CameraView::new(intrinsics, pose);
        let frame = render_field(&model, &view, &Materials::default());
        let params = MeasureParams {
            window_px: 3.0,
            ..MeasureParams::default()
        };
        let points = measure_stripes(&FrameSampler::new(&frame), &model, &view, &params);
        let on_mark: Vec<_> = points
            .iter()
            .filter(|p| matches!(p.feature, Feature::Mark(0) | Feature::Mark(1)))
            .collect();
        assert_eq!(on_mark.len(), 4, "two arms of two bars: {on_mark:?}");
        for p in on_mark {
            let r = crate::calibration::fit::residual(&view, p);
            assert!(r.abs() < 0.3, "{:?} measured {r:.3} px off", p.feature);
        }
    }
}
