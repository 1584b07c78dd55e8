//! Stage f: which model edge each detected line is. The thesis sorts a fixed set of eight
//! penalty-area lines by ρ; we instead project the whole field model with candidate poses
//! around the current one and keep the assignment that fits best, so any view of any field
//! works, and nobody is asked when more lines survive than the model explains.
//!
//! 1. Coarse search: a grid of rotations around the current pose; each candidate projects
//!    the model edges into the bird's-eye view and scores the detected lines against them.
//! 2. The best few candidates are refined: assign, then a damped Gauss-Newton step on the
//!    camera rotation and a ground shift, with shrinking acceptance distances.
//! 3. The candidate with the lowest final score gives the assignment, one edge per line.

use super::detected::DetectedLine;
use super::warp::BirdsEye;
use crate::field::ModelEdge;
use crate::geometry::{Camera, CameraView, EulerZyx, Isometry, World};
use nalgebra::{DMatrix, DVector, Matrix3, Point2, UnitQuaternion, Vector2, Vector3};

/// How widely and finely the matching searches.
#[derive(Debug, Clone, Copy)]
pub struct MatchParams {
    /// Half-width of the rotation search around the current pose, each angle (deg).
    pub rotation_range_deg: f64,
    /// Grid step of the coarse search for yaw, pitch and roll (deg).
    pub grid_step_deg: [f64; 3],
    /// Largest angle between a detected line and a model edge it may be (deg).
    pub max_angle_deg: f64,
    /// Distance beyond which a line counts as unexplained in the score (bird's-eye px).
    pub cost_cap_px: f64,
    /// Acceptance distances of the refinement rounds, shrinking (bird's-eye px).
    pub accept_px: [f64; 3],
    /// Fraction of a detected line that must overlap the model edge's visible stretch.
    pub min_overlap: f64,
    /// Candidates refined after the coarse search.
    pub refine_candidates: usize,
    /// Prior 1σ of the rotation correction in the refinement (deg).
    pub rotation_prior_deg: f64,
    /// Prior 1σ of the ground shift in the refinement (mm).
    pub shift_prior_mm: f64,
}

impl Default for MatchParams {
    fn default() -> Self {
        Self {
            rotation_range_deg: 5.5,
            grid_step_deg: [1.0, 0.5, 1.0],
            max_angle_deg: 10.0,
            cost_cap_px: 15.0,
            accept_px: [12.0, 6.0, 3.0],
            min_overlap: 0.3,
            refine_candidates: 6,
            rotation_prior_deg: 6.0,
            shift_prior_mm: 150.0,
        }
    }
}

/// One detected line taken to be one model edge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineMatch {
    /// Index into the detected lines.
    pub detected: usize,
    /// Index into the model edges.
    pub edge: usize,
    /// Mean distance of the detected segment's ends from the projected edge (bird's-eye px).
    pub distance_px: f64,
}

/// The chosen assignment and the pose that explains it.
#[derive(Debug, Clone)]
pub struct Matching {
    /// The camera pose under which the model fits the lines best.
    pub pose: Isometry<World, Camera>,
    /// Matched lines.
    pub matches: Vec<LineMatch>,
    /// Detected lines the model does not explain (logged, left out).
    pub unexplained: Vec<usize>,
    /// Length-weighted mean capped distance of all detected lines (px): lower fits better.
    pub score_px: f64,
    /// Candidate poses scored.
    pub candidates: usize,
}

/// Why no assignment could be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MatchError {
    /// Too few lines to match.
    #[error("only {found} field-line edges found, at least {required} needed to match the field")]
    TooFewLines {
        /// Lines given.
        found: usize,
        /// Lines needed.
        required: usize,
    },
    /// No model edge is in view.
    #[error("no field line of the model is in view of the nominal pose")]
    NoModelInView,
    /// Lines were found but none matches.
    #[error("no detected line matches the field model within {max_px:.0} px")]
    NoMatch {
        /// The acceptance distance.
        max_px: f64,
    },
}

/// A model edge's visible stretch mapped into the bird's-eye view under a candidate pose.
#[derive(Debug, Clone, Copy)]
pub struct ProjectedEdge {
    /// Index into the model edges.
    pub edge: usize,
    /// Ends of the stretch on the ground (world, mm).
    pub ground: [Point2<f64>; 2],
    /// The same ends in bird's-eye px.
    pub px: [Point2<f64>; 2],
    /// Unit normal in bird's-eye px pointing from the edge toward its paint.
    pub paint_side: Vector2<f64>,
}

/// Nearest depth at which model ground is considered visible (mm).
const NEAR_DEPTH_MM: f64 = 150.0;
/// How far into the paint the side of an edge is probed, in the model (mm).
const PAINT_PROBE_MM: f64 = 20.0;
/// A detected line with the side its paint is on.
#[derive(Debug, Clone, Copy)]
struct SidedLine {
    line: DetectedLine,
    /// Unit normal toward the paint: an edge has white on one side only, so this tells the
    /// two edges of one painted line apart.
    bright_side: Option<Vector2<f64>>,
}

fn sided(line: &DetectedLine) -> SidedLine {
    let n = line.polar.normal();
    SidedLine {
        line: *line,
        bright_side: Some(if line.paint_toward_normal { n } else { -n }),
    }
}

/// Matches detected lines to the model edges around the bird's-eye view's pose.
pub fn match_lines(
    lines: &[DetectedLine],
    birds_eye: &BirdsEye,
    edges: &[ModelEdge],
    params: &MatchParams,
) -> Result<Matching, MatchError> {
    if lines.len() < 2 {
        return Err(MatchError::TooFewLines {
            found: lines.len(),
            required: 2,
        });
    }
    let lines: Vec<SidedLine> = lines.iter().map(sided).collect();
    let lines = &lines[..];
    let base = birds_eye.view.world_from_camera;
    let max_depth = birds_eye.size().0.max(birds_eye.size().1) as f64 * birds_eye.mm_per_px * 1.5;
    // 1. Coarse grid of rotations, scored against the edges that some corner of the search
    //    box sees (the score needs no edge identities, and most of the field is out of view).
    let r = params.rotation_range_deg;
    let mut in_reach = vec![false; edges.len()];
    for y in [-r, 0.0, r] {
        for p in [-r, 0.0, r] {
            for q in [-r, 0.0, r] {
                let pose = base * Isometry::rotation(EulerZyx::from_degrees(y, p, q).rotation());
                for e in project_edges(edges, birds_eye, &pose, max_depth) {
                    in_reach[e.edge] = true;
                }
            }
        }
    }
    let reachable: Vec<ModelEdge> = edges
        .iter()
        .zip(&in_reach)
        .filter(|(_, &keep)| keep)
        .map(|(e, _)| e.clone())
        .collect();
    let [sy, sp, sr] = params.grid_step_deg;
    let steps = |s: f64| (params.rotation_range_deg / s).floor() as i32;
    let (ny, np, nr) = (steps(sy), steps(sp), steps(sr));
    let mut scored: Vec<(f64, Isometry<World, Camera>)> =
        super::parallel::map((2 * ny + 1) as usize, |iy| {
            let iy = iy as i32 - ny;
            let mut row = Vec::new();
            for ip in -np..=np {
                for ir in -nr..=nr {
                    let delta =
                        EulerZyx::from_degrees(iy as f64 * sy, ip as f64 * sp, ir as f64 * sr);
                    let pose = base * Isometry::rotation(delta.rotation());
                    let projected = project_edges(&reachable, birds_eye, &pose, max_depth);
                    let (score, _) = score(lines, &projected, params, params.cost_cap_px);
                    row.push((score, pose));
                }
            }
            row
        })
        .concat();
    let candidates = scored.len();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    // 2. Refine the best few (skipping near-duplicates of better ones).
    let mut tried: Vec<Isometry<World, Camera>> = Vec::new();
    for (_, pose) in scored.into_iter() {
        if tried.len() >= params.refine_candidates {
            break;
        }
        if !tried.iter().any(|t| {
            (t.inner.rotation.inverse() * pose.inner.rotation).angle() < 1.2f64.to_radians()
        }) {
            tried.push(pose);
        }
    }
    let refined = super::parallel::map(tried.len(), |k| {
        refine(lines, birds_eye, edges, tried[k], params, max_depth)
    });
    let mut best: Option<Matching> = None;
    for r in refined {
        if best.as_ref().is_none_or(|b| r.score_px < b.score_px) {
            best = Some(r);
        }
    }
    let mut best = best.ok_or(MatchError::NoModelInView)?;
    best.candidates = candidates;
    if best.matches.is_empty() {
        return Err(MatchError::NoMatch {
            max_px: params.accept_px[params.accept_px.len() - 1],
        });
    }
    Ok(best)
}

/// Assign-and-refine rounds from one candidate pose.
fn refine(
    lines: &[SidedLine],
    birds_eye: &BirdsEye,
    edges: &[ModelEdge],
    start: Isometry<World, Camera>,
    params: &MatchParams,
    max_depth: f64,
) -> Matching {
    let mut pose = start;
    for &accept in &params.accept_px {
        let projected = project_edges(edges, birds_eye, &pose, max_depth);
        let matches = assign(lines, &projected, params, accept);
        if matches.len() >= 2 {
            pose = gauss_newton(lines, birds_eye, &projected, &matches, pose, params);
        }
    }
    let projected = project_edges(edges, birds_eye, &pose, max_depth);
    let accept = params.accept_px[params.accept_px.len() - 1];
    let matches = assign(lines, &projected, params, accept);
    let (score_px, _) = score(lines, &projected, params, params.cost_cap_px);
    let unexplained = (0..lines.len())
        .filter(|i| !matches.iter().any(|m| m.0 == *i))
        .collect();
    let matches = matches
        .into_iter()
        .map(|(i, k, d)| LineMatch {
            detected: i,
            edge: projected[k].edge,
            distance_px: d,
        })
        .collect();
    Matching {
        pose,
        matches,
        unexplained,
        score_px,
        candidates: 0,
    }
}

/// The model edges visible from `pose`, mapped into the bird's-eye view of `birds_eye`.
pub fn project_edges(
    edges: &[ModelEdge],
    birds_eye: &BirdsEye,
    pose: &Isometry<World, Camera>,
    max_depth_mm: f64,
) -> Vec<ProjectedEdge> {
    let view = CameraView::new(birds_eye.view.intrinsics, *pose);
    let to_birds_eye = birds_eye_homography(birds_eye, &view);
    let frustum = Frustum::of(&view, max_depth_mm);
    let mut out = Vec::new();
    for (index, edge) in edges.iter().enumerate() {
        for &(s0, s1) in &edge.visible {
            let (a, b) = (edge.at(s0), edge.at(s1));
            let Some((t0, t1)) = frustum.clip(&view, &a, &b) else {
                continue;
            };
            let ga = a + (b - a) * t0;
            let gb = a + (b - a) * t1;
            let inside = nalgebra::center(&ga, &gb) - edge.outward * PAINT_PROBE_MM;
            if let (Some(pa), Some(pb), Some(pi)) =
                (to_birds_eye(&ga), to_birds_eye(&gb), to_birds_eye(&inside))
            {
                let dir = (pb - pa).normalize();
                let normal = Vector2::new(-dir.y, dir.x);
                let paint_side = if (pi - pa).dot(&normal) >= 0.0 {
                    normal
                } else {
                    -normal
                };
                out.push(ProjectedEdge {
                    edge: index,
                    ground: [ga, gb],
                    px: [pa, pb],
                    paint_side,
                });
            }
        }
    }
    out
}

/// Maps a world ground point seen by `view` to where the bird's-eye view (made with its own
/// pose) shows that image point: H_be⁻¹ · H_view, then the bird's-eye layout.
fn birds_eye_homography<'a>(
    birds_eye: &'a BirdsEye,
    view: &CameraView,
) -> impl Fn(&Point2<f64>) -> Option<Point2<f64>> + 'a {
    let h_be = birds_eye.view.ground_homography();
    let h: Matrix3<f64> =
        h_be.try_inverse().unwrap_or_else(Matrix3::zeros) * view.ground_homography();
    move |g: &Point2<f64>| {
        let v = h * Vector3::new(g.x, g.y, 1.0);
        // The normalised point must hit the bird's-eye view's ground in front of its camera.
        let n = h_be * v;
        if v.z.abs() < 1e-12 || n.z / v.z <= 0.0 {
            return None;
        }
        let ground = Point2::new(v.x / v.z, v.y / v.z);
        Some(birds_eye.px_of(&ground))
    }
}

/// The part of space a camera sees, as linear constraints in OpenCV's camera frame.
struct Frustum {
    /// Normalised image bounds (x_min, x_max, y_min, y_max).
    bounds: [f64; 4],
    max_depth_mm: f64,
}

impl Frustum {
    fn of(view: &CameraView, max_depth_mm: f64) -> Self {
        let i = &view.intrinsics;
        let (w, h) = (i.width as f64 - 1.0, i.height as f64 - 1.0);
        let n = |x: f64, y: f64| i.ray_cv(&crate::geometry::Pixel::new(x, y));
        Self {
            bounds: [
                n(0.0, h / 2.0).x,
                n(w, h / 2.0).x,
                n(w / 2.0, 0.0).y,
                n(w / 2.0, h).y,
            ],
            max_depth_mm,
        }
    }

    /// The visible parameter interval of the ground segment a→b, if any.
    fn clip(&self, view: &CameraView, a: &Point2<f64>, b: &Point2<f64>) -> Option<(f64, f64)> {
        let pa = view.to_cv(&crate::geometry::Point::new(a.x, a.y, 0.0));
        let pb = view.to_cv(&crate::geometry::Point::new(b.x, b.y, 0.0));
        let d = pb - pa;
        let [x0, x1, y0, y1] = self.bounds;
        // Each constraint reads alpha + beta·t >= 0 for t in [0, 1].
        let constraints = [
            (pa.z - NEAR_DEPTH_MM, d.z),
            (self.max_depth_mm - pa.z, -d.z),
            (pa.x - x0 * pa.z, d.x - x0 * d.z),
            (x1 * pa.z - pa.x, x1 * d.z - d.x),
            (pa.y - y0 * pa.z, d.y - y0 * d.z),
            (y1 * pa.z - pa.y, y1 * d.z - d.y),
        ];
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for (alpha, beta) in constraints {
            if beta.abs() < 1e-12 {
                if alpha < 0.0 {
                    return None;
                }
            } else if beta > 0.0 {
                t0 = t0.max(-alpha / beta);
            } else {
                t1 = t1.min(-alpha / beta);
            }
        }
        (t1 - t0 > 1e-6).then_some((t0, t1))
    }
}

/// Distance of a detected line from a projected edge, if they may be the same (px).
fn line_distance(line: &SidedLine, edge: &ProjectedEdge, params: &MatchParams) -> Option<f64> {
    if line
        .bright_side
        .is_some_and(|s| s.dot(&edge.paint_side) < 0.0)
    {
        return None;
    }
    let line = &line.line;
    let [c, d] = edge.px;
    let dir = d - c;
    let len = dir.norm();
    if len < 1.0 {
        return None;
    }
    let dir = dir / len;
    let [a, b] = line.segment;
    let ld = b - a;
    let llen = ld.norm().max(1e-9);
    let cos = (ld.dot(&dir) / llen).abs();
    if cos < params.max_angle_deg.to_radians().cos() {
        return None;
    }
    let normal = Vector2::new(-dir.y, dir.x);
    let dist = ((a - c).dot(&normal).abs() + (b - c).dot(&normal).abs()) / 2.0;
    let (sa, sb) = ((a - c).dot(&dir), (b - c).dot(&dir));
    let overlap = (sa.max(sb).min(len) - sa.min(sb).max(0.0)).max(0.0);
    (overlap >= params.min_overlap * llen * cos).then_some(dist)
}

/// Length-weighted mean of each line's capped distance to its nearest projected edge.
fn score(
    lines: &[SidedLine],
    projected: &[ProjectedEdge],
    params: &MatchParams,
    cap: f64,
) -> (f64, usize) {
    let (mut sum, mut weight, mut explained) = (0.0, 0.0, 0);
    for line in lines {
        let l = (line.line.segment[1] - line.line.segment[0]).norm();
        let best = projected
            .iter()
            .filter_map(|e| line_distance(line, e, params))
            .fold(cap, f64::min);
        if best < cap {
            explained += 1;
        }
        sum += l * best;
        weight += l;
    }
    (sum / weight.max(1e-9), explained)
}

/// One projected edge per detected line and at most one line per visible stretch of a model
/// edge: the closest pairs first, within `accept` px. Returns (line, projected index, distance).
fn assign(
    lines: &[SidedLine],
    projected: &[ProjectedEdge],
    params: &MatchParams,
    accept: f64,
) -> Vec<(usize, usize, f64)> {
    let mut pairs: Vec<(usize, usize, f64)> = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        for (k, e) in projected.iter().enumerate() {
            if let Some(d) = line_distance(line, e, params) {
                if d <= accept {
                    pairs.push((i, k, d));
                }
            }
        }
    }
    pairs.sort_by(|a, b| a.2.total_cmp(&b.2));
    let mut used_lines = vec![false; lines.len()];
    let mut used_stretches = vec![false; projected.len()];
    let mut out = Vec::new();
    for (i, k, d) in pairs {
        if used_lines[i] || used_stretches[k] {
            continue;
        }
        used_lines[i] = true;
        used_stretches[k] = true;
        out.push((i, k, d));
    }
    out
}

/// The pose with a correction applied: rotation vector ω in the camera frame, ground shift.
fn corrected(pose: &Isometry<World, Camera>, p: &DVector<f64>) -> Isometry<World, Camera> {
    let rot = UnitQuaternion::from_scaled_axis(Vector3::new(p[0], p[1], p[2]));
    let shift: Isometry<World, World> = Isometry::translation(p[3], p[4], 0.0);
    shift * *pose * Isometry::rotation(rot)
}

/// Damped Gauss-Newton on the matched pairs: distances of detected segment ends from the
/// projected model edge lines, plus priors that keep a poorly constrained view near start.
fn gauss_newton(
    lines: &[SidedLine],
    birds_eye: &BirdsEye,
    projected: &[ProjectedEdge],
    matches: &[(usize, usize, f64)],
    start: Isometry<World, Camera>,
    params: &MatchParams,
) -> Isometry<World, Camera> {
    let residuals = |p: &DVector<f64>| -> DVector<f64> {
        let pose = corrected(&start, p);
        let view = CameraView::new(birds_eye.view.intrinsics, pose);
        let map = birds_eye_homography(birds_eye, &view);
        let mut r = Vec::with_capacity(matches.len() * 2 + 5);
        for &(i, k, _) in matches {
            let [ga, gb] = projected[k].ground;
            let (Some(c), Some(d)) = (map(&ga), map(&gb)) else {
                r.extend([params.cost_cap_px, params.cost_cap_px]);
                continue;
            };
            let dir = (d - c).normalize();
            let normal = Vector2::new(-dir.y, dir.x);
            for end in lines[i].line.segment {
                // Huber-like clamp keeps one wrong pair from dragging the pose.
                r.push(
                    (end - c)
                        .dot(&normal)
                        .clamp(-params.cost_cap_px, params.cost_cap_px),
                );
            }
        }
        let rot_sigma = params.rotation_prior_deg.to_radians();
        for j in 0..3 {
            r.push(p[j] / rot_sigma);
        }
        r.push(p[3] / params.shift_prior_mm);
        r.push(p[4] / params.shift_prior_mm);
        DVector::from_vec(r)
    };
    let mut p = DVector::zeros(5);
    let steps = [1e-6, 1e-6, 1e-6, 1e-3, 1e-3];
    for _ in 0..6 {
        let r0 = residuals(&p);
        let mut j = DMatrix::zeros(r0.len(), 5);
        for k in 0..5 {
            let mut q = p.clone();
            q[k] += steps[k];
            let rk = residuals(&q);
            j.set_column(k, &((rk - &r0) / steps[k]));
        }
        let jt = j.transpose();
        let mut a = &jt * &j;
        for k in 0..5 {
            a[(k, k)] *= 1.0 + 1e-3;
        }
        let Some(delta) = a.lu().solve(&(-(jt * &r0))) else {
            break;
        };
        let next = &p + &delta;
        if residuals(&next).norm_squared() > r0.norm_squared() {
            break;
        }
        p = next;
        if delta.norm() < 1e-9 {
            break;
        }
    }
    corrected(&start, &p)
}

/// The bird's-eye view with the model edges projected by the matched pose (blue), the
/// detected lines that matched (green) and those the model did not explain (red).
pub fn draw_matching(
    birds_eye: &BirdsEye,
    lines: &[DetectedLine],
    edges: &[ModelEdge],
    matching: &Matching,
) -> image::RgbImage {
    let mut img = crate::debug::to_rgb(&birds_eye.image);
    let max_depth = birds_eye.size().0.max(birds_eye.size().1) as f64 * birds_eye.mm_per_px * 1.5;
    for p in project_edges(edges, birds_eye, &matching.pose, max_depth) {
        crate::debug::draw_segment(
            &mut img,
            (p.px[0].x, p.px[0].y),
            (p.px[1].x, p.px[1].y),
            [60, 120, 255],
        );
    }
    for (i, l) in lines.iter().enumerate() {
        let matched = matching.matches.iter().any(|m| m.detected == i);
        let colour = if matched {
            [40, 230, 60]
        } else {
            [240, 40, 40]
        };
        let [a, b] = l.segment;
        crate::debug::draw_segment(&mut img, (a.x, a.y), (b.x, b.y), colour);
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::{FieldDimensions, FieldModel};
    use crate::geometry::Intrinsics;
    use crate::pipeline::detected::PolarLine;
    use crate::pipeline::warp::{warp_to_birds_eye, BirdsEyeParams};
    use crate::sim::Rng;

    /// Detected lines as a perfect detector would report them: the true model edges, seen in
    /// the bird's-eye view of the (wrong) nominal pose, cut to the view, with noise.
    fn synthetic_lines(
        edges: &[ModelEdge],
        birds_eye: &BirdsEye,
        truth: &Isometry<World, Camera>,
        rng: &mut Rng,
    ) -> Vec<(usize, DetectedLine)> {
        let (w, h) = birds_eye.size();
        project_edges(edges, birds_eye, truth, 7000.0)
            .into_iter()
            .filter(|p| {
                let inside =
                    |q: &Point2<f64>| q.x >= 0.0 && q.y >= 0.0 && q.x < w as f64 && q.y < h as f64;
                inside(&p.px[0]) && inside(&p.px[1]) && (p.px[1] - p.px[0]).norm() > 20.0
            })
            .map(|p| {
                let jitter = |q: Point2<f64>, rng: &mut Rng| {
                    q + Vector2::new(rng.normal(), rng.normal()) * 0.5
                };
                let segment = [jitter(p.px[0], rng), jitter(p.px[1], rng)];
                let d = segment[1] - segment[0];
                let theta = (-d.x).atan2(d.y).rem_euclid(std::f64::consts::PI);
                let rho = segment[0].x * theta.cos() + segment[0].y * theta.sin();
                let polar = PolarLine { rho, theta };
                (
                    p.edge,
                    DetectedLine {
                        polar,
                        segment,
                        edge_distance_px: 0.5,
                        paint_toward_normal: polar.normal().dot(&p.paint_side) > 0.0,
                    },
                )
            })
            .collect()
    }

    /// Catches a matching that locks onto a neighbouring line when the nominal pose is off by
    /// degrees: every synthetic line must get its own edge back.
    #[test]
    fn matching_recovers_the_true_edges_from_a_pose_off_by_degrees() {
        let model = FieldModel::new(FieldDimensions::preset("spl2020").unwrap());
        let edges = model.straight_edges();
        let intrinsics = Intrinsics::nao_v6_upper(640, 480);
        let mut rng = Rng::new(7);
        for case in 0..6 {
            let (truth, offset) = crate::sim::facing_own_goal(&mut rng, (-3400.0, -2600.0));
            let nominal = truth * offset.to_isometry().inverse();
            let view = CameraView::new(intrinsics, nominal);
            let frame = crate::sim::render_field(
                &model,
                &CameraView::new(intrinsics, truth),
                &crate::sim::Materials::default(),
            );
            let params = BirdsEyeParams {
                ground_limit: Some([-5200.0, 5200.0, -3700.0, 3700.0]),
                ..Default::default()
            };
            let birds_eye = warp_to_birds_eye(&frame, &view, &params).unwrap();
            let truth_lines = synthetic_lines(edges, &birds_eye, &truth, &mut rng);
            if truth_lines.len() < 3 {
                continue;
            }
            let lines: Vec<DetectedLine> = truth_lines.iter().map(|(_, l)| *l).collect();
            let m = match_lines(&lines, &birds_eye, edges, &MatchParams::default()).unwrap();
            eprintln!(
                "case {case}: score {:.2} matches {:?} truth {:?} err {:.3}",
                m.score_px,
                m.matches
                    .iter()
                    .map(|x| (x.detected, x.edge, (x.distance_px * 10.0).round() / 10.0))
                    .collect::<Vec<_>>(),
                truth_lines.iter().map(|t| t.0).collect::<Vec<_>>(),
                (m.pose.inner.rotation.inverse() * truth.inner.rotation)
                    .angle()
                    .to_degrees()
            );
            for lm in &m.matches {
                assert_eq!(
                    lm.edge, truth_lines[lm.detected].0,
                    "case {case}: line {} matched to the wrong edge ({:?})",
                    lm.detected, offset
                );
            }
            assert!(
                m.matches.len() + 1 >= lines.len(),
                "case {case}: only {} of {} lines matched",
                m.matches.len(),
                lines.len()
            );
            let err = (m.pose.inner.rotation.inverse() * truth.inner.rotation)
                .angle()
                .to_degrees();
            assert!(err < 1.0, "case {case}: matching pose off by {err:.2}°");
            // Stage g on the same lines: corners are images of model corners, as exact as the
            // bird's-eye resolution (10 mm, several frame px up close) allows.
            let points = crate::pipeline::corners::correspondences(
                &lines,
                &m.matches,
                edges,
                &birds_eye,
                &m.pose,
                &Default::default(),
            );
            let true_view = CameraView::new(intrinsics, truth);
            for p in &points {
                let q = true_view
                    .project(&crate::geometry::Point::new(p.world.x, p.world.y, 0.0))
                    .unwrap();
                assert!(
                    (q - p.pixel).norm() < 8.0,
                    "case {case}: corner {:?} seen at {:?}, truth {q:?}",
                    p.world,
                    p.pixel
                );
            }
            eprintln!("case {case}: {} correspondences", points.len());
            if points.len() >= 6 {
                let pnp = crate::pipeline::pnp::solve_pnp(
                    &points,
                    &CameraView::new(intrinsics, m.pose),
                    &Default::default(),
                )
                .unwrap();
                // A 6-DoF pose from one view trades rotation for shift (docs/pitfalls.md §1),
                // so judge it by where it draws the corners, which is what the next stages use.
                let pnp_view = CameraView::new(intrinsics, pnp.pose);
                let worst = points
                    .iter()
                    .map(|p| {
                        let g = crate::geometry::Point::new(p.world.x, p.world.y, 0.0);
                        (pnp_view.project(&g).unwrap() - true_view.project(&g).unwrap()).norm()
                    })
                    .fold(0.0, f64::max);
                assert!(
                    worst < 8.0,
                    "case {case}: pnp draws a corner {worst:.1} px off"
                );
            }
        }
    }
}
