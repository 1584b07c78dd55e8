//! Frames from the upper camera: V4L2 capture (the `v4l` crate) or the simulated robot's
//! frame socket, behind one blocking [`FrameSource`] trait. Frames are grey (luma only) and
//! upright, stamped on CLOCK_MONOTONIC so they can be paired with joint samples.
//!
//! [`open`] opens once and fails fast with an error that names the fix;
//! [`ReopeningSource`] keeps the daemon alive across a missing, unplugged or stalled camera.

mod config;
mod controls;
mod error;
mod reopen;
mod socket;
mod v4l2;
mod yuyv;

pub use super::monotonic_now;
pub use config::{CameraConfig, FlipMode, FrameSourceKind};
pub use controls::control_key;
pub use error::CameraError;
pub use reopen::{Backoff, ReopeningSource};
pub use socket::{serve_frames, FrameServer, SimFrameSource, HEADER_LEN, MAGIC, REQUEST_FRAME};
pub use v4l2::V4l2Source;
pub use yuyv::{luma_from_yuyv, ShortBuffer};

use std::time::Duration;

/// One upright grey frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The luma plane, turned upright.
    pub luma: image::GrayImage,
    /// When it was captured, on CLOCK_MONOTONIC (the V4L2 buffer timestamp).
    pub timestamp: Duration,
    /// The driver's frame counter; a gap means frames were dropped.
    pub sequence: u32,
}

/// A camera that hands out frames one at a time.
pub trait FrameSource: Send {
    /// One line naming the source and its mode, for the journal.
    fn describe(&self) -> String;
    /// Blocks until the next frame, at most the stall timeout (then [`CameraError::Stalled`]).
    fn next_frame(&mut self) -> Result<Frame, CameraError>;
}

/// Opens the configured source once: V4L2 device or simulator socket. Fails at once when it
/// is missing; wrap it in [`ReopeningSource`] to wait for it instead.
pub fn open(config: &CameraConfig) -> Result<Box<dyn FrameSource>, CameraError> {
    validate(config)?;
    Ok(match config.source {
        FrameSourceKind::V4l2 => Box::new(V4l2Source::open(config)?),
        FrameSourceKind::Sim => Box::new(SimFrameSource::open(config)?),
    })
}

/// The device node or socket a config reads from, as shown in messages.
pub fn source_name(config: &CameraConfig) -> String {
    match config.source {
        FrameSourceKind::V4l2 => config.device.display().to_string(),
        FrameSourceKind::Sim => config.sim_socket.display().to_string(),
    }
}

/// Values no camera can meet, refused before any device is touched.
fn validate(config: &CameraConfig) -> Result<(), CameraError> {
    let invalid = |key, value: u64, expected| {
        Err(CameraError::Config {
            key,
            value: value.to_string(),
            expected,
        })
    };
    if config.width == 0 || !config.width.is_multiple_of(2) {
        return invalid(
            "width",
            config.width.into(),
            "an even number of pixels (640 or 1280)",
        );
    }
    if config.height == 0 {
        return invalid(
            "height",
            config.height.into(),
            "a positive number of pixels (480 or 960)",
        );
    }
    if config.fps == 0 {
        return invalid("fps", config.fps.into(), "a positive frame rate (30)");
    }
    if config.buffers == 0 || config.buffers > 32 {
        return invalid("buffers", config.buffers.into(), "1 to 32 mmap buffers (4)");
    }
    if config.stall_timeout_ms == 0 || config.stall_timeout_ms > i32::MAX as u64 {
        return invalid(
            "stall_timeout_ms",
            config.stall_timeout_ms,
            "a positive time in ms (1000)",
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odd_width_is_refused_before_opening() {
        let config = CameraConfig {
            width: 641,
            device: "/nonexistent/video".into(),
            ..CameraConfig::default()
        };
        let message = open(&config).err().unwrap().to_string();
        assert_eq!(
            message,
            "[camera] width = 641: expected an even number of pixels (640 or 1280)"
        );
    }

    #[test]
    fn monotonic_clock_does_not_go_back() {
        let (a, b) = (monotonic_now(), monotonic_now());
        assert!(b >= a && a > Duration::ZERO);
    }
}
