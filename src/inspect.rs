//! `nao-camcal lines FRAME...`: the line-edge stage on recorded frames, without a pose.
//! For a team checking what the edge stages make of their own hall (light, carpet,
//! clutter) before trusting a calibration there; the overlays are the README's pictures.

use crate::files::echo_path;
use crate::pipeline::line_edges::{
    draw_line_edges, image_segments, line_edges, ColourImage, LineEdgeParams,
};
use crate::scene::load_image;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Runs `lines` on `frames`: one line per frame on stdout, and with `debug_dir` an overlay
/// `<frame>.line-edges.png` there; exit 2 when a frame cannot be read.
pub fn run_lines(frames: &[PathBuf], debug_dir: Option<&Path>) -> ExitCode {
    let mut status = ExitCode::SUCCESS;
    for frame in frames {
        match inspect(frame, debug_dir) {
            Ok(summary) => println!("{summary}"),
            Err(message) => {
                eprintln!("error: {message}");
                status = ExitCode::from(2);
            }
        }
    }
    status
}

fn inspect(frame: &Path, debug_dir: Option<&Path>) -> Result<String, String> {
    let shown = echo_path(frame);
    let rgb = load_image(frame, None)
        .map_err(|problem| format!("cannot read frame {shown}: {problem}"))?
        .to_rgb8();
    let fail = |e: opencv::Error| format!("{shown}: {}", e.message);
    let edges =
        line_edges(&ColourImage::from_rgb(&rgb), &LineEdgeParams::default()).map_err(fail)?;
    let segments = image_segments(&edges).map_err(fail)?;
    let mut summary = format!(
        "{}: {} line-edge px, {} straight pieces, carpet {}; not line edges: {} without an opposite edge, {} without carpet outside, {} not brighter, {} not white, {} in short and {} in round components",
        frame.display(),
        edges.count,
        segments.len(),
        edges
            .carpet
            .map(|c| format!("hue {:.0}° chroma {:.0}", c.hue_deg, c.chroma))
            .unwrap_or_else(|| "not found (no colour)".into()),
        edges.rejected.no_partner,
        edges.rejected.outside_not_carpet,
        edges.rejected.not_brighter,
        edges.rejected.not_white,
        edges.rejected.short_component,
        edges.rejected.round_component,
    );
    if let Some(dir) = debug_dir {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create debug folder {}: {e}", dir.display()))?;
        let name = frame.file_name().unwrap_or_default().to_string_lossy();
        let out = dir.join(format!("{name}.line-edges.png"));
        draw_line_edges(&rgb, &edges, &segments)
            .save(&out)
            .map_err(|e| format!("cannot write {}: {e}", out.display()))?;
        summary.push_str(&format!("; overlay {}", out.display()));
    }
    Ok(summary)
}
