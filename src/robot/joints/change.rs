//! Freshness for layouts without a timestamp on our clock (libbhuman, naodevilsbase): a
//! sample is as old as the moment its content was first seen to change.
//!
//! Both writers publish once per LoLA cycle and the content changes every cycle (libbhuman's
//! newest-buffer index rotates on every publish; Nao Devils' ms timestamp advances), so
//! "nothing changed for `max_age`" means the writer is gone. The very first look gives no
//! evidence at all (a dead writer leaves its last sample behind), so a sample is only
//! accepted after one change was seen; until then the reader waits at most `max_age`.
//! The time of a change is taken *before* the copy that saw it, so it is never later than
//! the moment the writer replaced that content.

use super::{millis, monotonic_now, JointError, JointSample};
use std::time::Duration;

/// How often a first read looks again while it waits for the first change.
const POLL: Duration = Duration::from_millis(1);

/// What the newest look says about freshness.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Freshness {
    /// The content changed at least once since the first look; it is this old as of `since`.
    Seen {
        /// Monotonic time the current content was first seen.
        since: Duration,
    },
    /// No change seen yet since the first look at `since`.
    Unconfirmed {
        /// Monotonic time of the first look.
        since: Duration,
    },
}

/// Remembers the last content and when it first appeared.
#[derive(Debug, Default)]
pub(crate) struct ChangeClock {
    last: Option<Vec<u32>>,
    since: Duration,
    confirmed: bool,
}

impl ChangeClock {
    /// Records a look at `content` taken at monotonic time `at`.
    pub(crate) fn observe(&mut self, content: &[u32], at: Duration) -> Freshness {
        match &self.last {
            None => {
                self.last = Some(content.to_vec());
                self.since = at;
            }
            Some(last) if last.as_slice() != content => {
                self.last = Some(content.to_vec());
                self.since = at;
                self.confirmed = true;
            }
            Some(_) => {}
        }
        if self.confirmed {
            Freshness::Seen { since: self.since }
        } else {
            Freshness::Unconfirmed { since: self.since }
        }
    }
}

/// One look at the memory: the content that must change (everything the writer rewrites each
/// cycle) and the sample decoded from the same consistent copy.
pub(crate) type Look = (Vec<u32>, JointSample);

/// Takes looks until one is known fresh: dates the sample by the first sighting of its
/// content, refuses it once that is older than `max_age`, and on a first read waits (polling)
/// at most `max_age` for the first change.
pub(crate) fn read_fresh(
    clock: &mut ChangeClock,
    max_age: Duration,
    backend: &'static str,
    name: &str,
    mut look: impl FnMut() -> Result<Look, JointError>,
) -> Result<JointSample, JointError> {
    let stale = |age: Duration| JointError::Stale {
        backend,
        name: name.to_string(),
        age_ms: millis(age),
        limit_ms: millis(max_age),
        tried_ms: None,
    };
    loop {
        let at = monotonic_now();
        let (content, mut sample) = look()?;
        let now = monotonic_now();
        match clock.observe(&content, at) {
            Freshness::Seen { since } => {
                let age = now.saturating_sub(since);
                if age > max_age {
                    return Err(stale(age));
                }
                sample.timestamp = since;
                return Ok(sample);
            }
            Freshness::Unconfirmed { since } => {
                let waited = now.saturating_sub(since);
                if waited > max_age {
                    return Err(stale(waited));
                }
                std::thread::sleep(POLL);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn the_first_look_is_unconfirmed_and_a_change_dates_the_sample() {
        let mut clock = ChangeClock::default();
        assert_eq!(
            clock.observe(&[1, 2], 10 * MS),
            Freshness::Unconfirmed { since: 10 * MS }
        );
        assert_eq!(
            clock.observe(&[1, 2], 30 * MS),
            Freshness::Unconfirmed { since: 10 * MS }
        );
        assert_eq!(
            clock.observe(&[1, 3], 42 * MS),
            Freshness::Seen { since: 42 * MS }
        );
        // Unchanged content keeps its first-seen time, so its age grows until it is stale.
        assert_eq!(
            clock.observe(&[1, 3], 500 * MS),
            Freshness::Seen { since: 42 * MS }
        );
        // Going back to an older content is still a change (a restarted writer).
        assert_eq!(
            clock.observe(&[1, 2], 510 * MS),
            Freshness::Seen { since: 510 * MS }
        );
    }
}
