//! The accuracy suite: every scene of `sim::accuracy_suite()` (fixed seeds, both presets,
//! both resolutions, noise, blur, distortion, clutter, single and 4-view, rotation-only,
//! 6-DoF and placement-free, a robot set down by eye) rendered with a hidden offset,
//! calibrated, and compared with the truth against the bars of the core issue. The table it
//! prints is what the README quotes:
//! `cargo test --release --test integration accuracy:: -- --nocapture`.

use nao_camcal::calibration::{calibrate, check_frame};
use nao_camcal::calibration::{CalibrationError, Freedom};
use nao_camcal::debug::NoDebug;
use nao_camcal::sim::{
    accuracy_suite, lab_ball_count, render_scenario, EffectLevel, ScenarioParams,
};
use std::sync::Mutex;

/// One scene's outcome.
#[derive(Debug, Clone)]
struct Outcome {
    name: String,
    /// Rotation error (deg), translation error (mm), reported rotation σ (deg), RMS (px).
    result: Result<(f64, f64, f64, f64), String>,
    /// For the harsh and single-view 6-DoF kinds: the rotation error (deg) of the same frames
    /// calibrated with the true pose as the nominal one, or why that was refused.
    from_truth: Option<Result<f64, String>>,
}

fn run_scene(name: &str, seed: u64, params: &ScenarioParams) -> Outcome {
    run_scene_also_from_truth(name, seed, params, false)
}

/// [`run_scene`], and with `from_truth` also from the true poses.
fn run_scene_also_from_truth(
    name: &str,
    seed: u64,
    params: &ScenarioParams,
    from_truth: bool,
) -> Outcome {
    let scenario = render_scenario(seed, params).expect("suite presets exist");
    let input = scenario.calibration_input().expect("suite presets exist");
    // The frame check that the CLI and the daemon run on every frame first.
    if let Some(problem) = input.views.iter().find_map(|v| check_frame(&v.frame).err()) {
        return Outcome {
            name: name.to_string(),
            result: Err(problem.to_string()),
            from_truth: None,
        };
    }
    let result = calibrate(&input, &mut NoDebug)
        .map(|c| {
            let est = c.offset.to_isometry();
            let truth = scenario.offset.to_isometry();
            let rot = (est.inner.rotation.inverse() * truth.inner.rotation)
                .angle()
                .to_degrees();
            let trans = (est.inner.translation.vector - truth.inner.translation.vector).norm();
            (
                rot,
                trans,
                c.sigma.rotation_deg(),
                c.quality.reprojection_rms_px,
            )
        })
        .map_err(|e| e.to_string());
    let from_truth = from_truth.then(|| from_the_true_pose(&scenario, input));
    Outcome {
        name: name.to_string(),
        result,
        from_truth,
    }
}

/// The rotation error (deg) of `input`'s frames calibrated with each view's true pose as
/// its nominal one, where the true offset is none: what the fit reaches when the line search
/// and matching start at the answer, so that only the frames' measurements limit it.
fn from_the_true_pose(
    scenario: &nao_camcal::sim::Scenario,
    mut input: nao_camcal::calibration::CalibrationInput,
) -> Result<f64, String> {
    for (view, truth) in input.views.iter_mut().zip(&scenario.views) {
        view.nominal = truth.true_pose;
        view.torso = None;
    }
    calibrate(&input, &mut NoDebug)
        .map(|c| c.offset.to_isometry().inner.rotation.angle().to_degrees())
        .map_err(|e| e.to_string())
}

/// The floor held for the rotation-only p95 (deg), below the issue's bar of 0.1° and a
/// little past today's figure, so that a loss of accuracy fails (the figures: docs/measurements.md).
const ROTATION_P95_FLOOR_DEG: f64 = 0.07;
/// The floors held for the harsh scenes' rotation median and p95 (deg), a little past
/// today's figures. The rotation's final estimate with each line's errors shared by its
/// samples (`calibration/shared_lines.rs`) is what keeps the median and p95 within them.
const HARSH_MEDIAN_FLOOR_DEG: f64 = 0.065;
const HARSH_P95_FLOOR_DEG: f64 = 0.14;
/// All 40 calibrate today; the centre circle's rims in the edge alignment and its runners-up
/// keep them so (their own tests below).
const HARSH_SUCCESS_FLOOR: f64 = 0.975;
/// How far the harsh median may lie past that of the same frames calibrated from their true
/// poses: the pipeline's own search costs no accuracy (0.0565° against 0.0582° today).
const FROM_TRUTH_MEDIAN_RATIO: f64 = 1.1;
/// The hall scenes' success floor: all 40 calibrate today, the two dark halls among them
/// because the alignment's edges are thresholded above the frame's noise
/// (`a_dark_noisy_hall_is_aligned_on_its_lines_not_its_noise`).
const HALL_SUCCESS_FLOOR: f64 = 0.975;
/// Where the penalty-mark scenes stand today: rotation median and p95 (deg).
const MARK_MEDIAN_FLOOR_DEG: f64 = 0.027;
const MARK_P95_FLOOR_DEG: f64 = 0.15;
/// Where the lab scenes stand today: rotation median and p95 (deg).
const LAB_MEDIAN_FLOOR_DEG: f64 = 0.033;
const LAB_P95_FLOOR_DEG: f64 = 0.13;
/// Where the placement-by-eye scenes stand today: 9 of 10.
const EYE_SUCCESS_FLOOR: f64 = 0.85;

/// A kind's bars: (the issue's bar, the floor held today).
struct Bars {
    kind: &'static str,
    rot_median: (f64, f64),
    rot_p95: Option<(f64, f64)>,
    trans_median: Option<f64>,
    success: (f64, f64),
}

impl Bars {
    fn new(
        kind: &'static str,
        median_bar: f64,
        median_floor: f64,
        success_bar: f64,
        success_floor: f64,
    ) -> Self {
        Self {
            kind,
            rot_median: (median_bar, median_floor),
            rot_p95: None,
            trans_median: None,
            success: (success_bar, success_floor),
        }
    }

    fn p95(self, bar: f64, floor: f64) -> Self {
        Self {
            rot_p95: Some((bar, floor)),
            ..self
        }
    }

    fn translation(self, bar: f64) -> Self {
        Self {
            trans_median: Some(bar),
            ..self
        }
    }
}

/// At most the bound; false for NaN, so an empty category never passes.
fn within(value: f64, bound: f64) -> bool {
    value <= bound
}

fn quantile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut v = values.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    let i = ((v.len() - 1) as f64 * q).round() as usize;
    v[i]
}

/// Catches any loss of accuracy, honesty or robustness of the whole pipeline on rendered
/// truth: the bars are the core issue's.
#[test]
fn accuracy_suite_meets_the_accuracy_bars_and_holds_its_success_floor() {
    let suite = accuracy_suite();
    let outcomes = Mutex::new(Vec::new());
    let next = Mutex::new(0usize);
    let workers = std::thread::available_parallelism().map_or(2, |n| n.get());
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| loop {
                let i = {
                    let mut n = next.lock().unwrap();
                    *n += 1;
                    *n - 1
                };
                let Some((name, seed, params)) = suite.get(i) else {
                    break;
                };
                let from_truth = ["harsh-", "6dof-", "mark-", "lab-"]
                    .iter()
                    .any(|kind| name.starts_with(kind));
                let o = run_scene_also_from_truth(name, *seed, params, from_truth);
                outcomes.lock().unwrap().push(o);
            });
        }
    });
    let mut outcomes = outcomes.into_inner().unwrap();
    outcomes.sort_by(|a, b| a.name.cmp(&b.name));
    let mut report = String::new();
    for o in &outcomes {
        match &o.result {
            Ok((r, t, s, rms)) => report.push_str(&format!(
                "{:<28} rot {:7.4}° trans {:6.2} mm sigma {:7.4}° rms {:5.2} px{}\n",
                o.name,
                r,
                t,
                s,
                rms,
                if *r > 3.0 * s { "  <-- beyond 3σ" } else { "" }
            )),
            Err(e) => report.push_str(&format!("{:<28} FAILED: {e}\n", o.name)),
        }
    }
    let mut failures = Vec::new();
    let mut summary = String::new();
    // Per kind: the issue's bar and the floor this suite holds today, for the rotation
    // median and p95, the translation median and the success rate. Where today's figure
    // misses the issue's bar it is asserted at the floor (just past today's figure, so a
    // regression fails) and the miss is printed, not hidden; honesty and RMS are asserted
    // at the issue's bars for every kind.
    let kinds = [
        Bars::new("rot", 0.03, 0.03, 0.98, 0.96).p95(0.1, ROTATION_P95_FLOOR_DEG),
        Bars::new("rot4", 0.08, 0.08, 0.98, 0.83),
        Bars::new("6dof", 0.15, 0.15, 0.90, 0.78).translation(10.0),
        Bars::new("6dof4", 0.08, 0.08, 0.98, 0.83).translation(5.0),
        Bars::new("place4", 0.08, 0.08, 0.98, 0.83),
        // Placement by eye (issue 6): ±300 mm, ±15° heading, views at two head pitches 10°
        // apart. The scene the gate refuses (9 of 10 pass today) has the heading told from
        // the camera's yaw only weakly (σ 0.29°).
        Bars::new("eye4", 0.08, 0.08, 0.98, EYE_SUCCESS_FLOOR),
        // A hall at its worst (issue 6): sun stripes, shadows, dark halls, motion blur,
        // people's legs, robots and balls, from anywhere on the field.
        Bars::new(
            "harsh",
            0.03,
            HARSH_MEDIAN_FLOOR_DEG,
            0.98,
            HARSH_SUCCESS_FLOOR,
        )
        .p95(0.1, HARSH_P95_FLOOR_DEG),
        // The same hall's light and crowd over the plain kinds' cameras and fields (issue 6):
        // what light and clutter cost where the field's lines are those of the plain kinds.
        Bars::new("hall", 0.03, 0.03, 0.98, HALL_SUCCESS_FLOOR).p95(0.1, 0.1),
        // The reference thesis' own view (issue 21): single views from the penalty mark
        // facing the goal, where only a short piece of a box side lies along the field.
        Bars::new("mark", 0.03, MARK_MEDIAN_FLOOR_DEG, 0.98, 0.98).p95(0.1, MARK_P95_FLOOR_DEG),
        // A lab hall as real NAO frames show it (issue 21, `render --lab`), with 3-9 balls,
        // half of them on the lines: the rotation-only single views' bars.
        Bars::new("lab", 0.03, LAB_MEDIAN_FLOOR_DEG, 0.98, 0.98).p95(0.1, LAB_P95_FLOOR_DEG),
    ];
    let mut issue_misses = Vec::new();
    let mut all_rms = Vec::new();
    let mut total = (0usize, 0usize);
    for bars in kinds {
        let kind = bars.kind;
        let of_kind: Vec<_> = outcomes
            .iter()
            .filter(|o| o.name.split('-').next() == Some(kind))
            .collect();
        if of_kind.is_empty() {
            continue;
        }
        let ok: Vec<_> = of_kind
            .iter()
            .filter_map(|o| o.result.as_ref().ok())
            .collect();
        total.0 += ok.len();
        total.1 += of_kind.len();
        let rot: Vec<f64> = ok.iter().map(|r| r.0).collect();
        let trans: Vec<f64> = ok.iter().map(|r| r.1).collect();
        all_rms.extend(ok.iter().map(|r| r.3));
        let success = ok.len() as f64 / of_kind.len() as f64;
        let (rm, r95, tm) = (
            quantile(&rot, 0.5),
            quantile(&rot, 0.95),
            quantile(&trans, 0.5),
        );
        summary.push_str(&format!(
            "{kind:<7} scenes {:3}  success {:5.1}%  rotation median {rm:.4}° p95 {r95:.4}°  translation median {tm:.2} mm\n",
            of_kind.len(),
            success * 100.0
        ));
        let mut check = |what: &str,
                         value: f64,
                         (bar, floor): (f64, f64),
                         unit: &str,
                         higher_is_better: bool| {
            let (meets, holds) = if higher_is_better {
                (value >= bar, value >= floor)
            } else {
                (within(value, bar), within(value, floor))
            };
            if !holds {
                failures.push(format!(
                    "{kind}: {what} {value:.4}{unit} past today's floor {floor}{unit}"
                ));
            }
            if !meets {
                issue_misses.push(format!(
                    "{kind}: {what} {value:.4}{unit} misses the core issue's bar of {bar}{unit}"
                ));
            }
        };
        check("success", success, bars.success, "", true);
        check("rotation median", rm, bars.rot_median, "°", false);
        if let Some(p95) = bars.rot_p95 {
            check("rotation p95", r95, p95, "°", false);
        }
        if let Some(bar) = bars.trans_median {
            check("translation median", tm, (bar, bar), " mm", false);
        }
    }
    let rms_median = quantile(&all_rms, 0.5);
    summary.push_str(&format!(
        "all     scenes {:3}  success {:5.1}%  reprojection RMS median {rms_median:.3} px\n",
        total.1,
        100.0 * total.0 as f64 / total.1.max(1) as f64
    ));
    if !within(rms_median, 0.8) {
        failures.push(format!("RMS median {rms_median:.3} px > 0.8 px"));
    }
    // The issue's success bar as it reads, "≥ 98 % of scenes (≥ 90 % for 6-DoF single
    // views)": the rest pooled. The per-kind rates above hold each kind to it, stricter.
    let rest: Vec<_> = outcomes
        .iter()
        .filter(|o| !o.name.starts_with("6dof-"))
        .collect();
    let rest_success =
        rest.iter().filter(|o| o.result.is_ok()).count() as f64 / rest.len().max(1) as f64;
    summary.push_str(&format!(
        "all but single 6-DoF views: scenes {}  success {:.1}% (the issue's bar: 98 %)\n",
        rest.len(),
        100.0 * rest_success
    ));
    if rest_success < 0.98 {
        issue_misses.push(format!(
            "all but single 6-DoF views: success {rest_success:.4} misses the issue's bar of 0.98"
        ));
    }
    // The harsh and penalty-mark scenes once more from their true poses: where the
    // pipeline's median is that of its own fit started at the answer, the line search and
    // matching lose nothing, and the frames' measurements (bent lines, light, blur; a short
    // piece of line along the field) set the figure.
    for kind in ["harsh", "mark", "lab"] {
        let scenes: Vec<_> = outcomes
            .iter()
            .filter(|o| o.name.split('-').next() == Some(kind))
            .filter_map(|o| Some((o.result.as_ref().ok()?.0, o.from_truth.as_ref()?)))
            .collect();
        let from_truth: Vec<f64> = scenes
            .iter()
            .filter_map(|h| h.1.as_ref().ok())
            .copied()
            .collect();
        let pipeline: Vec<f64> = scenes.iter().map(|h| h.0).collect();
        let (truth_median, pipeline_median) =
            (quantile(&from_truth, 0.5), quantile(&pipeline, 0.5));
        summary.push_str(&format!(
            "{kind} from the true poses: calibrated {} of {}  rotation median {truth_median:.4}° p95 {:.4}° (the pipeline: {pipeline_median:.4}° / {:.4}°)\n",
            from_truth.len(),
            scenes.len(),
            quantile(&from_truth, 0.95),
            quantile(&pipeline, 0.95),
        ));
        if kind == "harsh" && !within(pipeline_median, FROM_TRUTH_MEDIAN_RATIO * truth_median) {
            failures.push(format!(
                "{kind}: the pipeline's median {pipeline_median:.4}° is past {FROM_TRUTH_MEDIAN_RATIO}× the {truth_median:.4}° from the true poses"
            ));
        }
    }
    // The single 6-DoF views once more from their true poses: the gate refuses a view whose
    // rotation the frame cannot tell from a shift (σ above its bound), wherever the fit
    // starts. Where the fit started at the answer calibrates no more of them than the
    // pipeline, the success rate is the frames', not the line search's or the matching's.
    let six: Vec<_> = outcomes
        .iter()
        .filter(|o| o.name.starts_with("6dof-"))
        .filter_map(|o| Some((o, o.from_truth.as_ref()?)))
        .collect();
    let six_pipeline = six.iter().filter(|(o, _)| o.result.is_ok()).count();
    let six_from_truth = six.iter().filter(|(_, t)| t.is_ok()).count();
    summary.push_str(&format!(
        "6dof from the true poses: calibrated {six_from_truth} of {} (the pipeline: {six_pipeline})\n",
        six.len()
    ));
    for (o, t) in &six {
        if let Err(e) = t {
            summary.push_str(&format!("  {} from its true pose: {e}\n", o.name));
        }
    }
    if six_pipeline < six_from_truth {
        failures.push(format!(
            "6dof: the pipeline calibrates {six_pipeline} single views, fewer than the {six_from_truth} calibrated from their true poses"
        ));
    }
    for o in &outcomes {
        if let Ok((r, _, s, _)) = o.result {
            if r > 0.5 {
                failures.push(format!(
                    "{}: accepted result off by {r:.3}° (> 0.5°)",
                    o.name
                ));
            } else if r > 3.0 * s {
                failures.push(format!("{}: error {r:.4}° beyond 3× its σ {s:.4}°", o.name));
            }
        }
    }
    if !issue_misses.is_empty() {
        summary.push_str(&format!(
            "not yet at the core issue's bars:\n  {}\n",
            issue_misses.join("\n  ")
        ));
    }
    println!("{report}\n{summary}");
    let _ = std::fs::write(
        concat!(env!("CARGO_TARGET_TMPDIR"), "/accuracy.txt"),
        format!("{report}\n{summary}"),
    );
    assert!(
        failures.is_empty(),
        "bars missed:\n{}\n\n{summary}",
        failures.join("\n")
    );
}

/// Asserts that a suite scene calibrates within `max_deg` of its truth and within 3σ.
fn calibrates_near_the_truth(name: &str, max_deg: f64) {
    near_the_truth(run_suite_scene(name), max_deg);
}

/// Asserts that an outcome calibrated within `max_deg` and 3σ of the truth; its RMS (px).
fn near_the_truth(outcome: Outcome, max_deg: f64) -> f64 {
    let name = &outcome.name;
    let (rotation_deg, _, sigma_deg, rms_px) = outcome
        .result
        .unwrap_or_else(|e| panic!("{name} refused: {e}"));
    assert!(rotation_deg < max_deg, "off by {rotation_deg:.3}°");
    assert!(
        rotation_deg < 3.0 * sigma_deg,
        "{rotation_deg:.3}° beyond 3σ ({sigma_deg:.3}°)"
    );
    rms_px
}

/// Calibrates one scene of the suite by name.
fn run_suite_scene(wanted: &str) -> Outcome {
    let (name, seed, params) = accuracy_suite()
        .into_iter()
        .find(|(name, _, _)| name == wanted)
        .expect("the suite has this scene");
    run_scene(&name, seed, &params)
}

/// What `render --harsh --people 2` draws: harsh light, clutter, a robot, a ball and two
/// people's legs.
fn harsh_hall_with_people() -> ScenarioParams {
    ScenarioParams {
        effects: EffectLevel::Harsh,
        clutter: true,
        robots: 1,
        balls: 1,
        people: 2,
        ..ScenarioParams::default()
    }
}

/// A harsh hall (`render --harsh --people 2 --seed 20064`) where the fit after a confident
/// pass from the edge alignment is refused: the line passes from the nominal pose, tried as
/// the second chance, give the hypothesis that calibrates near the truth.
#[test]
fn a_refused_fit_after_the_alignment_gets_a_second_chance() {
    near_the_truth(
        run_scene("second-chance", 20064, &harsh_hall_with_people()),
        0.2,
    );
}

/// One view of a worn field at 1280 px, 6-DoF (`render --seed 36101 --preset spl2019 --width
/// 1280 --translation free --distortion --strong`): the fine stage started half a degree along
/// the turn-and-shift valley and read the penalty mark's two arms on the wrong edges there,
/// and those two points held it: 0.70° off at σ 0.13°, 0.91 px. Left out, they point to where
/// the fit, measured anew, ends at 0.80 px and near the truth.
#[test]
fn a_one_view_fit_held_by_two_points_of_the_penalty_mark_is_fitted_again_without_them() {
    let params = ScenarioParams {
        preset: "spl2019".to_string(),
        width_px: 1280,
        translation: Freedom::Free,
        distortion: true,
        effects: EffectLevel::Strong,
        ..ScenarioParams::default()
    };
    near_the_truth(run_scene("mark-lever", 36101, &params), 0.15);
}

/// One view of a worn field, 6-DoF (`render --seed 36050 --translation free --distortion
/// --strong`): both coarse translations started the fine stage on the wrong side of the
/// turn-and-shift valley, where it read the near lines half off their stripes and settled
/// 0.23° and 36 mm off (8.5 of its translation σ) at 0.55 px; the truth fits 0.28 px. Fitted
/// first with the rotation alone and then set free, it ends there.
#[test]
fn a_one_view_fit_started_on_the_wrong_side_of_the_valley_is_fitted_rotation_first() {
    let params = ScenarioParams {
        translation: Freedom::Free,
        distortion: true,
        effects: EffectLevel::Strong,
        ..ScenarioParams::default()
    };
    let outcome = run_scene("rotation-first", 36050, &params);
    if let Ok((_, translation_mm, _, _)) = &outcome.result {
        assert!(
            *translation_mm < 10.0,
            "translation {translation_mm:.1} mm off"
        );
    }
    let rms_px = near_the_truth(outcome, 0.15);
    assert!(rms_px < 0.35, "{rms_px:.2} px: not where the truth fits");
}

/// A lab hall with eight balls, several on the lines (`render --lab --seed 65015`): the line
/// pass from the edge alignment, sure and settled, matched the centre circle 3° off along the
/// balls lying on it while the alignment lay on the lines, and was accepted 3.0° off at σ
/// 0.16°. Where a line match moved away from the alignment, the alignment stays a hypothesis,
/// and the fit from it wins on support (93 % against 75 %).
#[test]
fn a_settled_line_match_that_slid_off_the_alignment_keeps_the_alignment_as_a_hypothesis() {
    let params = ScenarioParams {
        effects: EffectLevel::Lab,
        balls: lab_ball_count(65015),
        ..ScenarioParams::default()
    };
    near_the_truth(run_scene("balls-on-lines", 65015, &params), 0.1);
}

/// What `render --placement free --strong --distortion` draws: one view of a worn field
/// through a distorting lens, the robot's placement fitted.
fn worn_view_with_placement() -> ScenarioParams {
    ScenarioParams {
        placement: Freedom::Free,
        distortion: true,
        effects: EffectLevel::Strong,
        ..ScenarioParams::default()
    }
}

/// One view of a worn field with the robot's placement fitted (`render --placement free
/// --strong --distortion --seed 53434`): the fine stage read a near line's samples on plain
/// carpet beside its stripe (25 px off), and those held the turn-and-shift direction that
/// one view leaves open: accepted 1.43° off at 15σ. Fitted again without the features the
/// frame shows no stripe for, the yaw is open (σ 0.55°) and the view is refused for it.
#[test]
fn a_placement_fit_held_by_a_line_drawn_on_plain_carpet_is_fitted_again_without_it() {
    let outcome = run_scene("carpet-line", 53434, &worn_view_with_placement());
    match &outcome.result {
        Err(reason) => assert!(reason.contains("yaw uncertainty"), "{reason}"),
        Ok(_) => {
            near_the_truth(outcome, 0.5);
        }
    }
}

/// One head pose on a worn field with the placement fitted (`render --placement free
/// --strong --preset spl2019 --distortion --seed 53135`): the fine stage settled 123 mm and
/// 0.58° along the shift-and-turn valley, at 0.44 px over 84 % of the model, accepted 0.61°
/// off at 5.5σ; the truth fits 0.23 px over 99 %. Started again from placements shifted
/// 60-120 mm, the fine stage finds it, and the better-supported fit is kept.
#[test]
fn a_lone_placement_fit_stuck_along_the_valley_is_fitted_again_from_shifted_placements() {
    let params = ScenarioParams {
        preset: "spl2019".to_string(),
        ..worn_view_with_placement()
    };
    near_the_truth(run_scene("valley", 53135, &params), 0.2);
}

/// A dark harsh hall (`render --harsh --people 2 --seed 20037`) where the line passes are
/// unsure and every hypothesis, from the edge alignment and its runners-up, follows a shadow
/// band's edge or the carpet's noise: the best fits 4.7° off at 0.86 px and sees no line
/// along the field. At the fitted pose the frame shows no stripe brighter than the carpet
/// there, and the result is refused saying so.
#[test]
fn a_fit_that_follows_a_shadow_edge_in_a_dark_hall_is_refused_as_not_on_the_lines() {
    let reason = run_scene("shadow-edge", 20037, &harsh_hall_with_people())
        .result
        .expect_err("no hypothesis lies on the lines along the field");
    assert!(
        reason.contains("brighter than the carpet beside it") && reason.contains("left touch line"),
        "{reason}"
    );
}

/// A harsh hall (`render --harsh --people 2 --seed 20046`) whose far lines lie in a sun band's
/// and a shadow's edges: the fine stage's first window, opened at the coarse pose, put their
/// samples on the band edges, and the smaller windows kept them there (0.43° off at 60 % of
/// the model supported, 0.88 px, its pitch 7σ off). Run again from where it ended, the fine
/// stage finds the paint and the frames support it clearly better.
#[test]
fn a_fine_fit_locked_onto_band_edges_is_run_again_from_where_it_ended() {
    let rms_px = near_the_truth(
        run_scene("band-edges", 20046, &harsh_hall_with_people()),
        0.2,
    );
    assert!(rms_px < 0.6, "RMS {rms_px:.2} px");
}

/// Four views of a well-lit field, one of them with its head yaw read 2.5° off (joints read
/// while the head still turned): the other three agree, the medoid rule leaves that view
/// out, and fitted alone it calibrates 2.5° away from their answer. Which of them is wrong
/// the frames cannot say (in a harsh hall three views that agree can be the wrong ones, and
/// the view kept alone a fit that followed a person's leg), so the answer is refused, naming
/// the view.
#[test]
fn an_answer_that_a_left_out_view_contradicts_on_its_own_is_refused() {
    let params = ScenarioParams {
        views: 4,
        ..ScenarioParams::default()
    };
    let scenario = render_scenario(31, &params).unwrap();
    let mut input = scenario.calibration_input().unwrap();
    let stale = nao_camcal::geometry::Offset {
        yaw_deg: 2.5,
        ..nao_camcal::geometry::Offset::ZERO
    };
    input.views[2].nominal = stale.apply(&input.views[2].nominal);
    input.views[2].torso = None;
    let error = calibrate(&input, &mut NoDebug)
        .map(|c| c.offset)
        .expect_err("the stale view contradicts the others");
    let CalibrationError::Gate { reason, views } = &error else {
        panic!("refused for another reason: {error}");
    };
    use nao_camcal::calibration::gate::RefusalKind;
    use nao_camcal::calibration::ViewFailureKind;
    assert_eq!(reason.kind, RefusalKind::Contradicted, "{reason}");
    assert!(
        reason
            .message
            .contains("view frame-2.png was left out for disagreeing, yet calibrates alone"),
        "{reason}"
    );
    let failure = views[2]
        .failure
        .as_ref()
        .expect("the stale view was left out");
    assert_eq!(failure.kind, ViewFailureKind::Disagrees, "{failure}");
}

/// Four views of a robot off its placement (`render --views 4 --placement free --seed 51306`):
/// one view's own line matching slides 394 mm along the field and 2.7° away, where it fits
/// 76 % of the model; fitted from the other views' answer it fits 99 %. That view does not
/// contradict the answer (the hearing of left-out views took it for a contradiction and
/// refused the scene), and the scene calibrates near the truth.
#[test]
fn a_left_out_view_that_fits_the_answer_better_than_its_own_matching_does_not_refuse_it() {
    let params = ScenarioParams {
        views: 4,
        placement: Freedom::Free,
        ..ScenarioParams::default()
    };
    near_the_truth(run_scene("slid-view", 51306, &params), 0.1);
}

/// A harsh hall where the edge alignment lays the model right, but the line match from the
/// aligned pose slides onto shadow edges a degree away (that fit shows only 41 % of the
/// model): the alignment's pose, kept as the alternative hypothesis, is the fit the frame
/// supports, and the scene calibrates near the truth.
#[test]
fn a_line_match_sliding_off_a_right_alignment_leaves_the_alignment_as_a_hypothesis() {
    calibrates_near_the_truth("harsh-spl2019-640-s2751", 0.3);
}

/// A single 6-DoF view of a corner whose goal line is hidden beside a post: the rotation
/// would be known to 0.05° but for the translation it trades off with, and the refusal says
/// that and names the two fixes, instead of blaming the lines in view.
#[test]
fn a_single_view_whose_rotation_trades_off_with_its_translation_is_refused_naming_the_fixes() {
    let outcome = run_suite_scene("6dof-spl2019-1280-s1561");
    let reason = outcome.result.expect_err("one view leaves the yaw open");
    assert!(
        reason.contains("cannot tell the camera's rotation from its translation")
            && reason.contains("add views at other head yaws")
            && reason.contains("translation = \"fixed\""),
        "{reason}"
    );
}

/// A dark hall with a shadow band and a person's leg (`hall-spl2019-640-s2989`): thresholded
/// at the gradient's mean + 0.3σ, the alignment's edges covered the carpet with noise that
/// supported every pose alike, and it laid the model a line off (refused for its RMS, 1.09
/// px); with the high threshold above the frame's noise the lines alone are edges.
#[test]
fn a_dark_noisy_hall_is_aligned_on_its_lines_not_its_noise() {
    calibrates_near_the_truth("hall-spl2019-640-s2989", 0.2);
}

/// A harsh hall, the camera before the centre circle with the halfway line and the far
/// touch line in view, both running one way: the lines leave the camera's turn along them
/// open, the circle's rims in the edge alignment fix it (without them the fit ends 4° off
/// and is refused for its RMS).
#[test]
fn a_view_of_the_centre_circle_and_lines_of_one_direction_is_aligned_by_the_circle() {
    calibrates_near_the_truth("harsh-spl2019-1280-s2309", 0.2);
}

/// A harsh hall where the edge alignment's best candidate beats the right one by 1 % (sun
/// and shadow edges) and the line passes are unsure: the runner-up, 2° away, goes to the
/// fine stage as one more hypothesis, and the frame supports it (the best one's fit shows
/// only 39 % of the model).
#[test]
fn the_edge_alignments_runner_up_is_a_hypothesis_when_the_line_passes_are_unsure() {
    calibrates_near_the_truth("harsh-spl2019-640-s2479", 0.2);
}

/// A harsh hall, one long touch line and a short far goal line in view, the corner behind
/// people's legs: the clutter ranks the right alignment fifth (its chamfer score 1.19× the
/// best, a pose 2° off whose fit sees 11 points across the field); the wider search made
/// when the line passes are unsure keeps it as a runner-up, and its fit calibrates.
#[test]
fn an_alignment_ranked_fifth_is_a_hypothesis_when_the_line_passes_are_unsure() {
    calibrates_near_the_truth("harsh-spl2019-640-s2173", 0.2);
}

/// A robot set down by eye, one view, placement free: its heading and the camera's yaw look
/// alike, so the result is refused with the reason and the fix, never accepted wrongly.
#[test]
fn one_view_of_a_robot_set_down_by_eye_is_refused_with_the_heading_named() {
    let params = ScenarioParams {
        placement: Freedom::Free,
        max_placement_error_mm: 200.0,
        max_heading_error_deg: 12.0,
        ..ScenarioParams::default()
    };
    let scenario = render_scenario(31, &params).unwrap();
    assert!(scenario.heading_error_deg.abs() > 2.0);
    let input = scenario.calibration_input().unwrap();
    match nao_camcal::calibration::calibrate(&input, &mut NoDebug) {
        Err(CalibrationError::Gate { reason, .. }) => {
            use nao_camcal::calibration::gate::RefusalKind;
            assert_eq!(reason.kind, RefusalKind::PlacementOpen, "{reason}");
            assert!(reason.message.contains("heading = \"fixed\""), "{reason}");
        }
        Err(e) => panic!("refused for another reason: {e}"),
        Ok(c) => panic!("accepted: {:?}", c.offset),
    }
}
