//! Stage 0, before the thesis' inner pipeline (our addition): a rough alignment of the whole
//! field model to the frame's edges, so that the first bird's-eye view is already nearly
//! true. The thesis warps with the nominal pose; with that pose a few degrees off, far lines
//! land far from where they lie or beyond the view, and no search in the bird's-eye view
//! can find them. Here every hypothesis is judged in the frame itself, where far and near
//! lines are equally sharp.
//!
//! 1. Edges of the frame (stage b's Canny, without the bird's-eye specifics), sorted into
//!    four bins by gradient orientation, and one distance transform per bin (oriented
//!    chamfer matching: an edge only supports model edges running the same way).
//! 2. Model edge points (about [`AlignParams::sample_spacing_px`] apart in the frame) that
//!    the nominal pose sees, with the orientation bin of their image normal: the straight
//!    edges and the centre circle's rims, which alone fix the turn along lines of one
//!    direction.
//! 3. A grid over yaw, pitch and roll around the nominal pose, scored by the root mean
//!    capped squared distance; then the best few refined by a pattern search, all of them
//!    ranked in the result ([`AlignSearch`] refines more later, without redoing 1-3).

use super::edges::{detect_edges, EdgeParams};
use crate::field::FieldModel;
use crate::geometry::{Camera, CameraView, EulerZyx, Isometry, Point, World};
use image::GrayImage;
use nalgebra::{Point2, Vector2};

mod chamfer;

/// How the alignment searches.
#[derive(Debug, Clone, Copy)]
pub struct AlignParams {
    /// Half-width of the search around the nominal pose, each angle (deg).
    pub range_deg: f64,
    /// Coarse grid steps for yaw, pitch, roll (deg).
    pub coarse_step_deg: [f64; 3],
    /// Smallest steps of the pattern search around the best coarse candidates (deg).
    pub fine_step_deg: [f64; 3],
    /// Coarse candidates refined (at most [`MAX_CANDIDATES`]).
    pub candidates: usize,
    /// Distances beyond this count as this (px at 640 px width).
    pub cap_px: f64,
    /// Spacing of the model points along their lines in the frame (px at 640 px width).
    pub sample_spacing_px: f64,
    /// Model points farther than this from the camera are left out (mm): far lines are
    /// faint and crowd the frame.
    pub max_depth_mm: f64,
}

impl Default for AlignParams {
    fn default() -> Self {
        Self {
            range_deg: 5.5,
            coarse_step_deg: [2.0, 1.0, 2.0],
            fine_step_deg: [0.1, 0.05, 0.1],
            candidates: 4,
            cap_px: 10.0,
            sample_spacing_px: 8.0,
            max_depth_mm: 6000.0,
        }
    }
}

/// The rough alignment.
#[derive(Debug, Clone, Copy)]
pub struct Alignment {
    /// The camera pose that lays the model best onto the frame's edges.
    pub pose: Isometry<World, Camera>,
    /// Its score: root mean capped squared distance of the model points (px).
    pub score_px: f64,
    /// Model points scored.
    pub points: usize,
    /// The refined candidates with their scores, best first (the first is `pose`; at most
    /// [`MAX_CANDIDATES`]): shadow and sun edges, people's legs and boards can make a wrong
    /// pose score best.
    pub ranked: [Option<(f64, Isometry<World, Camera>)>; MAX_CANDIDATES],
}

/// Most refined candidates an alignment keeps.
pub const MAX_CANDIDATES: usize = 8;

/// Orientation bins of edges and model normals.
const BINS: usize = 4;

/// One distance field per orientation bin, on a grid `factor` frame pixels apart: a rough
/// alignment needs no finer, and the transforms cost a quarter or less.
struct OrientedDistances {
    width: usize,
    height: usize,
    factor: usize,
    fields: Vec<Vec<f32>>,
}

impl OrientedDistances {
    /// Distance (frame px) from a frame pixel to the nearest edge of the bin.
    fn at(&self, bin: usize, p: &Point2<f64>) -> Option<f32> {
        let f = self.factor as f64;
        // Truncation is the floor here: negative coordinates are out before it.
        if !(p.x >= 0.0 && p.y >= 0.0) {
            return None;
        }
        let (x, y) = ((p.x / f) as usize, (p.y / f) as usize);
        if x >= self.width || y >= self.height {
            return None;
        }
        Some(self.fields[bin][y * self.width + x] * self.factor as f32)
    }
}

/// Widest frame the alignment works on (px); wider frames are binned to it.
const ALIGN_WIDTH_PX: u32 = 640;

/// Frame width that the distance fields are reduced to (px).
const FIELD_WIDTH_PX: u32 = 320;

fn bin_of(normal: &Vector2<f64>) -> usize {
    let a = normal.y.atan2(normal.x).rem_euclid(std::f64::consts::PI);
    ((a / std::f64::consts::PI * BINS as f64).round() as usize) % BINS
}

fn oriented_distances(frame: &GrayImage) -> opencv::Result<OrientedDistances> {
    let (w, h) = frame.dimensions();
    let valid = GrayImage::from_pixel(w, h, image::Luma([255]));
    // Far lines are faint beside boards and walls: a lower threshold than the bird's-eye
    // stage, since the orientation bins keep most clutter edges from supporting the model;
    // but above the noise (the default floor), which in a dark hall would otherwise cover
    // the carpet in edges that support every pose alike.
    let params = EdgeParams {
        tophat_width_mm: 0.0,
        min_component_mm: 20.0,
        min_paint_px: 0,
        high_sigmas: 0.3,
        ..EdgeParams::default()
    };
    let edges = detect_edges(frame, &valid, 1.0, &params)?;
    // Zero on edge pixels of a bin (or a neighbouring one), so the transform measures to them.
    let factor = (w / FIELD_WIDTH_PX).max(1) as usize;
    let (fw, fh) = (w as usize / factor, h as usize / factor);
    let mut masks = vec![vec![255u8; fw * fh]; BINS];
    let on = edges.image.as_raw();
    for y in 0..fh * factor {
        let row = y * w as usize;
        for x in 0..fw * factor {
            if on[row + x] == 0 {
                continue;
            }
            let g = edges.gradient_rad[row + x] as f64;
            let b = bin_of(&Vector2::new(g.cos(), g.sin()));
            let cell = (y / factor) * fw + x / factor;
            for m in [b, (b + 1) % BINS, (b + BINS - 1) % BINS] {
                masks[m][cell] = 0;
            }
        }
    }
    let fields = super::parallel::map(BINS, |b| chamfer::distance_transform(&masks[b], fw, fh));
    Ok(OrientedDistances {
        width: fw,
        height: fh,
        factor,
        fields,
    })
}

/// A model edge point with the orientation bin of its image normal.
#[derive(Clone, Copy)]
struct Sample {
    ground: Point2<f64>,
    bin: usize,
}

fn samples(model: &FieldModel, view: &CameraView, params: &AlignParams) -> Vec<Sample> {
    let mut out = Vec::new();
    let spacing_px = params.sample_spacing_px * view.intrinsics.resolution_scale();
    let mut walk = Walk {
        view,
        params,
        spacing_px,
        out: &mut out,
    };
    for edge in model.straight_edges() {
        for &(s0, s1) in &edge.visible {
            walk.along(s0, s1, |s| (edge.at(s), edge.direction), |_| true);
        }
    }
    // The centre circle's two rims, where green lies beyond them (else it is no edge).
    if let Some(c) = model.circle {
        for side in [-1.0, 1.0] {
            let r = c.radius_mm + side * c.width_mm / 2.0;
            let at = |s: f64| {
                let radial = Vector2::new((s / r).cos(), (s / r).sin());
                (c.centre + radial * r, Vector2::new(-radial.y, radial.x))
            };
            let beyond_is_green = |g: &Point2<f64>| {
                let outward = (g - c.centre).normalize() * side;
                !model.is_painted(&(g + outward * 10.0))
            };
            walk.along(0.0, std::f64::consts::TAU * r, at, beyond_is_green);
        }
    }
    out
}

/// Model edge points taken along a ground curve about `spacing_px` apart in the frame.
struct Walk<'a> {
    view: &'a CameraView,
    params: &'a AlignParams,
    spacing_px: f64,
    out: &'a mut Vec<Sample>,
}

impl Walk<'_> {
    /// Samples the curve `at(s)` (ground point, unit direction) for arc length s in
    /// [from, to], keeping points in view, within reach and passing `keep`.
    fn along(
        &mut self,
        from: f64,
        to: f64,
        at: impl Fn(f64) -> (Point2<f64>, Vector2<f64>),
        keep: impl Fn(&Point2<f64>) -> bool,
    ) {
        let view = self.view;
        let project = |g: &Point2<f64>| view.project(&Point::new(g.x, g.y, 0.0));
        let mut s = from;
        while s <= to {
            let (g, direction) = at(s);
            let (Some(p), Some(q)) = (project(&g), project(&(g + direction * 20.0))) else {
                s += 200.0;
                continue;
            };
            let t = q - p;
            // Step so that samples lie about `spacing_px` apart in the frame.
            s += (self.spacing_px / (t.norm() / 20.0).max(1e-3)).clamp(20.0, 500.0);
            let depth = view.to_cv(&Point::new(g.x, g.y, 0.0)).z;
            if depth > self.params.max_depth_mm || !view.intrinsics.contains(&p, 0.0) || !keep(&g) {
                continue;
            }
            self.out.push(Sample {
                ground: g,
                bin: bin_of(&Vector2::new(-t.y, t.x)),
            });
        }
    }
}

fn score(d: &OrientedDistances, view: &CameraView, samples: &[Sample], cap: f64) -> f64 {
    // Through the ground homography: the same projection as `CameraView::project` for ground
    // points, several times cheaper in this innermost loop.
    let h = view.ground_homography();
    let k = &view.intrinsics;
    let distorted = k.has_distortion();
    let mut sum = 0.0;
    for s in samples {
        let v = h * nalgebra::Vector3::new(s.ground.x, s.ground.y, 1.0);
        let dist = if v.z > 1e-9 {
            let mut n = Vector2::new(v.x / v.z, v.y / v.z);
            if distorted {
                n = k.distort(n);
            }
            d.at(s.bin, &Point2::new(k.fx * n.x + k.cx, k.fy * n.y + k.cy))
                .map_or(cap, |x| (x as f64).min(cap))
        } else {
            cap
        };
        sum += dist * dist;
    }
    (sum / samples.len().max(1) as f64).sqrt()
}

/// Halves a frame with the triangle filter (taps 1, 3, 3, 1 over 8 along each axis, edges
/// clamped): the NAO's 1280×960 frames to 640×480 in one separable pass, the same filter a
/// general resampler applies at this ratio, at a tenth of its cost.
fn halve(frame: &GrayImage) -> GrayImage {
    let (sw, sh) = (frame.width() as usize, frame.height() as usize);
    let (w, h) = (sw / 2, sh / 2);
    let src = frame.as_raw();
    const TAPS: [u32; 4] = [1, 3, 3, 1];
    let clamp = |i: isize, n: usize| i.clamp(0, n as isize - 1) as usize;
    // Rows first: every source row halved horizontally (weights sum to 8).
    let mut rows = vec![0u32; w * sh];
    for y in 0..sh {
        let line = &src[y * sw..(y + 1) * sw];
        for x in 0..w {
            let mut sum = 0;
            for (k, t) in TAPS.iter().enumerate() {
                sum += t * u32::from(line[clamp(2 * x as isize - 1 + k as isize, sw)]);
            }
            rows[y * w + x] = sum;
        }
    }
    let mut out = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut sum = 0;
            for (k, t) in TAPS.iter().enumerate() {
                sum += t * rows[clamp(2 * y as isize - 1 + k as isize, sh) * w + x];
            }
            out[y * w + x] = ((sum + 32) / 64) as u8;
        }
    }
    GrayImage::from_raw(w as u32, h as u32, out).expect("w·h bytes")
}

/// Lays the model onto the frame around `nominal`, refining `params.candidates` candidates;
/// `None` when the nominal pose sees too little of the model to judge.
pub fn align(
    frame: &GrayImage,
    model: &FieldModel,
    view: &CameraView,
    params: &AlignParams,
) -> opencv::Result<Option<Alignment>> {
    Ok(AlignSearch::new(frame, model, view, params)?
        .and_then(|search| search.alignment(&search.refine(0..params.candidates))))
}

/// A prepared alignment: the frame's oriented distances, the model points and the coarse
/// grid's distinct candidates, best first. Refining more of them later costs only their
/// pattern searches (a wider search where the line passes are unsure).
pub struct AlignSearch {
    distances: OrientedDistances,
    samples: Vec<Sample>,
    /// The view at the alignment's resolution (frames wider than 640 px are binned).
    view: CameraView,
    cap_px: f64,
    coarse_step_deg: [f64; 3],
    fine_step_deg: [f64; 3],
    /// Distinct coarse candidates, best first, at most [`MAX_CANDIDATES`].
    coarse: Vec<[f64; 3]>,
}

/// A refined candidate: its score (px) and its angles from the nominal pose (deg).
pub type Candidate = (f64, [f64; 3]);

impl AlignSearch {
    /// Detects the edges, samples the model and scores the coarse grid; `None` when the
    /// nominal pose sees too little of the model.
    pub fn new(
        frame: &GrayImage,
        model: &FieldModel,
        view: &CameraView,
        params: &AlignParams,
    ) -> opencv::Result<Option<Self>> {
        // Frames wider than 640 px are binned to 640 first: a rough alignment gains nothing
        // from more pixels, and the edge thresholds and blur were chosen at that scale.
        if view.intrinsics.width > ALIGN_WIDTH_PX {
            let (w, h) = (
                ALIGN_WIDTH_PX,
                view.intrinsics.height * ALIGN_WIDTH_PX / view.intrinsics.width,
            );
            let small = if frame.width() == 2 * w && frame.height() == 2 * h {
                halve(frame)
            } else {
                image::imageops::resize(frame, w, h, image::imageops::FilterType::Triangle)
            };
            let small_view = CameraView::new(view.intrinsics.scaled(w, h), view.world_from_camera);
            return Self::new(&small, model, &small_view, params);
        }
        let distances = oriented_distances(frame)?;
        let samples = samples(model, view, params);
        if samples.len() < MIN_SAMPLES {
            return Ok(None);
        }
        let scale = view.intrinsics.resolution_scale();
        let mut search = Self {
            distances,
            samples,
            view: *view,
            cap_px: params.cap_px * scale,
            coarse_step_deg: params.coarse_step_deg,
            fine_step_deg: params.fine_step_deg,
            coarse: Vec::new(),
        };
        // 1. Coarse grid on every COARSE_SUBSAMPLE-th point with a wide cap, so that a
        //    hypothesis a grid step off still scores near its true worth.
        let coarse_samples: Vec<Sample> = search
            .samples
            .iter()
            .step_by(COARSE_SUBSAMPLE)
            .copied()
            .collect();
        let coarse_cap = COARSE_CAP_FACTOR * search.cap_px;
        let [sy, sp, sr] = params.coarse_step_deg;
        let n = |s: f64| (params.range_deg / s).round() as i32;
        let (ny, np, nr) = (n(sy), n(sp), n(sr));
        let mut grid: Vec<Candidate> = super::parallel::map((2 * ny + 1) as usize, |i| {
            let i = i as i32 - ny;
            let mut row = Vec::new();
            for j in -np..=np {
                for k in -nr..=nr {
                    let e = [i as f64 * sy, j as f64 * sp, k as f64 * sr];
                    row.push((search.score_at(e, &coarse_samples, coarse_cap), e));
                }
            }
            row
        })
        .concat();
        grid.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Distinct: more than a grid step apart in some angle.
        for (_, e) in grid {
            if search.coarse.len() >= MAX_CANDIDATES {
                break;
            }
            let near = |t: &[f64; 3]| {
                (0..3).all(|k| (t[k] - e[k]).abs() <= params.coarse_step_deg[k] * 1.01)
            };
            if !search.coarse.iter().any(near) {
                search.coarse.push(e);
            }
        }
        Ok(Some(search))
    }

    /// The camera pose at angles `e` (deg) from the nominal pose.
    fn pose_at(&self, e: [f64; 3]) -> Isometry<World, Camera> {
        self.view.world_from_camera
            * Isometry::rotation(EulerZyx::from_degrees(e[0], e[1], e[2]).rotation())
    }

    fn score_at(&self, e: [f64; 3], samples: &[Sample], cap: f64) -> f64 {
        score(
            &self.distances,
            &CameraView::new(self.view.intrinsics, self.pose_at(e)),
            samples,
            cap,
        )
    }

    /// 2. Pattern search on all points from the coarse candidates `range` (best first).
    pub fn refine(&self, range: std::ops::Range<usize>) -> Vec<Candidate> {
        let taken =
            &self.coarse[range.start.min(self.coarse.len())..range.end.min(self.coarse.len())];
        let searched = super::parallel::map(taken.len(), |c| {
            let e = taken[c];
            let (mut x, mut fx) = (e, self.score_at(e, &self.samples, self.cap_px));
            let mut step = self.coarse_step_deg.map(|s| s / 2.0);
            while step[0] >= self.fine_step_deg[0] {
                let mut moved = false;
                for k in 0..3 {
                    for sign in [-1.0, 1.0] {
                        let mut y = x;
                        y[k] += sign * step[k];
                        let fy = self.score_at(y, &self.samples, self.cap_px);
                        if fy < fx {
                            (x, fx, moved) = (y, fy, true);
                        }
                    }
                }
                if !moved {
                    step = step.map(|s| s / 2.0);
                }
            }
            (fx, x)
        });
        for &(fx, x) in &searched {
            tracing::debug!(
                score_px = fx,
                yaw = x[0],
                pitch = x[1],
                roll = x[2],
                "alignment candidate"
            );
        }
        searched
    }

    /// The alignment the refined candidates give: the best, with all of them ranked.
    pub fn alignment(&self, refined: &[Candidate]) -> Option<Alignment> {
        let mut sorted = refined.to_vec();
        sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
        let &(score_px, e) = sorted.first()?;
        let mut ranked = [None; MAX_CANDIDATES];
        for (slot, (fx, x)) in ranked.iter_mut().zip(sorted) {
            *slot = Some((fx, self.pose_at(x)));
        }
        Some(Alignment {
            pose: self.pose_at(e),
            score_px,
            points: self.samples.len(),
            ranked,
        })
    }
}

/// The frame with the model's edge samples where the nominal pose (red) and the alignment
/// (coloured by orientation bin) put them, for review on a laptop.
pub fn draw_alignment(
    frame: &GrayImage,
    model: &FieldModel,
    nominal: &CameraView,
    aligned: Option<&Alignment>,
    params: &AlignParams,
) -> image::RgbImage {
    let mut img = crate::debug::to_rgb(frame);
    let scale = frame.width() as f64 / nominal.intrinsics.width as f64;
    let ground = samples(model, nominal, params);
    let mut dot = |view: &CameraView, s: &Sample, colour: [u8; 3]| {
        if let Some(p) = view.project(&Point::new(s.ground.x, s.ground.y, 0.0)) {
            crate::debug::draw_dot(&mut img, (p.x * scale, p.y * scale), 1, colour);
        }
    };
    for s in &ground {
        dot(nominal, s, [230, 40, 40]);
    }
    if let Some(a) = aligned {
        let view = CameraView::new(nominal.intrinsics, a.pose);
        for s in &ground {
            let hue = s.bin as f64 / BINS as f64;
            let c =
                |k: f64| ((((hue + k) * std::f64::consts::TAU).cos() * 0.5 + 0.5) * 255.0) as u8;
            dot(&view, s, [c(0.0), c(1.0 / 3.0), c(2.0 / 3.0)]);
        }
    }
    img
}

/// The coarse grid scores every this-many-th model point.
const COARSE_SUBSAMPLE: usize = 3;
/// The coarse grid's cap, as a multiple of [`AlignParams::cap_px`].
const COARSE_CAP_FACTOR: f64 = 2.5;

/// Fewest model points in view for the alignment to mean anything.
const MIN_SAMPLES: usize = 20;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::FieldDimensions;
    use crate::geometry::{Intrinsics, PoseRecord};

    /// Both rims of the centre circle are sampled in view, on the rims, and never where the
    /// halfway line's paint lies beyond a rim (no edge there).
    #[test]
    fn circle_rims_are_sampled_where_green_lies_beyond_them() {
        let model = FieldModel::new(FieldDimensions::preset("spl2020").unwrap());
        let c = model.circle.unwrap();
        let pose = PoseRecord {
            x_mm: -2200.0,
            y_mm: 0.0,
            z_mm: 500.0,
            yaw_deg: 0.0,
            pitch_deg: 18.0,
            roll_deg: 0.0,
        };
        let view = CameraView::new(Intrinsics::nao_v6_upper(640, 480), pose.to_isometry());
        let radius = |s: &Sample| (s.ground - c.centre).norm();
        // The rims' samples: those off every straight line's edges.
        let out: Vec<Sample> = samples(&model, &view, &AlignParams::default())
            .into_iter()
            .filter(|s| {
                ((s.ground - c.centre).norm() - c.radius_mm).abs() <= c.width_mm / 2.0 + 1e-6
            })
            .collect();
        let inner = out.iter().filter(|s| radius(s) < c.radius_mm).count();
        let outer = out.len() - inner;
        assert!(inner > 20 && outer > 20, "inner {inner}, outer {outer}");
        let halfway = model.dimensions.line_width_mm / 2.0;
        for s in &out {
            assert!(
                (radius(s) - c.radius_mm).abs() - c.width_mm / 2.0 < 1e-6,
                "off the rims: {:?}",
                s.ground
            );
            assert!(
                s.ground.x.abs() > halfway,
                "on the halfway line: {:?}",
                s.ground
            );
        }
    }

    /// The fast halving is the triangle resampling of the image crate, to a grey level.
    #[test]
    fn halving_matches_the_triangle_filter() {
        let mut state = 12345u32;
        let frame = GrayImage::from_fn(64, 48, |x, y| {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            let noise = (state >> 24) as i32 - 128;
            let ramp = (x * 3 + y * 2) as i32;
            image::Luma([(ramp + noise / 4).clamp(0, 255) as u8])
        });
        let fast = halve(&frame);
        let slow = image::imageops::resize(&frame, 32, 24, image::imageops::FilterType::Triangle);
        // The first and last row and column: the resampler's border normalisation differs.
        for y in 1..23 {
            for x in 1..31 {
                let (a, b) = (fast.get_pixel(x, y)[0], slow.get_pixel(x, y)[0]);
                assert!(a.abs_diff(b) <= 1, "({x}, {y}): {a} vs {b}");
            }
        }
    }
}
