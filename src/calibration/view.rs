//! The thesis' inner pipeline for one view, run twice (thesis §4.4): warp with the current
//! pose, find lines, match them to the model, intersect them, solve PnP; the second pass
//! warps with the first pass' pose, so the bird's-eye view is nearly true and the lines and
//! corners sharper. After the edge alignment (stage 0) the first pass already warps with a
//! nearly true pose; when it is sure, the second is skipped. Its result only has to be close
//! enough for the fine stage.

use crate::debug::DebugSink;
use crate::field::{FieldModel, ModelEdge};
use crate::geometry::{
    rotation_angle_between, Camera, CameraView, EulerZyx, Intrinsics, Isometry, World,
};
use crate::pipeline::align::{AlignParams, AlignSearch, Alignment};
use crate::pipeline::corners::{correspondences, draw_correspondences, CornerParams};
use crate::pipeline::expected::expected_edges;
use crate::pipeline::lines::{find_lines, LineParams};
use crate::pipeline::matching::{match_lines, MatchParams};
use crate::pipeline::pnp::{solve_pnp, PnpParams};
use crate::pipeline::warp::{draw_birds_eye, warp_to_birds_eye, BirdsEyeParams};
use image::GrayImage;
use tracing::{debug, info};

/// Settings of all coarse stages.
#[derive(Debug, Clone, Copy, Default)]
pub struct CoarseParams {
    /// Stage 0 (our addition).
    pub align: AlignParams,
    /// Stage a.
    pub birds_eye: BirdsEyeParams,
    /// Stages b-e.
    pub lines: LineParams,
    /// Stage f.
    pub matching: MatchParams,
    /// Stage g, corners.
    pub corners: CornerParams,
    /// Stage g, PnP.
    pub pnp: PnpParams,
    /// Pass 1 from the nominal pose only, not from the edge alignment (the second chance
    /// when a fit from the alignment was refused).
    pub nominal_only: bool,
    /// The passes' own tuning.
    pub passes: PassTuning,
}

/// The coarse passes' own tuning: where each pass looks, and when one is sure enough.
#[derive(Debug, Clone, Copy)]
pub struct PassTuning {
    /// How far beyond the field lines the first pass' bird's-eye view reaches (mm).
    pub first_pass_margin_mm: f64,
    /// How far from the camera the first pass' bird's-eye view reaches (mm).
    pub first_pass_reach_mm: f64,
    /// Fewest matched lines for a view to go on to the fine stage.
    pub min_matched_lines: usize,
    /// Search half-width of the second pass' matching (deg): the first pass is close already.
    pub second_pass_range_deg: f64,
    /// An edge alignment over at least this many model points is the coarse pose when the line
    /// passes are not sure. Its score does not decide: shadows and boards spoil the score of a
    /// right alignment as much as of a wrong one; the fine fit and the gate tell them apart.
    pub alignment_accept_points: usize,
    /// Refined alignment candidates searched when the line passes are unsure, for runners-up: in
    /// a harsh hall the right pose can rank fifth (test
    /// `an_alignment_ranked_fifth_is_a_hypothesis_when_the_line_passes_are_unsure`).
    pub unsure_alignment_candidates: usize,
    /// A runner-up scores at most this multiple of the alignment's score.
    pub runner_up_score_ratio: f64,
    /// A runner-up lies at least this far from the alignment and the other runners-up (deg):
    /// fine fits from starts half a degree apart can end in different places.
    pub runner_up_apart_deg: f64,
    /// A line match from the aligned pose that ends farther than this from it (deg) keeps the
    /// alignment as the alternative hypothesis.
    pub moved_from_alignment_deg: f64,
    /// Search half-width of pass 1's matching after the alignment (deg): the alignment lands
    /// within a few tenths of a degree where it is right; 1.5° (not 2°) left every suite result as
    /// it was or better and halved the grid.
    pub aligned_range_deg: f64,
    /// Pitch tilts of the nominal pose tried for pass 1 when the aligned start does not match
    /// confidently, in order (deg).
    pub first_pass_tilts_deg: [f64; 3],
    /// A confident pass from the alignment that scores this well (px) needs no second pass.
    pub settled_score_px: f64,
    /// Largest rotation (deg) by which PnP may move the matching's pose: PnP on few,
    /// interpolated points can run off where the line matching is sure.
    pub pnp_max_rotation_deg: f64,
    /// Largest shift (mm) by which PnP may move the matching's pose.
    pub pnp_max_shift_mm: f64,
    /// A pass is confident with this many matched lines or more: fewer leave the pose open
    /// to a wrong assignment, so the other starts are tried.
    pub confident_lines: usize,
    /// ...at this mean distance of the matched lines from their model edges (px) or better.
    pub confident_score_px: f64,
}

impl Default for PassTuning {
    fn default() -> Self {
        Self {
            first_pass_margin_mm: 2500.0,
            first_pass_reach_mm: 12000.0,
            min_matched_lines: 3,
            second_pass_range_deg: 1.5,
            alignment_accept_points: 50,
            unsure_alignment_candidates: 6,
            runner_up_score_ratio: 1.25,
            runner_up_apart_deg: 0.25,
            moved_from_alignment_deg: 0.5,
            aligned_range_deg: 1.5,
            first_pass_tilts_deg: [0.0, 3.5, -3.5],
            settled_score_px: 2.5,
            pnp_max_rotation_deg: 2.0,
            pnp_max_shift_mm: 150.0,
            confident_lines: 4,
            confident_score_px: 2.0,
        }
    }
}

/// What the coarse stages made of one view.
#[derive(Debug, Clone, Copy)]
pub struct CoarseView {
    /// The camera pose they arrived at.
    pub pose: Isometry<World, Camera>,
    /// Lines matched to the model in the last pass.
    pub lines: usize,
    /// Correspondences of the last pass.
    pub corners: usize,
    /// The matching's score of the last pass (px; lower fits better).
    pub score_px: f64,
    /// Mean distance of the matched lines from their model edges (px).
    pub matched_px: f64,
    /// Where the other of the two coarse judges (the edge alignment, the line passes) puts
    /// the camera when they disagree: when the line passes were unsure, or sure only from
    /// the nominal pose. The fine stage tries both and keeps the one the frame supports best.
    pub alternative: Option<Isometry<World, Camera>>,
    /// When the coarse pose is the edge alignment's (the line passes unsure): its runner-up
    /// candidates, nearly as good and elsewhere, more hypotheses for the fine stage.
    pub runners_up: [Option<Isometry<World, Camera>>; RUNNERS_UP],
    /// Whether a confident first pass from the alignment gave it, so that the passes from
    /// the nominal pose were never tried.
    pub from_alignment: bool,
    /// Whether the last pass matched enough lines closely enough to be sure of them
    /// (`PassTuning::confident_lines`, `confident_score_px`); never for the alignment alone.
    pub sure: bool,
}

impl CoarseView {
    /// Where the coarse stages may have put the camera: the pose, then the other judge's and
    /// the alignment's runners-up, where there are any.
    pub fn candidates(&self) -> impl Iterator<Item = Isometry<World, Camera>> + '_ {
        std::iter::once(self.pose)
            .chain(self.alternative)
            .chain(self.runners_up.iter().flatten().copied())
    }
}

/// Runs both passes of the inner pipeline on one view.
#[allow(clippy::too_many_arguments)] // one view's inputs; a struct would only rename them
pub fn coarse_pose(
    frame: &GrayImage,
    intrinsics: &Intrinsics,
    model: &FieldModel,
    edges: &[ModelEdge],
    nominal: &Isometry<World, Camera>,
    params: &CoarseParams,
    index: usize,
    debug: &mut dyn DebugSink,
) -> Result<CoarseView, String> {
    // Other views running on other threads leave no core for the stages' own splits.
    let _busy = crate::pipeline::parallel::Busy::enter();
    // Stage 0: lay the whole model onto the frame's edges around the nominal pose.
    let nominal_view = CameraView::new(*intrinsics, *nominal);
    let search = if params.nominal_only {
        None
    } else {
        AlignSearch::new(frame, model, &nominal_view, &params.align)
            .map_err(|e| format!("edge alignment failed in OpenCV: {e}"))?
    };
    // The first candidates refined now; more only if the line passes turn out unsure.
    let first_refined = search
        .as_ref()
        .map(|s| s.refine(0..params.align.candidates))
        .unwrap_or_default();
    let alignment = search.as_ref().and_then(|s| s.alignment(&first_refined));
    if let Some(a) = &alignment {
        debug!(
            view = index,
            score_px = a.score_px,
            points = a.points,
            "aligned"
        );
    }
    if debug.enabled() {
        let img = crate::pipeline::align::draw_alignment(
            frame,
            model,
            &nominal_view,
            alignment.as_ref(),
            &params.align,
        );
        debug.save(index, "0-align", &img);
    }
    let starts = first_pass_starts(alignment.as_ref(), nominal, params);
    let (best, first_error) = first_passes(
        frame,
        intrinsics,
        model,
        edges,
        &starts,
        alignment.is_some(),
        params,
        index,
        debug,
    );
    // An alignment over too few model points means little; otherwise it is a candidate.
    let candidate = alignment.filter(|a| a.points >= params.passes.alignment_accept_points);
    // Where a confident line match moved away from the alignment (from the nominal pose, or
    // from the aligned pose by more than a refinement's worth), the alignment stays the
    // alternative: a match in a hall full of shadow edges can slide onto them, and one among
    // balls lying on the lines onto a ball's rim, while the whole-model alignment was right.
    let moved_from = |a: Option<Alignment>, b: &CoarseView, from_alignment: bool| {
        a.map(|a| a.pose).filter(|p| {
            !from_alignment || apart_deg(p, &b.pose) > params.passes.moved_from_alignment_deg
        })
    };
    let (first, alternative) = match (best, candidate) {
        // From the aligned pose, pass 1 already warped with a nearly true pose, which is
        // what the thesis' second pass is for: a second one would only repeat it.
        (Some((b, true)), a) if b.confident() && b.score_px <= params.passes.settled_score_px => {
            return Ok(CoarseView {
                from_alignment: true,
                alternative: moved_from(a, &b, true),
                ..b
            })
        }
        (Some((b, from_alignment)), a) if b.confident() => (
            CoarseView {
                from_alignment,
                ..b
            },
            moved_from(a, &b, from_alignment),
        ),
        // The line passes found too few lines, or matched them only loosely: go on from the
        // alignment, with the loose line match as the alternative; the fine stage and the
        // gate judge the result.
        (loose, Some(a)) => {
            return Ok(from_unsure_alignment(
                search.as_ref(),
                &first_refined,
                a,
                loose.map(|(b, _)| b.pose),
                first_error.as_deref(),
                params,
                index,
            ))
        }
        (Some((b, _)), None) => (b, None),
        (None, None) => return Err(first_error.unwrap_or_else(|| "no pass ran".to_string())),
    };
    Ok(second_pass(
        frame,
        model,
        edges,
        intrinsics,
        first,
        alternative,
        params,
        index,
        debug,
    ))
}

/// Pass 2, from pass 1's pose with a narrow search; it only sharpens the first, so
/// without it the first pose stands.
#[allow(clippy::too_many_arguments)] // one view's inputs, as coarse_pose takes them
fn second_pass(
    frame: &GrayImage,
    model: &FieldModel,
    edges: &[ModelEdge],
    intrinsics: &Intrinsics,
    first: CoarseView,
    alternative: Option<Isometry<World, Camera>>,
    params: &CoarseParams,
    index: usize,
    debug: &mut dyn DebugSink,
) -> CoarseView {
    let mut p = *params;
    p.matching.rotation_range_deg = params.passes.second_pass_range_deg;
    p.matching.grid_step_deg = [0.5, 0.25, 0.5];
    let view = CameraView::new(*intrinsics, first.pose);
    let result = match one_pass(frame, model, edges, &view, &p, index, "2", debug) {
        Ok(second) => second,
        Err(reason) => {
            // The second pass only sharpens the first; without it the first pose stands.
            info!(view = index, %reason, "second pass failed; keeping the first pass' pose");
            first
        }
    };
    CoarseView {
        alternative,
        from_alignment: first.from_alignment,
        ..result
    }
}

/// Pass 1 from the aligned pose with a narrow search, over the carpet near the camera
/// and then, if that matches poorly, reaching farther (for far lines the alignment left
/// out); then from the nominal pose and from it tilted: a nominal pitch a few degrees too
/// high maps far lines beyond any bird's-eye view, so no search around it can find them.
fn first_pass_starts(
    alignment: Option<&Alignment>,
    nominal: &Isometry<World, Camera>,
    params: &CoarseParams,
) -> Vec<Start> {
    let mut starts: Vec<Start> = Vec::new();
    if let Some(pose) = alignment.map(|a| a.pose) {
        let mut m = params.matching;
        m.rotation_range_deg = params.passes.aligned_range_deg;
        m.grid_step_deg = [0.5, 0.25, 0.5];
        starts.push(("1".to_string(), pose, m));
        starts.push((WIDE_ALIGNED_PASS.to_string(), pose, m));
    }
    for tilt in params.passes.first_pass_tilts_deg {
        let pose = *nominal * Isometry::rotation(EulerZyx::from_degrees(0.0, tilt, 0.0).rotation());
        starts.push((format!("{NOMINAL_PASS}{tilt:+}"), pose, params.matching));
    }
    starts
}

/// A first pass' start: its label, the pose and the matching's search.
type Start = (String, Isometry<World, Camera>, MatchParams);

/// The first passes from each start until one is confident: the best pass, whether it
/// started from the alignment (the first two starts when `aligned`), and the first error.
#[allow(clippy::too_many_arguments)] // one view's inputs, as coarse_pose takes them
fn first_passes(
    frame: &GrayImage,
    intrinsics: &Intrinsics,
    model: &FieldModel,
    edges: &[ModelEdge],
    starts: &[Start],
    aligned: bool,
    params: &CoarseParams,
    index: usize,
    debug: &mut dyn DebugSink,
) -> (Option<(CoarseView, bool)>, Option<String>) {
    // The best pass so far, and whether it started from the alignment.
    let mut best: Option<(CoarseView, bool)> = None;
    let mut first_error = None;
    let run = |(label, start, matching): &(String, Isometry<World, Camera>, MatchParams),
               debug: &mut dyn DebugSink| {
        let view = CameraView::new(*intrinsics, *start);
        let p = CoarseParams {
            matching: *matching,
            ..*params
        };
        one_pass(frame, model, edges, &view, &p, index, label, debug)
    };
    // The aligned starts one by one (the first is usually confident); the nominal starts two
    // at a time, side by side when a core is spare (without debug pictures, whose sink is
    // not shared). Results are taken in order as if run one by one.
    let (aligned, nominals) = starts.split_at(if aligned { 2 } else { 0 });
    let mut batches: Vec<&[_]> = aligned.chunks(1).collect();
    let per_batch = if debug.enabled() { 1 } else { 2 };
    batches.extend(nominals.chunks(per_batch));
    'batches: for batch in batches {
        let results = if batch.len() == 1 {
            vec![run(&batch[0], debug)]
        } else {
            crate::pipeline::parallel::map(batch.len(), |k| {
                run(&batch[k], &mut crate::debug::NoDebug)
            })
        };
        let from_alignment = !batch[0].0.starts_with(NOMINAL_PASS);
        for result in results {
            match result {
                Ok(r) => {
                    if best.as_ref().is_none_or(|(b, _)| r.better_than(b)) {
                        best = Some((r, from_alignment));
                    }
                    if best.as_ref().is_some_and(|(b, _)| b.confident()) {
                        break 'batches;
                    }
                }
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
    }
    (best, first_error)
}

/// The coarse result where the line passes were not sure: the edge alignment's pose, the
/// loose line match as its alternative and the alignment's runners-up (more candidates
/// refined for them, only here); the fine stage and the gate judge the result.
fn from_unsure_alignment(
    search: Option<&AlignSearch>,
    first_refined: &[crate::pipeline::align::Candidate],
    a: Alignment,
    loose: Option<Isometry<World, Camera>>,
    first_error: Option<&str>,
    params: &CoarseParams,
    index: usize,
) -> CoarseView {
    // More candidates refined for runners-up, only here, where no line match is sure.
    let ranked = match search {
        Some(s) => {
            let mut all = first_refined.to_vec();
            all.extend(
                s.refine(params.align.candidates..params.passes.unsure_alignment_candidates),
            );
            s.alignment(&all).map_or(a.ranked, |w| w.ranked)
        }
        None => a.ranked,
    };
    let runners_up = runners_up(&a, &ranked, params);
    info!(
        view = index,
        score_px = a.score_px,
        reason = first_error.unwrap_or("no confident line match"),
        "the line passes were not sure; going on from the edge alignment"
    );
    CoarseView {
        pose: a.pose,
        lines: 0,
        corners: 0,
        score_px: a.score_px,
        matched_px: a.score_px,
        alternative: loose,
        runners_up,
        from_alignment: false,
        sure: false,
    }
}

/// Runners-up of an alignment passed on at most.
pub const RUNNERS_UP: usize = 3;

/// The candidates of `ranked` (best first) that score nearly as well as `best` and lie
/// elsewhere: each one more hypothesis for the fine stage.
fn runners_up(
    best: &Alignment,
    ranked: &[Option<(f64, Isometry<World, Camera>)>],
    params: &CoarseParams,
) -> [Option<Isometry<World, Camera>>; RUNNERS_UP] {
    let mut kept = vec![best.pose];
    for (score, pose) in ranked.iter().flatten() {
        if kept.len() > RUNNERS_UP {
            break;
        }
        if *score <= best.score_px * params.passes.runner_up_score_ratio
            && kept
                .iter()
                .all(|k| apart_deg(k, pose) >= params.passes.runner_up_apart_deg)
        {
            kept.push(*pose);
        }
    }
    let mut out = [None; RUNNERS_UP];
    for (slot, pose) in out.iter_mut().zip(&kept[1..]) {
        *slot = Some(*pose);
    }
    out
}

/// Rotation between two poses (deg).
fn apart_deg(a: &Isometry<World, Camera>, b: &Isometry<World, Camera>) -> f64 {
    rotation_angle_between(&a.inner.rotation, &b.inner.rotation).to_degrees()
}

/// Labels (and debug picture names) of the first passes from the nominal pose and of the
/// aligned first pass that reaches farther.
const NOMINAL_PASS: &str = "1nominal";
const WIDE_ALIGNED_PASS: &str = "1wide";

impl CoarseView {
    /// Whether the last pass matched enough lines closely enough to be sure of them.
    pub fn confident(&self) -> bool {
        self.sure
    }
    /// A confident pass beats any unsure one; then more lines, then the lower score.
    fn better_than(&self, other: &CoarseView) -> bool {
        (self.confident(), self.lines, -self.score_px)
            > (other.confident(), other.lines, -other.score_px)
    }
}

#[allow(clippy::too_many_arguments)]
fn one_pass(
    frame: &GrayImage,
    model: &FieldModel,
    edges: &[ModelEdge],
    view: &CameraView,
    params: &CoarseParams,
    index: usize,
    pass: &str,
    debug: &mut dyn DebugSink,
) -> Result<CoarseView, String> {
    let stage = |name: &str| format!("pass{pass}-{name}");
    let clock = std::time::Instant::now();
    let lap = |what: &str| {
        debug!(
            view = index,
            pass,
            elapsed_ms = clock.elapsed().as_secs_f64() * 1e3,
            "{what}"
        )
    };
    // a. Bird's-eye view, limited to the carpet. First passes from the nominal pose reach
    // farther: with the nominal pitch a few degrees too high, far lines map far beyond where
    // they lie; so does the second try from the alignment, for the far lines it left out.
    let birds_eye_params = birds_eye_params(model, params, pass);
    let birds_eye = warp_to_birds_eye(frame, view, &birds_eye_params).map_err(|e| e.to_string())?;
    if debug.enabled() {
        debug.save(index, &stage("a-birdseye"), &draw_birds_eye(&birds_eye));
    }
    lap("warped");
    // b-e. Lines.
    let expected = expected_edges(model, &birds_eye);
    let detection = find_lines(&birds_eye, &expected, &params.lines).map_err(|e| e.to_string())?;
    if debug.enabled() {
        for (name, img) in crate::pipeline::lines::draw_stages(&detection, &birds_eye) {
            debug.save(index, &stage(name), &img);
        }
    }
    lap("lines found");
    // f. Matching.
    let matching = match_lines(&detection.kept, &birds_eye, edges, &params.matching)
        .map_err(|e| e.to_string())?;
    if debug.enabled() {
        let img =
            crate::pipeline::matching::draw_matching(&birds_eye, &detection.kept, edges, &matching);
        debug.save(index, &stage("f-matching"), &img);
    }
    if !matching.unexplained.is_empty() {
        info!(
            view = index,
            pass,
            unexplained = matching.unexplained.len(),
            "more lines survived than the model explains; kept the assignment that fits best"
        );
    }
    if matching.matches.len() < params.passes.min_matched_lines {
        return Err(format!(
            "only {} of {} detected lines match the field model (pass {pass}): the view shows too few field lines, or the nominal pose is off by more than the search covers",
            matching.matches.len(),
            detection.kept.len()
        ));
    }
    // g. Corners and PnP.
    let points = correspondences(
        &detection.kept,
        &matching.matches,
        edges,
        &birds_eye,
        &matching.pose,
        &params.corners,
    );
    if debug.enabled() {
        debug.save(
            index,
            &stage("g-corners"),
            &draw_correspondences(frame, &points),
        );
    }
    let pose = pnp_or_matching(&points, view, &matching.pose, params, index, pass);
    info!(
        view = index,
        pass,
        lines = detection.kept.len(),
        matched = matching.matches.len(),
        corners = points.len(),
        score_px = matching.score_px,
        "coarse pass"
    );
    let lines = matching.matches.len();
    let matched_px =
        matching.matches.iter().map(|m| m.distance_px).sum::<f64>() / lines.max(1) as f64;
    let tuning = &params.passes;
    Ok(CoarseView {
        pose,
        lines,
        corners: points.len(),
        score_px: matching.score_px,
        matched_px,
        alternative: None,
        runners_up: [None; RUNNERS_UP],
        from_alignment: false,
        sure: lines >= tuning.confident_lines && matched_px <= tuning.confident_score_px,
    })
}

/// Stage a's bird's-eye view, limited to the carpet. First passes from the nominal pose
/// reach farther: with the nominal pitch a few degrees too high, far lines map far beyond
/// where they lie; so does the second try from the alignment, for the far lines it left out.
fn birds_eye_params(model: &FieldModel, params: &CoarseParams, pass: &str) -> BirdsEyeParams {
    let d = &model.dimensions;
    let (margin, reach) = if pass.starts_with(NOMINAL_PASS) || pass == WIDE_ALIGNED_PASS {
        (
            params.passes.first_pass_margin_mm,
            params.passes.first_pass_reach_mm,
        )
    } else {
        (d.border_strip_width_mm, params.birds_eye.max_distance_mm)
    };
    BirdsEyeParams {
        ground_limit: Some([
            -d.length_mm / 2.0 - margin,
            d.length_mm / 2.0 + margin,
            -d.width_mm / 2.0 - margin,
            d.width_mm / 2.0 + margin,
        ]),
        max_distance_mm: reach,
        ..params.birds_eye
    }
}

/// Stage g's pose: PnP's where it agrees with the line matching's, else the matching's.
fn pnp_or_matching(
    points: &[crate::pipeline::corners::Correspondence],
    view: &CameraView,
    matching: &Isometry<World, Camera>,
    params: &CoarseParams,
    index: usize,
    pass: &str,
) -> Isometry<World, Camera> {
    let matched_view = CameraView::new(view.intrinsics, *matching);
    match solve_pnp(points, &matched_view, &params.pnp) {
        Ok(pnp) if pnp_agrees(&pnp.pose, matching, params) => {
            debug!(
                view = index,
                pass,
                inliers = pnp.inliers,
                rms_px = pnp.rms_px,
                "pnp pose"
            );
            pnp.pose
        }
        Ok(_) => {
            debug!(
                view = index,
                pass, "pnp pose disagrees with the line matching; kept the matching pose"
            );
            *matching
        }
        Err(e) => {
            debug!(view = index, pass, reason = %e, "no pnp pose; kept the matching pose");
            *matching
        }
    }
}

fn pnp_agrees(
    pnp: &Isometry<World, Camera>,
    matching: &Isometry<World, Camera>,
    params: &CoarseParams,
) -> bool {
    let rot = apart_deg(pnp, matching);
    let shift = (pnp.inner.translation.vector - matching.inner.translation.vector).norm();
    rot <= params.passes.pnp_max_rotation_deg && shift <= params.passes.pnp_max_shift_mm
}

#[cfg(test)]
mod tests {
    use super::*;

    fn turned(base: &Isometry<World, Camera>, yaw: f64, pitch: f64) -> Isometry<World, Camera> {
        *base * Isometry::rotation(EulerZyx::from_degrees(yaw, pitch, 0.0).rotation())
    }

    /// Runners-up score within the ratio of the alignment, lie apart from it and from each
    /// other, best first, and are at most three.
    #[test]
    fn runners_up_are_near_in_score_apart_in_pose_and_few() {
        let base = Isometry::rotation(EulerZyx::from_degrees(10.0, 20.0, 0.0).rotation());
        let candidates = [
            (1.0, base),
            (1.05, turned(&base, 1.1, 0.0)),
            (1.1, turned(&base, 0.1, 0.0)),
            (1.2, turned(&base, 1.0, 0.0)),
            (1.22, turned(&base, -1.0, 0.0)),
            (1.24, turned(&base, 0.0, 1.0)),
            (1.245, turned(&base, 0.0, -1.0)),
            (1.3, turned(&base, 3.0, 0.0)),
        ];
        let mut ranked = [None; crate::pipeline::align::MAX_CANDIDATES];
        for (slot, c) in ranked.iter_mut().zip(candidates) {
            *slot = Some(c);
        }
        let best = Alignment {
            pose: base,
            score_px: 1.0,
            points: 100,
            ranked,
        };
        let got = runners_up(&best, &ranked, &CoarseParams::default());
        let want = [
            turned(&base, 1.1, 0.0),
            turned(&base, -1.0, 0.0),
            turned(&base, 0.0, 1.0),
        ];
        for (g, w) in got.iter().zip(want) {
            let g = g.expect("three runners-up");
            assert!(apart_deg(&g, &w) < 1e-9, "got {g:?}, want {w:?}");
        }
        // Over the score ratio: none.
        let mut far = [None; crate::pipeline::align::MAX_CANDIDATES];
        far[0] = Some((1.0, base));
        far[1] = Some((1.3, turned(&base, 2.0, 0.0)));
        let lone = Alignment {
            ranked: far,
            ..best
        };
        assert_eq!(
            runners_up(&lone, &lone.ranked, &CoarseParams::default()),
            [None; RUNNERS_UP]
        );
    }
}
