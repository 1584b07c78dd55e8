//! One calibration's views: each frame is paired with the joint sample nearest its capture
//! time, kept only while the head is still and at a head pose not taken yet, and turned into
//! a nominal camera pose through the NAO V6 kinematics and the configured placement.
//!
//! Stillness is judged from the spread of the head joints over the last `still_for_ms`, not
//! from sample-to-sample differences: the joint encoders step by about 0.1°, which at 83 Hz
//! would read as several degrees per second on a head that does not move.

use super::config::{BodyFit, CalibrationConfig, PlacementConfig};
use crate::calibration::{
    check_frame, CalibrationInput, FitOptions, FrameProblem, Freedom, GateOptions, PlacementPrior,
    ViewInput,
};
use crate::field::FieldModel;
use crate::geometry::{Camera, Intrinsics, Isometry, World};
use crate::kinematics::{
    world_from_camera, BodyState, CameraName, LegJoints, LegPosture, Placement, TorsoSplit,
};
use crate::robot::camera::Frame;
use crate::robot::joints::JointSample;
use std::collections::VecDeque;
use std::time::Duration;

/// Longest time between a frame and the joint sample used for it: beyond it the head could
/// have moved between the two.
pub const MAX_JOINT_GAP: Duration = Duration::from_millis(25);

/// Longest gap between joint samples inside the stillness window (LoLA runs at 83 Hz).
const MAX_SAMPLE_GAP: Duration = Duration::from_millis(60);

/// The recent joint samples, oldest first.
#[derive(Debug, Clone)]
pub struct JointHistory {
    samples: VecDeque<JointSample>,
    keep: Duration,
}

impl JointHistory {
    /// A history keeping samples for `keep`.
    pub fn new(keep: Duration) -> Self {
        Self {
            samples: VecDeque::new(),
            keep,
        }
    }

    /// Adds a sample; one with the timestamp of the last is the same sample read again.
    pub fn push(&mut self, sample: JointSample) {
        if let Some(last) = self.samples.back() {
            if sample.timestamp <= last.timestamp {
                return;
            }
        }
        let newest = sample.timestamp;
        self.samples.push_back(sample);
        while let Some(first) = self.samples.front() {
            if newest.saturating_sub(first.timestamp) > self.keep {
                self.samples.pop_front();
            } else {
                break;
            }
        }
    }

    /// The samples taken at `from` or later, oldest first.
    pub fn since(&self, from: Duration) -> impl Iterator<Item = &JointSample> {
        self.samples.iter().filter(move |s| s.timestamp >= from)
    }

    /// The newest sample.
    pub fn latest(&self) -> Option<&JointSample> {
        self.samples.back()
    }

    /// The sample nearest `t`, with its distance in time.
    pub fn nearest(&self, t: Duration) -> Option<(&JointSample, Duration)> {
        self.samples
            .iter()
            .map(|s| (s, s.timestamp.abs_diff(t)))
            .min_by_key(|(_, d)| *d)
    }

    /// Spread (max − min) of head yaw and of head pitch over `[t − window, t]` (deg), or
    /// `None` when the samples do not cover the window without gaps.
    pub fn head_spread_deg(&self, t: Duration, window: Duration) -> Option<(f64, f64)> {
        let from = t.checked_sub(window)?;
        let inside: Vec<&JointSample> = self
            .samples
            .iter()
            .filter(|s| s.timestamp >= from && s.timestamp <= t + MAX_JOINT_GAP)
            .collect();
        let first = inside.first()?;
        let last = inside.last()?;
        let covered =
            first.timestamp <= from + MAX_SAMPLE_GAP && last.timestamp + MAX_JOINT_GAP >= t;
        let gapless = inside
            .windows(2)
            .all(|w| w[1].timestamp - w[0].timestamp <= MAX_SAMPLE_GAP);
        if !covered || !gapless {
            return None;
        }
        let spread = |f: fn(&JointSample) -> f64| span(inside.iter().map(|s| f(s)));
        Some((
            spread(JointSample::head_yaw_deg),
            spread(JointSample::head_pitch_deg),
        ))
    }
}

/// A view taken for the calibration.
#[derive(Debug, Clone)]
pub struct CollectedView {
    /// The frame.
    pub frame: Frame,
    /// The joint sample nearest its capture time.
    pub joints: JointSample,
    /// The body state the kinematics used.
    pub body: BodyState,
    /// Nominal `world_from_camera`.
    pub nominal: Isometry<World, Camera>,
    /// The same split at the torso.
    pub torso: TorsoSplit,
}

/// What became of a frame offered to the collector.
#[derive(Debug, Clone, PartialEq)]
pub enum Offer {
    /// Taken as view number `n` (1-based).
    Taken(usize),
    /// No joint sample within [`MAX_JOINT_GAP`] of the frame.
    NoJoints,
    /// The head moved more than the stillness bound over the window (spread in deg).
    Moving(f64),
    /// A view at nearly this head pose was taken already (its number).
    SamePose(usize),
    /// The head stood still at a new pose, but no calibration could use the frame (black,
    /// saturated, flat, without edges).
    Unusable(FrameProblem),
    /// Enough views.
    Full,
}

/// Collects the views of one calibration.
#[derive(Debug, Clone)]
pub struct ViewCollector {
    config: CalibrationConfig,
    placement: Placement,
    /// How well `[placement]` says the placement is known.
    prior: PlacementPrior,
    views: Vec<CollectedView>,
}

impl ViewCollector {
    /// An empty collector.
    pub fn new(config: &CalibrationConfig, placement: &PlacementConfig) -> Self {
        Self {
            config: config.clone(),
            placement: placement.placement(),
            prior: PlacementPrior {
                position_mm: placement.sigma_mm,
                heading_deg: placement.sigma_heading_deg,
                ..PlacementPrior::NONE
            },
            views: Vec::new(),
        }
    }

    /// The views so far.
    pub fn views(&self) -> &[CollectedView] {
        &self.views
    }

    /// Whether no more views are wanted.
    pub fn is_full(&self) -> bool {
        self.views.len() >= self.config.max_views.max(1)
    }

    /// Offers a frame; it is taken when the head was still at a new pose.
    pub fn offer(&mut self, frame: Frame, history: &JointHistory) -> Offer {
        if self.is_full() {
            return Offer::Full;
        }
        let Some((joints, _)) = history
            .nearest(frame.timestamp)
            .filter(|(_, gap)| *gap <= MAX_JOINT_GAP)
        else {
            return Offer::NoJoints;
        };
        let joints = joints.clone();
        let window = Duration::from_millis(self.config.still_for_ms);
        let bound = self.config.still_speed_deg_s * window.as_secs_f64();
        match history.head_spread_deg(frame.timestamp, window) {
            None => return Offer::NoJoints,
            Some((yaw, pitch)) if yaw.max(pitch) > bound => return Offer::Moving(yaw.max(pitch)),
            Some(_) => {}
        }
        let (yaw, pitch) = (joints.head_yaw_deg(), joints.head_pitch_deg());
        if let Some(i) = self.views.iter().position(|v| {
            let dy = v.joints.head_yaw_deg() - yaw;
            let dp = v.joints.head_pitch_deg() - pitch;
            dy.hypot(dp) < self.config.min_pose_change_deg
        }) {
            return Offer::SamePose(i + 1);
        }
        // Last, as it reads the whole frame: only frames that would be taken are checked.
        if let Err(problem) = check_frame(&frame.luma) {
            return Offer::Unusable(problem);
        }
        let body = body_state(&joints);
        let nominal = world_from_camera(&self.placement, &body, CameraName::Top);
        let torso = TorsoSplit::of(&self.placement, &body, CameraName::Top);
        self.views.push(CollectedView {
            frame,
            joints,
            body,
            nominal,
            torso,
        });
        Offer::Taken(self.views.len())
    }

    /// Head-pitch span of the views (deg).
    pub fn pitch_span_deg(&self) -> f64 {
        span(self.views.iter().map(|v| v.body.head_pitch_deg))
    }

    /// Head-yaw span of the views (deg).
    pub fn yaw_span_deg(&self) -> f64 {
        span(self.views.iter().map(|v| v.body.head_yaw_deg))
    }

    /// What the fit may change, and, when the body correction is left out for want of head
    /// yaw, why (for the log).
    pub fn fit_options(&self) -> (FitOptions, Option<String>) {
        let (span, min_span) = (self.yaw_span_deg(), self.config.body_min_yaw_span_deg);
        let (body, note) = auto_fit(self.config.body, span, min_span, || {
            format!(
                "head yaw spans {span:.0}° (< {min_span:.0}°): torso tilt and camera pitch cannot be told apart, fitting the camera only"
            )
        });
        let placement = self.config.placement;
        let (heading, heading_note) = match self.prior.heading_deg {
            // A stated heading uncertainty is fitted at every head pose: its prior resolves
            // what one head pitch leaves open, and the yaw's σ holds it.
            Some(_) => (Freedom::Free, None),
            None => heading_fit(&self.config, self.pitch_span_deg()),
        };
        let fit = FitOptions {
            translation: self.config.translation,
            placement,
            heading,
            body,
            prior: self.prior,
        };
        let caution = placement_caution(&self.config, self.views.len());
        let notes: Vec<String> = [note, heading_note, caution]
            .into_iter()
            .flatten()
            .collect();
        let note = (!notes.is_empty()).then(|| notes.join("; "));
        (fit, note)
    }

    /// The core's input from the views taken.
    pub fn into_input(
        self,
        intrinsics: Intrinsics,
        field: FieldModel,
        gate: GateOptions,
        fit: FitOptions,
    ) -> CalibrationInput {
        let views = self
            .views
            .into_iter()
            .enumerate()
            .map(|(i, v)| ViewInput {
                name: format!(
                    "view-{} (head yaw {:+.1}°, pitch {:+.1}°)",
                    i + 1,
                    v.body.head_yaw_deg,
                    v.body.head_pitch_deg
                ),
                frame: v.frame.luma,
                nominal: v.nominal,
                torso: Some(v.torso),
            })
            .collect();
        CalibrationInput {
            params: crate::calibration::CalibrationParams::default(),
            intrinsics,
            field,
            fit,
            gate,
            views,
        }
    }
}

/// LoLA joint indices of the leg chain (docs/nao-facts.md#lola), left then right:
/// hip yaw-pitch, hip roll, hip pitch, knee, ankle pitch, ankle roll. The right leg has no
/// own HipYawPitch in LoLA's order (one motor drives both): the left one serves both.
const LEFT_LEG: [usize; 6] = [7, 8, 9, 10, 11, 12];
const RIGHT_LEG: [usize; 6] = [7, 13, 14, 15, 16, 17];

/// Largest minus smallest value; 0 for none.
pub fn span(values: impl Iterator<Item = f64>) -> f64 {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if lo <= hi {
        hi - lo
    } else {
        0.0
    }
}

/// Whether the robot's heading is fitted, and, when `auto` leaves it out for want of head
/// pitch, why (for the log): at one head pitch a heading error turns the views exactly as
/// a camera yaw does.
fn heading_fit(config: &CalibrationConfig, pitch_span_deg: f64) -> (Freedom, Option<String>) {
    if config.placement != Freedom::Free {
        return (Freedom::Fixed, None);
    }
    let min_pitch = config.heading_min_pitch_span_deg;
    auto_fit(config.heading, pitch_span_deg, min_pitch, || {
        format!(
            "head pitch spans {pitch_span_deg:.0}° (< {min_pitch:.0}°): the robot's heading and the camera's yaw cannot be told apart, taking the heading as placed (a heading error shows in the yaw offset)"
        )
    })
}

/// The caution a placement shift fitted from one head pose deserves (for the log): the
/// shift and the camera's yaw are then told apart by the directions of the lines in view,
/// which a worn field bends, and the σ does not cover that. On rendered worn fields
/// (`render --placement free --strong`, 120 views) 3 accepted answers are 0.28-0.55° off at
/// 3-7σ (6, up to 1.43°, before the fine stage dropped features drawn on plain carpet); from
/// four head poses (30 scenes) none.
fn placement_caution(config: &CalibrationConfig, views: usize) -> Option<String> {
    (config.placement == Freedom::Free && views == 1).then(|| {
        "one head pose with the placement fitted: on a worn field its shift and the camera's yaw are told apart by the lines' directions alone, and the yaw may be off beyond its σ; move the head through a few yaws".to_string()
    })
}

/// A correction's freedom under its mode: `auto` fits it when the views' head motion spans
/// `min_span` (deg), else leaves it out with `why`.
fn auto_fit(
    mode: BodyFit,
    span: f64,
    min_span: f64,
    why: impl FnOnce() -> String,
) -> (Freedom, Option<String>) {
    match mode {
        BodyFit::Fixed => (Freedom::Fixed, None),
        BodyFit::Free => (Freedom::Free, None),
        BodyFit::Auto if span >= min_span => (Freedom::Free, None),
        BodyFit::Auto => (Freedom::Fixed, Some(why())),
    }
}

/// The body state of a joint sample: head joints, hip height and torso tilt from the legs,
/// the torso tilt from the IMU where the backend has it.
pub fn body_state(joints: &JointSample) -> BodyState {
    let leg = |idx: [usize; 6]| {
        let deg = |k: usize| f64::from(joints.positions_rad[idx[k]]).to_degrees();
        LegJoints {
            hip_yaw_pitch_deg: deg(0),
            hip_roll_deg: deg(1),
            hip_pitch_deg: deg(2),
            knee_pitch_deg: deg(3),
            ankle_pitch_deg: deg(4),
            ankle_roll_deg: deg(5),
        }
    };
    let posture =
        if joints.positions_rad[LEFT_LEG[3]] == 0.0 && joints.positions_rad[RIGHT_LEG[3]] == 0.0 {
            // A backend that publishes no leg joints: the documented standing height.
            LegPosture::DEFAULT
        } else {
            LegPosture::from_legs(&leg(LEFT_LEG), &leg(RIGHT_LEG))
        };
    let (roll, pitch) = match joints.imu_angles_rad {
        Some([r, p]) => (f64::from(r).to_degrees(), f64::from(p).to_degrees()),
        None => (posture.torso_roll_deg, posture.torso_pitch_deg),
    };
    BodyState {
        torso_roll_deg: roll,
        torso_pitch_deg: pitch,
        head_yaw_deg: joints.head_yaw_deg(),
        head_pitch_deg: joints.head_pitch_deg(),
        hip_height_mm: posture.hip_height_mm,
    }
}

#[cfg(test)]
mod heading_tests {
    use super::*;

    #[test]
    fn auto_fits_the_heading_only_from_views_at_several_head_pitches() {
        let config = CalibrationConfig::default();
        assert_eq!(config.heading, BodyFit::Auto);
        assert_eq!(heading_fit(&config, 14.0), (Freedom::Free, None));
        let (heading, note) = heading_fit(&config, 3.0);
        assert_eq!(heading, Freedom::Fixed);
        assert!(note.unwrap().contains("head pitch spans 3°"));
        let fixed_placement = CalibrationConfig {
            placement: Freedom::Fixed,
            ..config.clone()
        };
        assert_eq!(heading_fit(&fixed_placement, 14.0), (Freedom::Fixed, None));
        let always = CalibrationConfig {
            heading: BodyFit::Free,
            ..config
        };
        assert_eq!(heading_fit(&always, 0.0), (Freedom::Free, None));
    }

    /// Catches a `[placement]` uncertainty that does not reach the fit, or a heading left
    /// as placed at one head pitch although its uncertainty is stated.
    #[test]
    fn a_stated_placement_uncertainty_is_fitted_as_a_prior_at_every_head_pose() {
        let config = CalibrationConfig::default();
        let stated = PlacementConfig {
            sigma_mm: Some(20.0),
            sigma_heading_deg: Some(1.0),
            ..PlacementConfig::default()
        };
        let (fit, note) = ViewCollector::new(&config, &stated).fit_options();
        assert_eq!((fit.placement, fit.heading), (Freedom::Free, Freedom::Free));
        assert_eq!(
            (fit.prior.position_mm, fit.prior.heading_deg),
            (Some(20.0), Some(1.0))
        );
        assert!(!note
            .unwrap_or_default()
            .contains("taking the heading as placed"));
        let (plain, note) = ViewCollector::new(&config, &PlacementConfig::default()).fit_options();
        assert_eq!(plain.heading, Freedom::Fixed);
        assert_eq!(plain.prior, PlacementPrior::NONE);
        assert!(note.unwrap().contains("taking the heading as placed"));
    }

    #[test]
    fn a_placement_fitted_from_one_head_pose_is_logged_with_a_caution() {
        let config = CalibrationConfig::default();
        assert_eq!(config.placement, Freedom::Free);
        assert!(placement_caution(&config, 1)
            .unwrap()
            .contains("move the head through a few yaws"));
        assert_eq!(placement_caution(&config, 2), None);
        let fixed = CalibrationConfig {
            placement: Freedom::Fixed,
            ..config
        };
        assert_eq!(placement_caution(&fixed, 1), None);
    }
}
