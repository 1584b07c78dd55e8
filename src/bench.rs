//! `nao-camcal bench`: per-stage and end-to-end times of the calibration on rendered frames
//! (one 640×480 view, one 1280×960 view, a 10-view scene), release build on this machine.
//! Speed is measured here, never asserted in unit tests.

use crate::calibration::fit::{Layout, Nominal};
use crate::calibration::refine::{refine, FineParams};
use crate::calibration::view::{coarse_pose, CoarseParams};
use crate::calibration::{calibrate, CalibrationInput, Freedom};
use crate::debug::NoDebug;
use crate::geometry::CameraView;
use crate::pipeline::align::align;
use crate::pipeline::expected::expected_edges;
use crate::pipeline::lines::find_lines;
use crate::pipeline::matching::match_lines;
use crate::pipeline::measure::{measure_stripes, FrameSampler, MeasureParams};
use crate::pipeline::warp::{warp_to_birds_eye, BirdsEyeParams};
use crate::sim::{render_scenario, EffectLevel, ScenarioParams, Site};
use std::time::{Duration, Instant};

/// Median of `runs` timings of `f`.
fn median_time(runs: usize, mut f: impl FnMut()) -> Duration {
    let mut t: Vec<Duration> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed()
        })
        .collect();
    t.sort();
    t[t.len() / 2]
}

fn ms(d: Duration) -> String {
    format!("{:8.2} ms", d.as_secs_f64() * 1e3)
}

/// A rendered scene of the thesis case for the bench (6-DoF when it has several views).
fn scene(width_px: u32, views: usize, seed: u64) -> Result<CalibrationInput, String> {
    let params = ScenarioParams {
        width_px,
        views,
        translation: if views > 1 {
            Freedom::Free
        } else {
            Freedom::Fixed
        },
        effects: EffectLevel::Mild,
        site: Some(Site::PenaltyArea),
        ..ScenarioParams::default()
    };
    let s = render_scenario(seed, &params).map_err(|e| e.to_string())?;
    s.calibration_input().map_err(|e| e.to_string())
}

/// Runs the bench and returns the printed report.
pub fn run(runs: usize) -> Result<String, String> {
    let mut out = String::new();
    for width in [640u32, 1280] {
        let input = scene(width, 1, 7)?;
        let v = &input.views[0];
        let view = CameraView::new(input.intrinsics, v.nominal);
        let coarse = CoarseParams::default();
        let be_params = BirdsEyeParams {
            ground_limit: Some([-5200.0, 5200.0, -3700.0, 3700.0]),
            ..BirdsEyeParams::default()
        };
        let birds_eye =
            warp_to_birds_eye(&v.frame, &view, &be_params).map_err(|e| e.to_string())?;
        let expected = expected_edges(&input.field, &birds_eye);
        let detection =
            find_lines(&birds_eye, &expected, &coarse.lines).map_err(|e| e.to_string())?;
        let edges = input.field.straight_edges();
        let sampler = FrameSampler::new(&v.frame);
        out.push_str(&format!(
            "single {width}×{} view (median of {runs}):\n",
            width * 3 / 4
        ));
        let t = median_time(runs, || {
            let _ = align(&v.frame, &input.field, &view, &coarse.align);
        });
        out.push_str(&format!("  0   edge alignment         {}\n", ms(t)));
        let t = median_time(runs, || {
            let _ = warp_to_birds_eye(&v.frame, &view, &be_params);
        });
        out.push_str(&format!("  a   bird's-eye warp        {}\n", ms(t)));
        let t = median_time(runs, || {
            let _ = find_lines(&birds_eye, &expected, &coarse.lines);
        });
        out.push_str(&format!("  b-e edges, hough, filters  {}\n", ms(t)));
        let t = median_time(runs, || {
            let _ = match_lines(&detection.kept, &birds_eye, edges, &coarse.matching);
        });
        out.push_str(&format!("  f   matching (wide search)  {}\n", ms(t)));
        let t = median_time(runs, || {
            let _ = measure_stripes(&sampler, &input.field, &view, &MeasureParams::default());
        });
        out.push_str(&format!("  i   stripe measurement     {}\n", ms(t)));
        let coarse = |debug: &mut NoDebug| {
            coarse_pose(
                &v.frame,
                &input.intrinsics,
                &input.field,
                edges,
                &v.nominal,
                &CoarseParams::default(),
                0,
                debug,
            )
        };
        let t = median_time(runs, || {
            let _ = coarse(&mut NoDebug);
        });
        out.push_str(&format!("  coarse stages (0, passes)  {}\n", ms(t)));
        let pose = coarse(&mut NoDebug)?;
        let layout = Layout {
            translation: false,
            placement: false,
            heading: false,
            body: false,
            ..Layout::ROTATION
        };
        let start = layout.from_offset(&(v.nominal.inverse() * pose.pose));
        let t = median_time(runs, || {
            let _ = refine(
                std::slice::from_ref(&sampler),
                &input.intrinsics,
                &input.field,
                &[Nominal::plain(v.nominal)],
                &layout,
                &start,
                &FineParams::default(),
            );
        });
        out.push_str(&format!("  fine stage (i rounds, fit) {}\n", ms(t)));
        let t = median_time(runs, || {
            let _ = calibrate(&input, &mut NoDebug);
        });
        out.push_str(&format!("  end to end (calibrate)     {}\n", ms(t)));
    }
    let input = scene(640, 10, 11)?;
    let t = median_time(runs.min(5), || {
        let _ = calibrate(&input, &mut NoDebug);
    });
    out.push_str(&format!(
        "10-view 640×480 scene, 6-DoF: end to end {}\n",
        ms(t)
    ));
    Ok(out)
}
