//! The debug pictures of stages b-e, like the thesis figures 5.2-5.4.

use super::LineDetection;
use crate::debug::{draw_segment, DebugSink};
use crate::pipeline::edges::draw_edges;
use crate::pipeline::filters::{draw_after_step, FilterOutcome};
use crate::pipeline::hough::draw_polar_lines;
use crate::pipeline::warp::BirdsEye;
use image::RgbImage;

/// Stage pictures with their names: edges (5.2), Hough lines (5.3a), after each filter step
/// (5.3b-e, removed lines coloured by reason) and the final lines over the view with their
/// truncated segments drawn thick (5.4).
pub fn draw_stages(d: &LineDetection, birds_eye: &BirdsEye) -> Vec<(&'static str, RgbImage)> {
    let edges = draw_edges(&d.edges);
    let mut hough = edges.clone();
    draw_polar_lines(&mut hough, &d.hough, [255, 60, 60]);
    let outcome = FilterOutcome {
        kept: d.kept.clone(),
        rejected: d.rejected.clone(),
        principal_rad: d.principal_rad,
    };
    let mut out = vec![("2-edges", edges.clone()), ("3-hough", hough)];
    for (step, name) in [
        (1, "4-step1-far-from-edges"),
        (2, "4-step2-shadows"),
        (3, "4-step3-crossings"),
        (4, "4-step4-groups"),
        (5, "4-step5-directions"),
    ] {
        // Step 0's short lines are shown with step 1.
        let mut img = draw_after_step(&edges, &outcome, step);
        if step == 1 {
            img = draw_after_step(&img, &outcome, 0);
        }
        out.push((name, img));
    }
    let mut fin = crate::debug::to_rgb(&birds_eye.image);
    for l in &d.kept {
        let [a, b] = l.segment;
        let line = l.polar;
        if let Some([p, q]) = line.clip_to(fin.width(), fin.height()) {
            draw_segment(&mut fin, (p.x, p.y), (q.x, q.y), [0, 90, 255]);
        }
        let n = l.polar.normal();
        for o in [-1.0, 0.0, 1.0] {
            draw_segment(
                &mut fin,
                (a.x + n.x * o, a.y + n.y * o),
                (b.x + n.x * o, b.y + n.y * o),
                [0, 255, 0],
            );
        }
    }
    out.push(("5-lines", fin));
    out
}

/// Saves the stage pictures of view `view` into the sink, drawing only when it is enabled.
pub fn save_stages(d: &LineDetection, birds_eye: &BirdsEye, sink: &mut dyn DebugSink, view: usize) {
    if !sink.enabled() {
        return;
    }
    for (name, img) in draw_stages(d, birds_eye) {
        sink.save(view, name, &img);
    }
}
