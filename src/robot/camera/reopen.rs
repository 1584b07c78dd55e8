//! Keeps frames coming across a camera that is missing at start, unplugged, reset or
//! stalled: the source is closed and opened again after a growing pause (100 ms doubling to
//! 5 s), so the daemon waits for the camera instead of exiting. Errors that reopening cannot
//! cure (a wrong format, size or control) are passed on at once.

use super::config::CameraConfig;
use super::error::CameraError;
use super::{open, source_name, Frame, FrameSource};
use std::time::{Duration, Instant};
use tracing::info;

/// Pauses between reopening attempts: `initial`, doubling each failure, at most `max`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Backoff {
    initial: Duration,
    max: Duration,
    next: Duration,
}

impl Backoff {
    /// First pause after a failure.
    pub const INITIAL: Duration = Duration::from_millis(100);
    /// Longest pause: how late a camera that comes back is noticed at worst.
    pub const MAX: Duration = Duration::from_secs(5);

    /// Pauses from `initial` doubling up to `max`.
    pub fn new(initial: Duration, max: Duration) -> Self {
        Self {
            initial,
            max,
            next: initial.min(max),
        }
    }

    /// The pause before the next attempt; each call doubles the one after.
    pub fn next_delay(&mut self) -> Duration {
        let delay = self.next;
        self.next = (delay * 2).min(self.max);
        delay
    }

    /// Back to `initial`, after a frame came.
    pub fn reset(&mut self) {
        self.next = self.initial.min(self.max);
    }
}

impl Default for Backoff {
    fn default() -> Self {
        Self::new(Self::INITIAL, Self::MAX)
    }
}

type Opener = Box<dyn FnMut() -> Result<Box<dyn FrameSource>, CameraError> + Send>;

/// A frame source that reopens its camera whenever it goes away or stalls.
pub struct ReopeningSource {
    name: String,
    opener: Opener,
    source: Option<Box<dyn FrameSource>>,
    backoff: Backoff,
    next_attempt: Option<Instant>,
    attempt: u32,
    last_error: Option<CameraError>,
}

impl ReopeningSource {
    /// The configured camera ([`open`]), opened on the first frame asked for.
    pub fn new(config: &CameraConfig) -> Self {
        let config = config.clone();
        Self::with_opener(source_name(&config), move || open(&config))
    }

    /// Any source, opened by `opener` and named `name` in the log.
    pub fn with_opener(
        name: impl Into<String>,
        opener: impl FnMut() -> Result<Box<dyn FrameSource>, CameraError> + Send + 'static,
    ) -> Self {
        Self {
            name: name.into(),
            opener: Box::new(opener),
            source: None,
            backoff: Backoff::default(),
            next_attempt: None,
            attempt: 0,
            last_error: None,
        }
    }

    /// Other pauses between attempts than 100 ms doubling to 5 s.
    pub fn with_backoff(mut self, backoff: Backoff) -> Self {
        self.backoff = backoff;
        self
    }

    /// Whether a source is open now.
    pub fn is_open(&self) -> bool {
        self.source.is_some()
    }

    /// The next frame, opening and reopening the camera as needed until `deadline`, then
    /// [`CameraError::NoFrameBefore`] with the last reason. A frame being waited for when the
    /// deadline passes is still waited for, so the deadline may be overrun by up to one
    /// stall timeout.
    pub fn next_frame_until(&mut self, deadline: Instant) -> Result<Frame, CameraError> {
        let started = Instant::now();
        loop {
            if let Some(source) = self.source.as_mut() {
                match source.next_frame() {
                    Ok(frame) => {
                        self.backoff.reset();
                        self.attempt = 0;
                        self.last_error = None;
                        return Ok(frame);
                    }
                    Err(error) if error.is_transient() => {
                        let pause = self.backoff.next_delay();
                        info!(
                            device = %self.name,
                            %error,
                            reopen_in_ms = pause.as_millis() as u64,
                            "camera {} lost ({error}); reopening in {} ms",
                            self.name,
                            pause.as_millis()
                        );
                        self.source = None;
                        self.next_attempt = Some(Instant::now() + pause);
                        self.last_error = Some(error);
                    }
                    Err(error) => return Err(error),
                }
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(CameraError::NoFrameBefore {
                    device: self.name.clone(),
                    waited_ms: now.duration_since(started).as_millis() as u64,
                    last: self.last_error.take().map(Box::new),
                });
            }
            match self.next_attempt {
                Some(due) if due > now => std::thread::sleep(due.min(deadline) - now),
                _ => self.attempt_open()?,
            }
        }
    }

    /// One opening attempt; a transient failure schedules the next one.
    fn attempt_open(&mut self) -> Result<(), CameraError> {
        self.attempt += 1;
        tracing::debug!(device = %self.name, attempt = self.attempt, "opening camera");
        match (self.opener)() {
            Ok(source) => {
                info!(device = %self.name, "camera {} open: {}", self.name, source.describe());
                self.source = Some(source);
                self.next_attempt = None;
                Ok(())
            }
            Err(error) if error.is_transient() => {
                let pause = self.backoff.next_delay();
                info!(
                    device = %self.name,
                    attempt = self.attempt,
                    %error,
                    retry_in_ms = pause.as_millis() as u64,
                    "camera {} not available ({error}); retrying in {} ms",
                    self.name,
                    pause.as_millis()
                );
                self.next_attempt = Some(Instant::now() + pause);
                self.last_error = Some(error);
                Ok(())
            }
            Err(error) => Err(error),
        }
    }
}

impl FrameSource for ReopeningSource {
    fn describe(&self) -> String {
        match &self.source {
            Some(source) => format!("{} (reopened when lost)", source.describe()),
            None => format!("camera {} (not open yet; retrying)", self.name),
        }
    }

    /// Waits until a frame or an error reopening cannot cure
    /// ([`ReopeningSource::next_frame_until`], an hour at a time).
    fn next_frame(&mut self) -> Result<Frame, CameraError> {
        const A_WHILE: Duration = Duration::from_secs(3600);
        loop {
            match self.next_frame_until(Instant::now() + A_WHILE) {
                Err(CameraError::NoFrameBefore { .. }) => continue,
                result => return result,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::VecDeque;
    use std::io;
    use std::sync::{Arc, Mutex};

    #[test]
    fn backoff_doubles_to_its_cap_and_resets() {
        let mut backoff = Backoff::default();
        let delays: Vec<u64> = (0..8)
            .map(|_| backoff.next_delay().as_millis() as u64)
            .collect();
        assert_eq!(delays, [100, 200, 400, 800, 1600, 3200, 5000, 5000]);
        backoff.reset();
        assert_eq!(backoff.next_delay(), Duration::from_millis(100));
    }

    /// Hands out a scripted sequence of results.
    struct Scripted(VecDeque<Result<Frame, CameraError>>);

    impl FrameSource for Scripted {
        fn describe(&self) -> String {
            "scripted".into()
        }
        fn next_frame(&mut self) -> Result<Frame, CameraError> {
            self.0.pop_front().unwrap_or_else(|| Err(gone()))
        }
    }

    fn frame(sequence: u32) -> Frame {
        Frame {
            luma: image::GrayImage::new(2, 2),
            timestamp: Duration::from_millis(sequence.into()),
            sequence,
        }
    }

    fn gone() -> CameraError {
        CameraError::Disconnected {
            device: "scripted".into(),
            source: io::Error::from_raw_os_error(libc::ENODEV),
        }
    }

    fn missing() -> CameraError {
        CameraError::NotFound {
            device: "scripted".into(),
        }
    }

    type Openings = Arc<Mutex<VecDeque<Result<Vec<Result<Frame, CameraError>>, CameraError>>>>;

    fn reopening(openings: &Openings) -> ReopeningSource {
        let openings = Arc::clone(openings);
        let opener = move || match openings.lock().unwrap().pop_front() {
            Some(Ok(frames)) => Ok(Box::new(Scripted(frames.into())) as Box<dyn FrameSource>),
            Some(Err(error)) => Err(error),
            None => Err(missing()),
        };
        let fast = Backoff::new(Duration::from_micros(1), Duration::from_micros(1));
        ReopeningSource::with_opener("scripted", opener).with_backoff(fast)
    }

    fn far() -> Instant {
        Instant::now() + Duration::from_secs(60)
    }

    #[test]
    fn missing_at_start_then_lost_then_back() {
        let openings: Openings = Arc::new(Mutex::new(VecDeque::from([
            Err(missing()),
            Err(missing()),
            Ok(vec![Ok(frame(1)), Err(gone())]),
            Err(missing()),
            Ok(vec![Ok(frame(2))]),
        ])));
        let mut source = reopening(&openings);
        assert_eq!(source.next_frame_until(far()).unwrap().sequence, 1);
        assert_eq!(source.next_frame_until(far()).unwrap().sequence, 2);
        assert!(openings.lock().unwrap().is_empty());
    }

    #[test]
    fn deadline_reports_the_last_reason() {
        let openings: Openings = Arc::new(Mutex::new(VecDeque::new()));
        let mut source = reopening(&openings);
        let error = source.next_frame_until(Instant::now()).unwrap_err();
        assert!(matches!(
            &error,
            CameraError::NoFrameBefore { last: None, .. }
        ));
        let error = source
            .next_frame_until(Instant::now() + Duration::from_millis(20))
            .unwrap_err();
        let CameraError::NoFrameBefore {
            last: Some(last), ..
        } = &error
        else {
            panic!("expected NoFrameBefore with a reason, got {error}");
        };
        assert!(matches!(**last, CameraError::NotFound { .. }));
        assert!(error.to_string().contains("not found"), "{error}");
    }

    #[test]
    fn permanent_errors_are_not_retried() {
        let wrong_size = CameraError::SizeNotOffered {
            device: "scripted".into(),
            width: 640,
            height: 480,
            given_width: 320,
            given_height: 240,
            offered: String::new(),
        };
        let openings: Openings =
            Arc::new(Mutex::new(VecDeque::from([Err(wrong_size), Ok(vec![])])));
        let mut source = reopening(&openings);
        let error = source.next_frame_until(far()).unwrap_err();
        assert!(
            matches!(error, CameraError::SizeNotOffered { .. }),
            "{error}"
        );
        assert_eq!(openings.lock().unwrap().len(), 1);
    }
}
