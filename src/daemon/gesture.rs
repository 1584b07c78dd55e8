//! The SPL calibration gesture, read from touch samples: press and release the front head
//! button, then press the chest button and hold it. The SPL rules enter their "Calibration"
//! robot state the same way (front head button, then the chest button for at least one
//! second), so our trigger never clashes with the chest button's game role: a chest press
//! without a head press just before it is the referee's penalize/unpenalize and never fires.
//!
//! The detector is a pure state machine over monotonic sample times, so it is tested with
//! scripted timelines instead of clocks. Contacts bounce: each button is debounced first (a
//! change counts only once it has lasted [`DEBOUNCE`]), and an accepted change is dated to
//! its first sample, so debouncing delays decisions but does not shift the measured times.
//!
//! Known limit: the head press must be released before the chest press starts; a chest press
//! that begins while the head button is still down is not part of a gesture.

use crate::daemon::config::TriggerConfig;
use std::time::Duration;

/// Shortest change of a button's contact that counts: shorter presses are ignored and
/// shorter releases inside a hold do not end it.
pub const DEBOUNCE: Duration = Duration::from_millis(30);

/// What one touch sample changed, for the log; only [`GestureEvent::Triggered`] starts a
/// calibration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GestureEvent {
    /// The front head button was pressed and released: a chest press may follow.
    HeadArmed,
    /// No chest press followed the head button in time; the gesture is abandoned.
    ArmExpired,
    /// The chest button went down in time after the head button: the hold is being timed.
    ChestHoldStarted,
    /// The chest button came up before the hold was long enough.
    HoldTooShort {
        /// How long it was held.
        held: Duration,
    },
    /// The gesture is complete: start a calibration (once per gesture).
    Triggered,
}

/// One button's contact with bounces filtered out.
#[derive(Debug, Clone, Copy, Default)]
struct Debounced {
    /// The accepted state.
    pressed: bool,
    /// When the raw contact started to differ from `pressed`, while it still does.
    change_since: Option<Duration>,
}

/// An accepted change of a button, dated to its first sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Edge {
    pressed: bool,
    at: Duration,
}

impl Debounced {
    /// Feeds one raw sample; returns the change it confirms, if any.
    fn update(&mut self, t: Duration, raw: bool) -> Option<Edge> {
        if raw == self.pressed {
            self.change_since = None;
            return None;
        }
        let since = *self.change_since.get_or_insert(t);
        if t.saturating_sub(since) >= DEBOUNCE {
            self.pressed = raw;
            self.change_since = None;
            return Some(Edge {
                pressed: raw,
                at: since,
            });
        }
        None
    }

    /// The start of a pending (not yet confirmed) change to `pressed`.
    fn pending(&self, pressed: bool) -> Option<Duration> {
        self.change_since.filter(|_| self.pressed != pressed)
    }
}

/// Where the gesture stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Waiting for the front head button.
    Idle,
    /// The front head button is down.
    HeadDown,
    /// The front head button came up at `released_at`; a chest press may follow.
    Armed { released_at: Duration },
    /// The chest button went down at `since` after an armed head press.
    ChestDown { since: Duration },
    /// Fired; waiting for the chest button to come up before a new gesture can start.
    Fired,
}

/// Debounced detector of the calibration gesture, fed with every touch sample.
#[derive(Debug, Clone)]
pub struct GestureDetector {
    /// The front head button must come first (the SPL gesture); standalone mode, whose
    /// framework is stopped, takes the chest hold alone.
    head_first: bool,
    chest_hold: Duration,
    head_to_chest: Duration,
    head: Debounced,
    chest: Debounced,
    phase: Phase,
}

impl GestureDetector {
    /// A detector with the hold and the head-to-chest window of `[trigger]`.
    pub fn new(config: &TriggerConfig) -> Self {
        Self {
            head_first: true,
            chest_hold: Duration::from_millis(config.chest_hold_ms),
            head_to_chest: Duration::from_millis(config.head_to_chest_ms),
            head: Debounced::default(),
            chest: Debounced::default(),
            phase: Phase::Idle,
        }
    }

    /// A detector of the chest button held `chest_hold_ms` alone, for standalone mode: the
    /// team framework is stopped, so the button has no game role to clash with.
    pub fn chest_only(config: &TriggerConfig) -> Self {
        Self {
            head_first: false,
            ..Self::new(config)
        }
    }

    /// Feeds one sample taken at monotonic time `t` (non-decreasing from call to call).
    ///
    /// Returns what the sample changed. When samples are far apart and one sample completes
    /// several steps, the last one is returned; [`GestureEvent::Triggered`] is always last,
    /// so it is never lost.
    pub fn update(
        &mut self,
        t: Duration,
        head_front_pressed: bool,
        chest_pressed: bool,
    ) -> Option<GestureEvent> {
        // 1. Debounce both buttons; take their confirmed changes in the order they happened.
        let head = self.head.update(t, head_front_pressed);
        let chest = self.chest.update(t, chest_pressed);
        let mut edges = [head.map(|e| (e, true)), chest.map(|e| (e, false))];
        edges.sort_by_key(|e| e.map(|(edge, _)| edge.at));
        let mut event = None;
        for (edge, is_head) in edges.into_iter().flatten() {
            event = self.on_edge(edge, is_head).or(event);
        }
        // 2. Time-outs and the hold, which need no change of contact.
        self.on_time(t).or(event)
    }

    fn on_edge(&mut self, edge: Edge, is_head: bool) -> Option<GestureEvent> {
        match (self.phase, is_head, edge.pressed) {
            // A new head press starts (or restarts) the gesture unless the chest is timing.
            (Phase::Idle | Phase::Armed { .. }, true, true) => {
                self.phase = Phase::HeadDown;
                None
            }
            (Phase::Idle, false, true) if !self.head_first => {
                self.phase = Phase::ChestDown { since: edge.at };
                Some(GestureEvent::ChestHoldStarted)
            }
            (Phase::HeadDown, true, false) => {
                self.phase = Phase::Armed {
                    released_at: edge.at,
                };
                Some(GestureEvent::HeadArmed)
            }
            (Phase::Armed { released_at }, false, true) => {
                if edge.at.saturating_sub(released_at) <= self.head_to_chest {
                    self.phase = Phase::ChestDown { since: edge.at };
                    Some(GestureEvent::ChestHoldStarted)
                } else {
                    self.phase = Phase::Idle;
                    Some(GestureEvent::ArmExpired)
                }
            }
            (Phase::ChestDown { since }, false, false) => {
                // The hold is decided only once a release is confirmed, which may come after
                // the hold was complete.
                self.phase = Phase::Idle;
                let held = edge.at.saturating_sub(since);
                Some(if held >= self.chest_hold {
                    GestureEvent::Triggered
                } else {
                    GestureEvent::HoldTooShort { held }
                })
            }
            (Phase::Fired, false, false) => {
                self.phase = Phase::Idle;
                None
            }
            _ => None,
        }
    }

    fn on_time(&mut self, t: Duration) -> Option<GestureEvent> {
        match self.phase {
            Phase::Armed { released_at } => {
                let deadline = released_at + self.head_to_chest;
                // A chest press still being debounced may have started in time.
                let press_in_time = self.chest.pending(true).is_some_and(|s| s <= deadline);
                if t > deadline && !press_in_time {
                    self.phase = Phase::Idle;
                    return Some(GestureEvent::ArmExpired);
                }
                None
            }
            Phase::ChestDown { since } => {
                // While a release is being debounced the hold may have ended at its start:
                // decide only once it is confirmed or turns out to be a bounce.
                if self.chest.pending(false).is_none() && t.saturating_sub(since) >= self.chest_hold
                {
                    self.phase = Phase::Fired;
                    return Some(GestureEvent::Triggered);
                }
                None
            }
            Phase::Idle | Phase::HeadDown | Phase::Fired => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// LoLA's sample period (~83 Hz).
    const STEP_MS: u64 = 12;

    /// Plays a timeline of `(duration_ms, head, chest)` segments sampled every `step_ms`,
    /// returning each event with its sample time (ms).
    fn play_with_step(
        config: &TriggerConfig,
        timeline: &[(u64, bool, bool)],
        step_ms: u64,
    ) -> Vec<(u64, GestureEvent)> {
        let mut detector = GestureDetector::new(config);
        let mut events = Vec::new();
        let mut t = 0;
        let mut segment_end = 0;
        for &(duration, head, chest) in timeline {
            segment_end += duration;
            while t < segment_end {
                if let Some(e) = detector.update(Duration::from_millis(t), head, chest) {
                    events.push((t, e));
                }
                t += step_ms;
            }
        }
        events
    }

    fn play(timeline: &[(u64, bool, bool)]) -> Vec<(u64, GestureEvent)> {
        play_with_step(&TriggerConfig::default(), timeline, STEP_MS)
    }

    fn kinds(events: &[(u64, GestureEvent)]) -> Vec<GestureEvent> {
        events.iter().map(|&(_, e)| e).collect()
    }

    fn triggers(events: &[(u64, GestureEvent)]) -> Vec<u64> {
        events
            .iter()
            .filter(|(_, e)| *e == GestureEvent::Triggered)
            .map(|&(t, _)| t)
            .collect()
    }

    const NONE: (bool, bool) = (false, false);

    fn seg(ms: u64, (head, chest): (bool, bool)) -> (u64, bool, bool) {
        (ms, head, chest)
    }

    const HEAD: (bool, bool) = (true, false);
    const CHEST: (bool, bool) = (false, true);

    #[test]
    fn head_then_chest_held_one_second_fires_once_at_the_hold_end() {
        let events = play(&[
            seg(100, NONE),
            seg(200, HEAD),
            seg(500, NONE),
            seg(1500, CHEST),
            seg(300, NONE),
        ]);
        assert_eq!(
            kinds(&events),
            [
                GestureEvent::HeadArmed,
                GestureEvent::ChestHoldStarted,
                GestureEvent::Triggered
            ]
        );
        // Chest down at 800 ms (first sample 804); the hold completes at 1804, debounce aside.
        let fired = triggers(&events)[0];
        assert!((1800..1830).contains(&fired), "fired at {fired} ms");
    }

    #[test]
    fn standalone_takes_the_chest_hold_alone_and_still_times_it() {
        let config = TriggerConfig::default();
        let mut d = GestureDetector::chest_only(&config);
        let mut fired = Vec::new();
        let mut t = 0;
        while t <= 4000 {
            let chest = (500..1700).contains(&t) || (2500..2900).contains(&t);
            if d.update(Duration::from_millis(t), false, chest) == Some(GestureEvent::Triggered) {
                fired.push(t);
            }
            t += 12;
        }
        // Fired once, a second after the first press began; the 0.4 s press is too short.
        assert_eq!(fired.len(), 1, "{fired:?}");
        assert!((1500..1560).contains(&fired[0]), "{fired:?}");
        let mut spl = GestureDetector::new(&config);
        let none = (0..400).any(|k| {
            spl.update(Duration::from_millis(k * 12), false, k > 40)
                == Some(GestureEvent::Triggered)
        });
        assert!(!none, "the SPL gesture needs the head button first");
    }

    #[test]
    fn chest_held_forever_fires_only_once() {
        let events = play(&[seg(200, HEAD), seg(300, NONE), seg(20_000, CHEST)]);
        assert_eq!(triggers(&events).len(), 1, "{events:?}");
    }

    #[test]
    fn chest_press_without_head_press_never_fires() {
        let events = play(&[
            seg(100, NONE),
            seg(5000, CHEST),
            seg(500, NONE),
            seg(3000, CHEST),
        ]);
        assert!(events.is_empty(), "{events:?}");
    }

    #[test]
    fn hold_shorter_than_chest_hold_ms_does_not_fire() {
        let events = play(&[
            seg(200, HEAD),
            seg(300, NONE),
            seg(900, CHEST),
            seg(2000, NONE),
        ]);
        assert_eq!(triggers(&events), Vec::<u64>::new());
        let held = events.iter().find_map(|(_, e)| match e {
            GestureEvent::HoldTooShort { held } => Some(*held),
            _ => None,
        });
        let held = held.expect("a too-short hold is reported").as_millis();
        assert!((890..=910).contains(&held), "held {held} ms");
    }

    /// Catches deciding the hold while its release is still being debounced: the hold
    /// reaches 1 s only on the samples after the chest came up.
    #[test]
    fn release_just_before_the_hold_is_complete_does_not_fire() {
        let events = play(&[
            seg(200, HEAD),
            seg(300, NONE),
            seg(990, CHEST),
            seg(500, NONE),
        ]);
        assert_eq!(triggers(&events), Vec::<u64>::new(), "{events:?}");
        // Sampled every 12 ms: the chest is seen from 504 ms to 1488 ms, up at 1500 ms.
        assert!(
            kinds(&events).contains(&GestureEvent::HoldTooShort {
                held: Duration::from_millis(996)
            }),
            "{events:?}"
        );
    }

    /// The other side of the same boundary: a release confirmed after a complete hold fires.
    #[test]
    fn release_right_after_the_hold_is_complete_still_fires() {
        let events = play(&[
            seg(200, HEAD),
            seg(300, NONE),
            seg(1010, CHEST),
            seg(500, NONE),
        ]);
        assert_eq!(triggers(&events).len(), 1, "{events:?}");
    }

    /// Catches expiring the window while a chest press that began inside it is still being
    /// debounced.
    #[test]
    fn chest_press_starting_at_the_end_of_the_window_fires() {
        // Head released at 204 ms, window ends at 3204 ms, chest first seen at 3192 ms.
        let events = play(&[seg(200, HEAD), seg(2990, NONE), seg(1200, CHEST)]);
        assert_eq!(triggers(&events).len(), 1, "{events:?}");
    }

    #[test]
    fn chest_press_after_the_head_to_chest_window_does_not_fire() {
        // The head is released at 200 ms; the window is 3000 ms; the chest comes at 3700 ms.
        let events = play(&[seg(200, HEAD), seg(3500, NONE), seg(2000, CHEST)]);
        assert_eq!(
            kinds(&events),
            [GestureEvent::HeadArmed, GestureEvent::ArmExpired]
        );
        let expired = events[1].0;
        assert!((3200..3230).contains(&expired), "expired at {expired} ms");
    }

    #[test]
    fn chest_press_just_inside_the_window_fires() {
        let events = play(&[seg(200, HEAD), seg(2950, NONE), seg(1200, CHEST)]);
        assert_eq!(triggers(&events).len(), 1, "{events:?}");
    }

    #[test]
    fn bounce_shorter_than_debounce_is_not_a_head_press() {
        // A 20 ms head contact (two samples), then a proper chest hold.
        let events = play(&[
            seg(100, NONE),
            seg(20, HEAD),
            seg(300, NONE),
            seg(1500, CHEST),
        ]);
        assert!(events.is_empty(), "{events:?}");
    }

    #[test]
    fn release_bounce_inside_the_hold_does_not_end_it() {
        // 600 ms held, a 12 ms bounce open, 600 ms held again: one 1.2 s hold.
        let events = play(&[
            seg(200, HEAD),
            seg(300, NONE),
            seg(600, CHEST),
            seg(12, NONE),
            seg(600, CHEST),
            seg(500, NONE),
        ]);
        assert_eq!(triggers(&events).len(), 1, "{events:?}");
        assert!(!kinds(&events)
            .iter()
            .any(|e| matches!(e, GestureEvent::HoldTooShort { .. })));
    }

    #[test]
    fn release_longer_than_debounce_ends_the_hold() {
        // 600 ms + 60 ms open + 600 ms: two short holds, no trigger.
        let events = play(&[
            seg(200, HEAD),
            seg(300, NONE),
            seg(600, CHEST),
            seg(60, NONE),
            seg(600, CHEST),
            seg(500, NONE),
        ]);
        assert_eq!(triggers(&events), Vec::<u64>::new(), "{events:?}");
        assert!(kinds(&events).contains(&GestureEvent::HoldTooShort {
            held: Duration::from_millis(600)
        }));
    }

    #[test]
    fn bouncy_head_press_still_arms() {
        // The head contact chatters at its start and end.
        let events = play(&[
            seg(12, HEAD),
            seg(12, NONE),
            seg(200, HEAD),
            seg(12, NONE),
            seg(12, HEAD),
            seg(400, NONE),
            seg(1200, CHEST),
        ]);
        assert_eq!(
            kinds(&events),
            [
                GestureEvent::HeadArmed,
                GestureEvent::ChestHoldStarted,
                GestureEvent::Triggered
            ]
        );
    }

    #[test]
    fn two_gestures_in_a_row_fire_twice() {
        let gesture = [
            seg(200, HEAD),
            seg(300, NONE),
            seg(1500, CHEST),
            seg(500, NONE),
        ];
        let timeline: Vec<_> = gesture.iter().chain(gesture.iter()).copied().collect();
        let events = play(&timeline);
        assert_eq!(triggers(&events).len(), 2, "{events:?}");
    }

    #[test]
    fn a_second_chest_hold_without_a_new_head_press_does_not_fire() {
        let events = play(&[
            seg(200, HEAD),
            seg(300, NONE),
            seg(1500, CHEST),
            seg(500, NONE),
            seg(1500, CHEST),
            seg(500, NONE),
        ]);
        assert_eq!(triggers(&events).len(), 1, "{events:?}");
    }

    #[test]
    fn chest_pressed_while_head_is_down_does_not_count() {
        // Both down together, head released first: the chest press began before arming.
        let events = play(&[seg(200, HEAD), seg(300, (true, true)), seg(2000, CHEST)]);
        assert_eq!(triggers(&events), Vec::<u64>::new(), "{events:?}");
    }

    #[test]
    fn hold_and_window_come_from_the_config() {
        let config = TriggerConfig {
            chest_hold_ms: 2000,
            head_to_chest_ms: 500,
            ..TriggerConfig::default()
        };
        let late = play_with_step(
            &config,
            &[seg(200, HEAD), seg(700, NONE), seg(3000, CHEST)],
            12,
        );
        assert_eq!(triggers(&late), Vec::<u64>::new(), "{late:?}");
        let short = play_with_step(
            &config,
            &[seg(200, HEAD), seg(300, NONE), seg(1500, CHEST)],
            12,
        );
        assert_eq!(triggers(&short), Vec::<u64>::new(), "{short:?}");
        let good = play_with_step(
            &config,
            &[seg(200, HEAD), seg(300, NONE), seg(2500, CHEST)],
            12,
        );
        assert_eq!(triggers(&good).len(), 1, "{good:?}");
    }

    #[test]
    fn sparse_samples_still_measure_the_hold_from_the_first_sample() {
        // Polled every 100 ms: the hold of 1.05 s fires, a hold of 0.95 s does not.
        let long = play_with_step(
            &TriggerConfig::default(),
            &[
                seg(200, HEAD),
                seg(300, NONE),
                seg(1100, CHEST),
                seg(500, NONE),
            ],
            100,
        );
        assert_eq!(triggers(&long).len(), 1, "{long:?}");
        let short = play_with_step(
            &TriggerConfig::default(),
            &[
                seg(200, HEAD),
                seg(300, NONE),
                seg(900, CHEST),
                seg(500, NONE),
            ],
            100,
        );
        assert_eq!(triggers(&short), Vec::<u64>::new(), "{short:?}");
    }
}
