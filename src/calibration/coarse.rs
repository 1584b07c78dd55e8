//! Step 1 of the calibration: every view's coarse pose, and the coarse hypotheses beside the
//! one from each nominal pose: from placement guesses (placement by eye) and from the robot
//! raised and lowered within its height uncertainty.

use super::consensus::{drop_disagreeing_views, leave_out_disagreeing};
use super::fit::{placement_pivot, Layout, Nominal};
use super::placement::PlacementGuess;
use super::view::{coarse_pose, CoarseParams, CoarseView, RUNNERS_UP};
use super::*;
use crate::debug::NoDebug;
use nalgebra::UnitQuaternion;
use tracing::info;

/// One hypothesis: a coarse pose per usable view (`None` where it has none).
pub(super) type Hypothesis = Vec<Option<Isometry<World, Camera>>>;

/// What the coarse step leaves for the fine stage.
pub(super) struct Coarse {
    /// One per input view: lines matched, or why it was left out.
    pub reports: Vec<ViewReport>,
    /// The views with a coarse pose (index into the input's views), in the fine fit.
    pub usable: Vec<(usize, CoarseView)>,
    /// The views left out for disagreeing with the others, heard again against the answer.
    pub left_out: Vec<(usize, CoarseView)>,
    /// The usable views' nominal poses.
    pub nominals: Vec<Nominal>,
    /// The hypotheses of coarse poses, each indexed as `usable`.
    pub hypotheses: Vec<Hypothesis>,
}

/// Views → coarse hypotheses: each view's coarse stages from its nominal pose; with the
/// heading fitted over several views, again from each confident view's placement guess; with
/// the height uncertain, again from the robot raised and lowered; a view the nominal start
/// missed takes its pose from those. Views that disagree with the others are left out (or,
/// with placement guesses, left out of each hypothesis' start).
pub(super) fn hypotheses(
    input: &CalibrationInput,
    layout: &Layout,
    debug: &mut dyn DebugSink,
) -> Result<Coarse, CalibrationError> {
    let mut reports: Vec<ViewReport> = input.views.iter().map(ViewReport::untried).collect();
    let results = from_nominal_poses(input, debug);
    // The ground point a heading correction turns about: the robot's, common to all views.
    let pivot = placement_pivot(
        &input
            .views
            .iter()
            .map(|v| (v.nominal, v.torso))
            .collect::<Vec<_>>(),
    );
    let starts = |i: usize, start: Isometry<World, Camera>| {
        coarse_from(input, &input.params.coarse, i, &start, &mut NoDebug)
    };
    let by_eye = if layout.fits_heading() && input.views.len() > 1 {
        placement_hypotheses(input, &results, pivot, &starts)
    } else {
        Vec::new()
    };
    let by_height = match input.fit.prior.height_mm {
        Some(sigma) => height_hypotheses(input, sigma, &starts),
        None => Vec::new(),
    };
    let mut usable = Vec::new();
    for (i, (v, coarse)) in input.views.iter().zip(results).enumerate() {
        let coarse = coarse.or_else(|reason| {
            by_eye
                .iter()
                .chain(&by_height)
                .find_map(|h| h[i])
                .ok_or(reason)
        });
        match coarse {
            Ok(c) => {
                reports[i].lines = c.lines;
                usable.push((i, c));
            }
            Err(reason) => {
                info!(view = %v.name, %reason, "view left out");
                reports[i].failure = Some(reason);
            }
        }
    }
    if usable.is_empty() {
        return Err(CalibrationError::NoUsableView {
            reasons: reports
                .iter()
                .map(|r| match &r.failure {
                    Some(f) => format!("{}: {f}", r.name),
                    None => format!("{}: ", r.name),
                })
                .collect(),
        });
    }
    // With placement hypotheses the views stay (another hypothesis may place them right);
    // each hypothesis starts without its disagreeing ones.
    let left_out = if by_eye.is_empty() {
        drop_disagreeing_views(input, layout, &mut usable, &mut reports)
    } else {
        Vec::new()
    };
    let nominals: Vec<_> = usable
        .iter()
        .map(|(i, _)| input.nominal(*i, pivot))
        .collect();
    let hypotheses = gather(
        layout,
        &usable,
        &nominals,
        &by_eye,
        &by_height,
        &input.params,
    );
    Ok(Coarse {
        reports,
        usable,
        left_out,
        nominals,
        hypotheses,
    })
}

/// The coarse stages of view `i` from `start`, after checking the view fits the input.
pub(super) fn coarse_from(
    input: &CalibrationInput,
    params: &CoarseParams,
    i: usize,
    start: &Isometry<World, Camera>,
    sink: &mut dyn DebugSink,
) -> Result<CoarseView, ViewFailure> {
    let v = &input.views[i];
    check_view(input, v).map_err(|reason| ViewFailure::new(ViewFailureKind::Input, reason))?;
    coarse_pose(
        &v.frame,
        &input.intrinsics,
        &input.field,
        input.field.straight_edges(),
        start,
        params,
        i,
        sink,
    )
    .map_err(|reason| ViewFailure::new(ViewFailureKind::NoCoarsePose, reason))
}

/// Every view's coarse stages from its nominal pose. Views are independent here: without
/// debug pictures (whose sink is not shared across threads) they run side by side.
fn from_nominal_poses(
    input: &CalibrationInput,
    debug: &mut dyn DebugSink,
) -> Vec<Result<CoarseView, ViewFailure>> {
    let params = input.params.coarse;
    let of = |i: usize, sink: &mut dyn DebugSink| {
        coarse_from(input, &params, i, &input.views[i].nominal, sink)
    };
    if debug.enabled() || input.views.len() == 1 {
        return (0..input.views.len()).map(|i| of(i, debug)).collect();
    }
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..input.views.len())
            .map(|i| scope.spawn(move || of(i, &mut NoDebug)))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join().unwrap_or_else(|_| {
                    Err(ViewFailure::new(
                        ViewFailureKind::NoCoarsePose,
                        "the view's coarse stage panicked",
                    ))
                })
            })
            .collect()
    })
}

/// All hypotheses: the coarse poses with their alternatives (from the nominal start and from
/// each height step), and the placement guesses, without their disagreeing views.
fn gather(
    layout: &Layout,
    usable: &[(usize, CoarseView)],
    nominals: &[Nominal],
    by_eye: &[Vec<Option<CoarseView>>],
    by_height: &[Vec<Option<CoarseView>>],
    params: &CalibrationParams,
) -> Vec<Hypothesis> {
    let coarse: Vec<Option<CoarseView>> = usable.iter().map(|(_, c)| Some(*c)).collect();
    let mut hypotheses = candidate_hypotheses(&coarse);
    for h in by_height {
        let coarse: Vec<Option<CoarseView>> = usable.iter().map(|(i, _)| h[*i]).collect();
        hypotheses.extend(candidate_hypotheses(&coarse));
    }
    if !by_eye.is_empty() {
        hypotheses.extend(
            by_eye
                .iter()
                .map(|h| usable.iter().map(|(i, _)| h[*i].map(|c| c.pose)).collect()),
        );
        let cameras: Vec<_> = nominals.iter().map(|n| n.camera).collect();
        for poses in &mut hypotheses {
            leave_out_disagreeing(layout, &cameras, poses, params);
        }
    }
    hypotheses
}

/// A view's frame must match the intrinsics.
fn check_view(input: &CalibrationInput, v: &ViewInput) -> Result<(), String> {
    if input.fit.body == Freedom::Free && v.torso.is_none() {
        return Err(
            "a body correction (body = \"free\") needs the view's pose from [view.robot] and [view.joints]"
                .to_string(),
        );
    }
    let (w, h) = v.frame.dimensions();
    if (w, h) != (input.intrinsics.width, input.intrinsics.height) {
        return Err(format!(
            "frame is {w}×{h} px but the camera is {}×{} px",
            input.intrinsics.width, input.intrinsics.height
        ));
    }
    Ok(())
}

/// The hypotheses one set of coarse results gives (a view's entry `None` when it has none):
/// their poses, and where a view's coarse judges disagreed, the same with its alternative
/// pose in, and with each of the edge alignment's runners-up in where the alignment alone
/// gave the pose. The frames decide between them.
fn candidate_hypotheses(
    coarse: &[Option<CoarseView>],
) -> Vec<Vec<Option<Isometry<World, Camera>>>> {
    let mut hypotheses = vec![coarse.iter().map(|c| c.map(|c| c.pose)).collect()];
    let others = |c: &CoarseView| std::iter::once(c.alternative).chain(c.runners_up);
    for k in 0..1 + RUNNERS_UP {
        let other = |c: &CoarseView| others(c).nth(k).flatten();
        if coarse.iter().flatten().any(|c| other(c).is_some()) {
            hypotheses.push(
                coarse
                    .iter()
                    .map(|c| c.map(|c| other(&c).unwrap_or(c.pose)))
                    .collect(),
            );
        }
    }
    hypotheses
}

/// With the robot's height uncertain by `sigma` (mm): every view's coarse result from its
/// nominal pose raised by each height step, one hypothesis per step (indexed as the input's
/// views).
fn height_hypotheses(
    input: &CalibrationInput,
    sigma: f64,
    coarse_at: &(dyn Fn(usize, Isometry<World, Camera>) -> Result<CoarseView, ViewFailure> + Sync),
) -> Vec<Vec<Option<CoarseView>>> {
    let n = input.views.len();
    // Within ±1.5σ, no two starts further apart than the widest step.
    let reach = 1.5 * sigma;
    let count = (reach / input.params.max_height_step_mm).ceil().max(1.0) as usize;
    let steps: Vec<f64> = if count <= 2 {
        input
            .params
            .height_steps_sigma
            .iter()
            .map(|k| k * sigma)
            .collect()
    } else {
        (1..=count)
            .flat_map(|k| {
                let dz = reach * k as f64 / count as f64;
                [-dz, dz]
            })
            .collect()
    };
    let starts: Vec<(f64, usize)> = steps
        .iter()
        .flat_map(|dz| (0..n).map(move |i| (*dz, i)))
        .collect();
    let results = crate::pipeline::parallel::map(starts.len(), |k| {
        let (dz, i) = starts[k];
        let raised: Isometry<World, World> = Isometry::translation(0.0, 0.0, dz);
        coarse_at(i, raised * input.views[i].nominal)
    });
    steps
        .iter()
        .enumerate()
        .map(|(s, dz)| {
            let views: Vec<Option<CoarseView>> = (0..n)
                .map(|i| results[s * n + i].as_ref().ok().copied())
                .collect();
            for (i, c) in views.iter().enumerate() {
                if let Some(c) = c {
                    let nominal = input.views[i].nominal;
                    let implied = Offset::of(&(nominal.inverse() * c.pose));
                    tracing::debug!(
                        height_mm = dz,
                        view = i,
                        coarse_height_mm =
                            c.pose.inner.translation.vector.z - nominal.inner.translation.vector.z,
                        yaw_deg = implied.yaw_deg,
                        pitch_deg = implied.pitch_deg,
                        roll_deg = implied.roll_deg,
                        confident = c.confident(),
                        "coarse pose from the robot raised"
                    );
                }
            }
            info!(
                height_mm = dz,
                views = views.iter().flatten().count(),
                "coarse stages from the robot raised"
            );
            views
        })
        .collect()
}

/// Placement by eye: per distinct guess of the robot's placement from a confident view, every
/// view's coarse result (indexed as the input's views), the others' coarse stages run again
/// from the poses the guess predicts. When no view was confident from its nominal pose,
/// views start turned by a heading first. Guesses near the nominal placement are left out:
/// the first coarse stages started there.
fn placement_hypotheses(
    input: &CalibrationInput,
    first: &[Result<CoarseView, ViewFailure>],
    pivot: [f64; 2],
    coarse_at: &(dyn Fn(usize, Isometry<World, Camera>) -> Result<CoarseView, ViewFailure> + Sync),
) -> Vec<Vec<Option<CoarseView>>> {
    let n = input.views.len();
    let nominal = |i: usize| input.views[i].nominal;
    let run = |starts: Vec<(usize, Isometry<World, Camera>)>| -> Vec<(usize, Result<CoarseView, ViewFailure>)> {
        let results = crate::pipeline::parallel::map(starts.len(), |k| coarse_at(starts[k].0, starts[k].1));
        starts.iter().map(|(i, _)| *i).zip(results).collect()
    };
    let confident_of =
        |results: Vec<(usize, Result<CoarseView, ViewFailure>)>| -> Vec<(usize, CoarseView)> {
            results
                .into_iter()
                .filter_map(|(i, r)| r.ok().filter(|c| c.confident()).map(|c| (i, c)))
                .collect()
        };
    let mut confident = confident_of(first.iter().cloned().enumerate().collect());
    for turn in input.params.turned_starts_deg {
        if !confident.is_empty() {
            break;
        }
        let turned = super::placement::correction(turn.to_radians(), [0.0, 0.0], pivot);
        info!(
            turn_deg = turn,
            "no view matched confidently; trying the robot turned"
        );
        confident = confident_of(run((0..n).map(|i| (i, turned * nominal(i))).collect()));
    }
    confident.sort_by(|a, b| {
        (b.1.lines, -b.1.matched_px)
            .partial_cmp(&(a.1.lines, -a.1.matched_px))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let at_nominal = PlacementGuess {
        heading: 0.0,
        shift: [0.0, 0.0],
        offset: UnitQuaternion::identity(),
    };
    let (same_heading, same_shift) = (
        input.params.same_guess_heading_deg,
        input.params.same_guess_shift_mm,
    );
    let mut guesses: Vec<(usize, CoarseView, PlacementGuess)> = Vec::new();
    for (i, c) in confident {
        let guess = PlacementGuess::of(&nominal(i), &c.pose, pivot, &input.params.heading_search);
        if guesses.len() < input.params.max_placement_guesses
            && !guess.same_as(&at_nominal, same_heading, same_shift)
            && !guesses
                .iter()
                .any(|(_, _, g)| guess.same_as(g, same_heading, same_shift))
        {
            info!(
                view = %input.views[i].name,
                heading_deg = guess.heading.to_degrees(),
                dx_mm = guess.shift[0],
                dy_mm = guess.shift[1],
                "a placement guess"
            );
            guesses.push((i, c, guess));
        }
    }
    guesses
        .iter()
        .map(|(reference, c, guess)| {
            let mut views = vec![None; n];
            views[*reference] = Some(*c);
            let starts = (0..n)
                .filter(|j| j != reference)
                .map(|j| (j, guess.predict(&nominal(j), pivot)))
                .collect();
            for (j, result) in run(starts) {
                views[j] = result.ok();
            }
            views
        })
        .collect()
}
