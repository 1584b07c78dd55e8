//! The head's tour of a standalone calibration: to each pose of `[standalone]` in turn, held
//! there until the view collector has taken a view at it, then on to the next. The collector
//! still decides what a view is (the head still, a new pose, a usable frame); the tour only
//! moves the head and waits, so a calibration reads the same with a person turning the head.

use super::leds;
use crate::daemon::config::StandaloneConfig;
use crate::robot::lola::HeadControl;
use std::time::{Duration, Instant};
use tracing::{info, warn};

/// The head is at a pose when both joints are this close to it (deg).
pub const REACH_TOLERANCE_DEG: f64 = 1.0;

/// Where the tour is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// On the way to the pose, since then.
    Moving { since: Instant },
    /// At the pose since then, waiting for a view; `views` were taken before it.
    Holding { since: Instant, views: usize },
    /// Every pose visited.
    Done,
}

/// What the tour did this step.
#[derive(Debug, Clone, PartialEq)]
pub enum TourStep {
    /// On the way to a pose: a frame now would show the head before it got there.
    Moving,
    /// Held at a pose: a frame now may be its view.
    Holding,
    /// Every pose visited: collect no more.
    Done,
    /// The tour cannot go on: why (nothing is written).
    Failed(String),
}

/// The head's tour of one calibration. Dropping it lets the head go.
pub struct HeadTour {
    head: HeadControl,
    poses: Vec<[f64; 2]>,
    /// The pose being visited.
    index: usize,
    phase: Phase,
    reach: Duration,
    hold: Duration,
    /// Poses left without a view.
    skipped: usize,
}

impl HeadTour {
    /// Starts the tour: the head is stiffened and sent to the first pose.
    pub fn start(head: HeadControl, config: &StandaloneConfig) -> Self {
        head.rearm();
        let poses = config.poses();
        head.set_leds(leds::calibrating(0, poses.len()));
        info!(
            poses = poses.len(),
            "moving the head through {} poses (yaws {:?}°, pitches {:?}°)",
            poses.len(),
            config.yaws_deg,
            config.pitches_deg
        );
        Self {
            head,
            poses,
            index: 0,
            phase: Phase::Moving {
                since: Instant::now(),
            },
            reach: Duration::from_millis(config.reach_ms),
            hold: Duration::from_millis(config.hold_ms),
            skipped: 0,
        }
    }

    /// One step, with `views` the collector's views so far: renews the head's goal (the
    /// watchdog's heartbeat) and moves on when the view at this pose is taken.
    pub fn step(&mut self, views: usize) -> TourStep {
        let Some(&pose) = self.poses.get(self.index) else {
            return TourStep::Done;
        };
        if let Err(e) = self.head.steer(pose) {
            return TourStep::Failed(format!("the head cannot be moved: {e}"));
        }
        let Some(status) = self.head.status() else {
            let lost = self.head.lost().unwrap_or_default();
            return TourStep::Failed(format!("the head cannot be moved: {lost}"));
        };
        let [yaw, pitch] = status.measured_deg;
        let reached = (yaw - pose[0]).abs() <= REACH_TOLERANCE_DEG
            && (pitch - pose[1]).abs() <= REACH_TOLERANCE_DEG;
        match self.phase {
            Phase::Moving { since } if reached => {
                tracing::debug!(
                    pose = self.index + 1,
                    "head at yaw {yaw:+.1}°, pitch {pitch:+.1}°"
                );
                self.phase = Phase::Holding {
                    since: Instant::now(),
                    views,
                };
                let _ = since;
            }
            Phase::Moving { since } if since.elapsed() > self.reach => {
                return TourStep::Failed(format!(
                    "the head did not reach pose {} of {} (yaw {:+.0}°, pitch {:+.0}°) in {:.1} s: it stays at yaw {yaw:+.1}°, pitch {pitch:+.1}°; is it held, or does something block it?",
                    self.index + 1,
                    self.poses.len(),
                    pose[0],
                    pose[1],
                    self.reach.as_secs_f64()
                ));
            }
            // Pushed off its pose (a hand overrules the low stiffness): no view here until
            // it is back, and the reach time starts again.
            Phase::Holding { .. } if !reached => {
                self.phase = Phase::Moving {
                    since: Instant::now(),
                };
            }
            Phase::Holding { views: before, .. } if views > before => self.next(views),
            Phase::Holding { since, .. } if since.elapsed() > self.hold => {
                warn!(
                    pose = self.index + 1,
                    "no view at pose {} (yaw {:+.0}°, pitch {:+.0}°) in {:.1} s; moving on",
                    self.index + 1,
                    pose[0],
                    pose[1],
                    self.hold.as_secs_f64()
                );
                self.skipped += 1;
                self.next(views);
            }
            _ => {}
        }
        match self.phase {
            Phase::Done => TourStep::Done,
            Phase::Moving { .. } => TourStep::Moving,
            Phase::Holding { .. } => TourStep::Holding,
        }
    }

    fn next(&mut self, views: usize) {
        self.index += 1;
        self.head
            .set_leds(leds::calibrating(views, self.poses.len()));
        self.phase = if self.index < self.poses.len() {
            Phase::Moving {
                since: Instant::now(),
            }
        } else {
            Phase::Done
        };
    }

    /// Poses left without a view.
    pub fn skipped(&self) -> usize {
        self.skipped
    }

    /// Lets the head go and waits (briefly) until it is limp.
    pub fn finish(self) {
        self.head.release();
        if !self.head.wait_limp(Duration::from_secs(6)) {
            warn!("the head's stiffness did not reach 0 in 6 s");
        }
    }
}

impl Drop for HeadTour {
    fn drop(&mut self) {
        self.head.release();
    }
}
