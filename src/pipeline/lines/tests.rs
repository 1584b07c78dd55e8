//! Tests of stages b-e on rendered views.

use super::*;
use crate::pipeline::detected::PolarLine;
use crate::pipeline::expected::ExpectedEdge;
use crate::pipeline::scenes::{self, Scene};
use crate::pipeline::voronoi::samples;

/// How close a kept line must be to its edge: mean distance (px) and angle (deg).
const MATCH_PX: f64 = 2.0;
const MATCH_DEG: f64 = 2.0;

/// Mean distance of the points of `pieces` from `line` (px).
fn mean_offset(line: &PolarLine, pieces: &[[nalgebra::Point2<f64>; 2]]) -> f64 {
    let d: Vec<f64> = pieces
        .iter()
        .flat_map(|p| samples(p, 2.0))
        .map(|p| line.signed_distance(&p).abs())
        .collect();
    d.iter().sum::<f64>() / d.len() as f64
}

/// Whether a kept line sits on an edge, measured along the edge's visible pieces.
fn on_edge(line: &DetectedLine, edge: &ExpectedEdge) -> bool {
    line.polar.angle_to(&edge.polar).to_degrees() <= MATCH_DEG
        && mean_offset(&line.polar, &edge.pieces) <= MATCH_PX
}

/// Whether a kept line is explained by an edge, measured along the line's own segment.
fn explained_by(line: &DetectedLine, edge: &ExpectedEdge) -> bool {
    line.polar.angle_to(&edge.polar).to_degrees() <= MATCH_DEG
        && mean_offset(&edge.polar, &[line.segment]) <= MATCH_PX
}

/// Truth edges the detection must find: resolved and long enough.
fn demanded<'a>(s: &'a Scene, params: &LineParams) -> impl Iterator<Item = &'a ExpectedEdge> {
    let mm = s.birds_eye.mm_per_px;
    let min_mm = params.check.min_expected_mm;
    s.truth
        .iter()
        .filter(move |e| e.resolved_length_px * mm >= min_mm)
}

/// Asserts one kept line per demanded edge and no unexplained kept line.
fn assert_lines_match_truth(s: &Scene, d: &LineDetection, what: &str) {
    let params = LineParams::default();
    let name = |e: &ExpectedEdge| format!("{} {:?}", s.model.lines[e.line].name, e.side);
    for e in demanded(s, &params) {
        let n = d.kept.iter().filter(|l| on_edge(l, e)).count();
        assert_eq!(
            n,
            1,
            "{what}: {} has {n} kept lines; kept {:#?}",
            name(e),
            d.kept
        );
    }
    for l in &d.kept {
        assert!(
            s.truth.iter().any(|e| explained_by(l, e)),
            "{what}: kept line {l:?} is on no model edge"
        );
    }
}

/// Catches any stage losing or duplicating a field-line edge on realistic views: every
/// resolved, long enough edge gets exactly one kept line within 2 px / 2°, and no kept line
/// is off every model edge.
#[test]
fn every_visible_edge_gets_exactly_one_line_in_realistic_views() {
    for (label, preset, pose) in scenes::views() {
        let s = scenes::scene(preset, pose, pose);
        let d = find_lines(&s.birds_eye, &s.expected, &LineParams::default()).unwrap();
        assert_lines_match_truth(&s, &d, label);
        assert_eq!(d.shortfall, 0, "{label}: {:?}", d.rounds);
    }
}

/// Catches filters tuned to where the model says lines are: with the nominal pose 2-3° off,
/// lines land elsewhere in the view and must still be found where they really are.
#[test]
fn lines_are_found_where_they_are_when_the_nominal_pose_is_a_few_degrees_off() {
    for (k, (label, preset, truth)) in scenes::views().into_iter().enumerate() {
        let sign = if k.is_multiple_of(2) { 1.0 } else { -1.0 };
        let nominal = scenes::perturbed(truth, 2.0 * sign, -2.5 * sign, 2.0);
        let s = scenes::scene(preset, truth, nominal);
        let d = find_lines(&s.birds_eye, &s.expected, &LineParams::default()).unwrap();
        assert_lines_match_truth(&s, &d, label);
    }
}

/// Catches step 6 giving up or asking for help: with a vote threshold too high for the short
/// goal-area sides, the check must relax and re-run until they are found.
#[test]
fn missing_short_lines_are_recovered_by_relaxing_and_rerunning() {
    let s = scenes::own_goal();
    let mut params = LineParams::default();
    params.hough.min_edge_mm = 900.0;
    let d = find_lines(&s.birds_eye, &s.expected, &params).unwrap();
    let first = &d.rounds[0];
    assert!(first.counts.iter().any(|c| c.shortfall() > 0), "{first:?}");
    assert!(d.chosen_round > 0 && d.shortfall == 0, "{:#?}", d.rounds);
    assert!(d.rounds.len() <= params.check.max_relaxations as usize + 1);
    assert_lines_match_truth(&s, &d, "relaxed");
}

/// Catches surplus lines being dropped instead of reported: when the model expects fewer
/// edges than there are, the lines stay and the surplus is counted.
#[test]
fn lines_the_model_does_not_expect_are_kept_and_counted() {
    let s = scenes::own_goal();
    let full = find_lines(&s.birds_eye, &s.expected, &LineParams::default()).unwrap();
    let half: Vec<_> = s.expected.iter().step_by(2).cloned().collect();
    let d = find_lines(&s.birds_eye, &half, &LineParams::default()).unwrap();
    assert_eq!(d.kept.len(), full.kept.len());
    assert!(d.surplus > 0 && d.shortfall == 0, "{:?}", d.rounds);
}

/// Catches step 5 letting goal posts through: a post stands on the goal line and the view
/// stretches it away from the camera, about 20° off the field's directions.
#[test]
fn a_goal_post_streak_is_removed_by_the_principal_direction_step() {
    let mut s = scenes::own_goal();
    let b = &mut s.birds_eye;
    let post = s.model.posts.iter().find(|p| p.centre.y < 0.0).unwrap();
    let c = b.view.centre();
    let foot = b.px_of(&post.centre);
    let away = (foot - b.px_of(&nalgebra::Point2::new(c.x(), c.y()))).normalize();
    let across = nalgebra::Vector2::new(-away.y, away.x);
    let radius_px = post.diameter_mm / 2.0 / b.mm_per_px;
    let (w, h) = b.size();
    for y in 0..h {
        for x in 0..w {
            let r = nalgebra::Point2::new(x as f64, y as f64) - foot;
            let (along, off) = (r.dot(&away), r.dot(&across));
            if (0.0..150.0).contains(&along)
                && off.abs() <= radius_px
                && b.valid.get_pixel(x, y).0[0] > 0
            {
                b.image.put_pixel(x, y, image::Luma([205]));
            }
        }
    }
    let streak = PolarLine::from_normal(across, &foot);
    let d = find_lines(&s.birds_eye, &s.expected, &LineParams::default()).unwrap();
    let along_streak = |l: &DetectedLine| l.polar.angle_to(&streak).to_degrees() < 5.0;
    assert!(
        !d.kept.iter().any(along_streak),
        "a post line was kept: {:#?}",
        d.kept
    );
    assert!(d
        .rejected
        .iter()
        .any(|(l, why)| along_streak(l) && *why == LineRejection::OffPrincipalDirection));
    assert_lines_match_truth(&s, &d, "with a post");
}

/// Catches the matching stage being handed lines without a usable side: the paint must lie
/// on the side the flag says, as the model's expected edge says.
#[test]
fn kept_lines_know_which_side_the_paint_is_on() {
    let s = scenes::own_goal();
    let d = find_lines(&s.birds_eye, &s.expected, &LineParams::default()).unwrap();
    for l in &d.kept {
        let e = s.truth.iter().find(|e| explained_by(l, e)).unwrap();
        let same_normal = l.polar.normal().dot(&e.polar.normal()) > 0.0;
        assert_eq!(
            l.paint_toward_normal == e.paint_toward_normal,
            same_normal,
            "{l:?}"
        );
    }
}

/// Catches a blank view turning into an empty success: it must be a named error.
#[test]
fn a_view_without_paint_is_an_error_naming_the_edges() {
    let mut s = scenes::own_goal();
    s.birds_eye.image.pixels_mut().for_each(|p| p.0[0] = 85);
    let err = find_lines(&s.birds_eye, &s.expected, &LineParams::default()).unwrap_err();
    assert!(matches!(err, LineError::NoEdges { .. }), "{err}");
    assert!(err
        .to_string()
        .contains("no edges found in the bird's-eye view"));
}

/// Catches debug drawing that costs time when nobody looks, or pictures of the wrong size.
#[test]
fn stage_pictures_are_drawn_only_for_an_enabled_sink() {
    struct Counting(usize, bool);
    impl crate::debug::DebugSink for Counting {
        fn enabled(&self) -> bool {
            self.1
        }
        fn save(&mut self, _: usize, _: &str, _: &image::RgbImage) {
            self.0 += 1;
        }
    }
    let s = scenes::own_goal();
    let d = find_lines(&s.birds_eye, &s.expected, &LineParams::default()).unwrap();
    let mut off = Counting(0, false);
    save_stages(&d, &s.birds_eye, &mut off, 0);
    assert_eq!(off.0, 0);
    let pictures = draw_stages(&d, &s.birds_eye);
    assert_eq!(pictures[0].0, "2-edges");
    assert!(pictures
        .iter()
        .all(|(_, p)| p.dimensions() == s.birds_eye.size()));
    let mut on = Counting(0, true);
    save_stages(&d, &s.birds_eye, &mut on, 0);
    assert_eq!(on.0, pictures.len());
}
