//! The V4L2 backend: open the node, check it can stream video, negotiate YUYV at the
//! configured size, ask for the frame rate, set flip and controls, then capture by mmap
//! streaming. Each frame's luma is copied out of the driver's buffer in one pass (turned by
//! 180° there for `flip = "software"`); the buffer goes back to the driver on the next call.

use super::config::{CameraConfig, FlipMode};
use super::controls;
use super::error::{is_gone, CameraError};
use super::yuyv::luma_from_yuyv;
use super::{monotonic_now, Frame, FrameSource};
use image::GrayImage;
use std::io;
use std::mem::ManuallyDrop;
use std::time::{Duration, Instant};
use tracing::{debug, info};
use v4l::buffer::{Flags as BufferFlags, Metadata, Type};
use v4l::capability::Flags as CapabilityFlags;
use v4l::framesize::FrameSizeEnum;
use v4l::io::mmap::Stream as MmapStream;
use v4l::io::traits::CaptureStream;
use v4l::video::capture::Parameters;
use v4l::video::Capture;
use v4l::{Device, Format, FourCC};

const YUYV: FourCC = FourCC { repr: *b"YUYV" };

/// Extra patience for the first frame after STREAMON: sensors take a moment to start.
const STARTUP_GRACE: Duration = Duration::from_secs(3);

/// A V4L2 capture device streaming YUYV through mmap buffers.
pub struct V4l2Source {
    device_name: String,
    description: String,
    stream: ManuallyDrop<MmapStream<'static>>,
    width: u32,
    height: u32,
    stride: usize,
    rotate_180: bool,
    stall_timeout: Duration,
    /// After a timed-out dequeue the buffer handed out last is still queued: one buffer must
    /// be taken out before the stream may queue it again.
    requeue_pending: bool,
    /// A frame has come since the stream started.
    streaming: bool,
    clock_noted: bool,
}

impl V4l2Source {
    /// Opens `config.device` and prepares streaming; the stream starts with the first frame.
    pub fn open(config: &CameraConfig) -> Result<Self, CameraError> {
        let name = config.device.display().to_string();
        let device = Device::with_path(&config.device).map_err(|e| open_error(&name, e))?;
        let (card, driver) = check_capabilities(&device, &name)?;
        let format = negotiate_format(&device, &name, config)?;
        let fps = set_frame_rate(&device, &name, config.fps);
        set_controls(&device, &name, config)?;
        let stream = MmapStream::with_buffers(&device, Type::VideoCapture, config.buffers)
            .map_err(|e| io_error(&name, "allocating mmap buffers", e))?;
        let description = format!(
            "V4L2 camera {name} ({card}, driver {driver}): {}x{} YUYV at {fps}, {} buffers, flip {}",
            format.width,
            format.height,
            config.buffers,
            flip_name(config.flip)
        );
        info!(device = %name, "{description}");
        Ok(Self {
            device_name: name,
            description,
            stream: ManuallyDrop::new(stream),
            width: format.width,
            height: format.height,
            stride: format.stride as usize,
            rotate_180: config.flip == FlipMode::Software,
            stall_timeout: Duration::from_millis(config.stall_timeout_ms),
            requeue_pending: false,
            streaming: false,
            clock_noted: false,
        })
    }

    /// Maps a failed queue/dequeue. A dequeue that waited in vain (timeout, EAGAIN, a signal)
    /// leaves the buffer handed out last queued, which is noted for the next call.
    fn stream_error(&mut self, error: io::Error) -> CameraError {
        if waited_in_vain(&error) {
            self.requeue_pending = true;
        }
        if error.kind() == io::ErrorKind::TimedOut {
            return CameraError::Stalled {
                device: self.device_name.clone(),
                waited_ms: self.timeout().as_millis() as u64,
            };
        }
        io_error(&self.device_name, "capturing a frame", error)
    }

    /// The longest wait for a frame: the stall timeout, with a grace for the first frame
    /// while the sensor starts up.
    fn timeout(&self) -> Duration {
        match self.streaming {
            true => self.stall_timeout,
            false => self.stall_timeout.max(STARTUP_GRACE),
        }
    }

    /// The next buffer's luma and metadata, or why the driver gave none.
    fn capture(&mut self) -> Result<(Result<GrayImage, String>, Metadata), CameraError> {
        if self.requeue_pending {
            CaptureStream::dequeue(&mut *self.stream).map_err(|e| self.stream_error(e))?;
            self.requeue_pending = false;
        }
        let (bytes, meta) = match CaptureStream::next(&mut *self.stream) {
            Ok((bytes, meta)) => (bytes, *meta),
            Err(error) => return Err(self.stream_error(error)),
        };
        let used = (meta.bytesused as usize).min(bytes.len());
        let luma = match meta.flags.contains(BufferFlags::ERROR) {
            true => Err("the driver marks it corrupted".to_string()),
            false => luma_from_yuyv(
                &bytes[..used],
                self.width,
                self.height,
                self.stride,
                self.rotate_180,
            )
            .map_err(|short| short.to_string()),
        };
        Ok((luma, meta))
    }
}

impl FrameSource for V4l2Source {
    fn describe(&self) -> String {
        self.description.clone()
    }

    /// Skips buffers the driver marks corrupted or short and waits on through signals; no
    /// good frame within the stall timeout is a stall.
    fn next_frame(&mut self) -> Result<Frame, CameraError> {
        let started = Instant::now();
        let timeout = self.timeout();
        self.stream.set_timeout(timeout);
        loop {
            match self.capture() {
                Ok((Ok(luma), meta)) => {
                    self.streaming = true;
                    let timestamp = frame_time(&meta, &self.device_name, &mut self.clock_noted);
                    return Ok(Frame {
                        luma,
                        timestamp,
                        sequence: meta.sequence,
                    });
                }
                Ok((Err(why), meta)) => {
                    debug!(device = %self.device_name, sequence = meta.sequence, "skipping a frame: {why}")
                }
                Err(CameraError::Io { source, .. }) if waited_in_vain(&source) => {
                    debug!(device = %self.device_name, %source, "waiting on for a frame")
                }
                Err(error) => return Err(error),
            }
            if started.elapsed() >= timeout {
                return Err(CameraError::Stalled {
                    device: self.device_name.clone(),
                    waited_ms: started.elapsed().as_millis() as u64,
                });
            }
        }
    }
}

/// A dequeue that found no buffer: EAGAIN or EINTR (the daemon's SIGUSR1) or a timeout.
fn waited_in_vain(error: &io::Error) -> bool {
    error.kind() == io::ErrorKind::TimedOut
        || matches!(error.raw_os_error(), Some(libc::EAGAIN | libc::EINTR))
}

impl Drop for V4l2Source {
    /// The `v4l` stream panics in its own drop when STREAMOFF or the buffer release fail with
    /// anything but ENODEV; a camera that went away must not take the daemon with it.
    fn drop(&mut self) {
        // SAFETY: the stream is taken once, here, and never used again.
        let stream = unsafe { ManuallyDrop::take(&mut self.stream) };
        let released = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| drop(stream)));
        if released.is_err() {
            debug!(device = %self.device_name, "closing the stream failed; the fd is closed anyway");
        }
    }
}

/// Capture time: the buffer timestamp when the driver stamps on CLOCK_MONOTONIC, else now.
fn frame_time(meta: &Metadata, device: &str, noted: &mut bool) -> Duration {
    let monotonic = meta.flags & BufferFlags::TIMESTAMP_MASK == BufferFlags::TIMESTAMP_MONOTONIC;
    if monotonic {
        let seconds = Duration::from_secs(meta.timestamp.sec.max(0) as u64);
        return seconds + Duration::from_micros(meta.timestamp.usec.clamp(0, 999_999) as u64);
    }
    if !*noted {
        info!(
            device,
            "driver does not stamp frames on CLOCK_MONOTONIC; stamping at dequeue"
        );
        *noted = true;
    }
    monotonic_now()
}

fn open_error(device: &str, error: io::Error) -> CameraError {
    let device = device.to_owned();
    match error.raw_os_error() {
        Some(libc::ENOENT) => CameraError::NotFound { device },
        // A node left behind by a device that is gone, or whose driver is not bound.
        Some(libc::ENODEV | libc::ENXIO) => CameraError::NotFound { device },
        Some(libc::EACCES | libc::EPERM) => CameraError::PermissionDenied { device },
        Some(libc::EBUSY) => CameraError::Busy { device },
        Some(libc::EISDIR | libc::ENOTDIR) => CameraError::NotV4l2 { device },
        _ => CameraError::Io {
            device,
            action: "opening the device",
            source: error,
        },
    }
}

fn io_error(device: &str, action: &'static str, error: io::Error) -> CameraError {
    let device = device.to_owned();
    match error.raw_os_error() {
        Some(libc::EBUSY) => CameraError::Busy { device },
        _ if is_gone(&error) => CameraError::Disconnected {
            device,
            source: error,
        },
        _ => CameraError::Io {
            device,
            action,
            source: error,
        },
    }
}

/// Video capture by streaming I/O; returns the card and driver names.
fn check_capabilities(device: &Device, name: &str) -> Result<(String, String), CameraError> {
    let caps = device.query_caps().map_err(|e| match e.raw_os_error() {
        Some(libc::ENOTTY | libc::EINVAL) => CameraError::NotV4l2 {
            device: name.to_owned(),
        },
        _ => io_error(name, "querying capabilities", e),
    })?;
    let needed = CapabilityFlags::VIDEO_CAPTURE | CapabilityFlags::STREAMING;
    if !caps.capabilities.contains(needed) {
        return Err(CameraError::NotCapture {
            device: name.to_owned(),
            card: caps.card,
            driver: caps.driver,
        });
    }
    Ok((caps.card, caps.driver))
}

/// YUYV at exactly the configured size, or an error naming what the driver offers.
fn negotiate_format(
    device: &Device,
    name: &str,
    config: &CameraConfig,
) -> Result<Format, CameraError> {
    let formats = device
        .enum_formats()
        .map_err(|e| io_error(name, "listing formats", e))?;
    let no_yuyv = || CameraError::NoYuyv {
        device: name.to_owned(),
        offered: match formats.is_empty() {
            true => "none".into(),
            false => formats
                .iter()
                .map(|f| f.fourcc.to_string())
                .collect::<Vec<_>>()
                .join(", "),
        },
    };
    if !formats.iter().any(|f| f.fourcc == YUYV) {
        return Err(no_yuyv());
    }
    let asked = Format::new(config.width, config.height, YUYV);
    let given = device
        .set_format(&asked)
        .map_err(|e| io_error(name, "setting the YUYV format", e))?;
    if given.fourcc != YUYV {
        return Err(no_yuyv());
    }
    if (given.width, given.height) != (config.width, config.height) {
        return Err(CameraError::SizeNotOffered {
            device: name.to_owned(),
            width: config.width,
            height: config.height,
            given_width: given.width,
            given_height: given.height,
            offered: offered_sizes(device),
        });
    }
    debug!(
        device = name,
        stride = given.stride,
        size = given.size,
        "YUYV format set"
    );
    Ok(given)
}

/// `"; it offers 640x480, 1280x960"` for drivers that list discrete YUYV sizes.
fn offered_sizes(device: &Device) -> String {
    let Ok(sizes) = device.enum_framesizes(YUYV) else {
        return String::new();
    };
    let discrete: Vec<String> = sizes
        .iter()
        .filter_map(|s| match &s.size {
            FrameSizeEnum::Discrete(d) => Some(format!("{}x{}", d.width, d.height)),
            FrameSizeEnum::Stepwise(_) => None,
        })
        .collect();
    match discrete.is_empty() {
        true => String::new(),
        false => format!("; it offers {}", discrete.join(", ")),
    }
}

/// Asks for `fps`; a driver without frame-rate control keeps its own (said in the log).
fn set_frame_rate(device: &Device, name: &str, fps: u32) -> String {
    match device.set_params(&Parameters::with_fps(fps)) {
        Ok(params) => {
            let interval = params.interval;
            if (interval.numerator, interval.denominator) != (1, fps) {
                info!(device = name, asked = fps, given = %interval, "driver chose another frame interval");
            }
            match interval.numerator {
                0 => "the driver's frame rate".into(),
                n => format!("{:.1} fps", interval.denominator as f64 / n as f64),
            }
        }
        Err(error) => {
            info!(device = name, %error, "driver does not take a frame rate");
            "the driver's frame rate".into()
        }
    }
}

/// Driver flip (on for `"driver"`, off for `"software"` so the two never add up), then
/// `[camera.controls]`.
fn set_controls(device: &Device, name: &str, config: &CameraConfig) -> Result<(), CameraError> {
    if config.flip == FlipMode::None && config.controls.is_empty() {
        return Ok(());
    }
    let available = controls::query(device).map_err(|e| io_error(name, "listing controls", e))?;
    match config.flip {
        FlipMode::Driver => controls::set_flip(device, name, &available, true, true)?,
        FlipMode::Software => controls::set_flip(device, name, &available, false, false)?,
        FlipMode::None => {}
    }
    controls::apply(device, name, &available, &config.controls)
}

fn flip_name(flip: FlipMode) -> &'static str {
    match flip {
        FlipMode::Software => "in software",
        FlipMode::Driver => "by the driver",
        FlipMode::None => "none",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use v4l::Timestamp;

    fn os(code: i32) -> io::Error {
        io::Error::from_raw_os_error(code)
    }

    #[test]
    fn open_failures_map_to_their_causes() {
        let cause = |code| open_error("/dev/video-top", os(code));
        assert!(matches!(cause(libc::ENOENT), CameraError::NotFound { .. }));
        assert!(matches!(cause(libc::ENODEV), CameraError::NotFound { .. }));
        assert!(matches!(
            cause(libc::EACCES),
            CameraError::PermissionDenied { .. }
        ));
        assert!(matches!(cause(libc::EBUSY), CameraError::Busy { .. }));
        assert!(matches!(cause(libc::EISDIR), CameraError::NotV4l2 { .. }));
        assert!(matches!(cause(libc::EMFILE), CameraError::Io { .. }));
        assert!(cause(libc::EACCES).to_string().contains("video group"));
    }

    #[test]
    fn streaming_failures_tell_gone_from_busy_from_other() {
        let cause = |code| io_error("/dev/video-top", "capturing a frame", os(code));
        assert!(matches!(
            cause(libc::ENODEV),
            CameraError::Disconnected { .. }
        ));
        assert!(matches!(cause(libc::EIO), CameraError::Disconnected { .. }));
        assert!(matches!(cause(libc::EBUSY), CameraError::Busy { .. }));
        assert!(matches!(cause(libc::EINVAL), CameraError::Io { .. }));
        assert!(waited_in_vain(&os(libc::EINTR)) && waited_in_vain(&os(libc::EAGAIN)));
        assert!(!waited_in_vain(&os(libc::ENODEV)));
    }

    #[test]
    fn monotonic_buffer_timestamps_are_kept() {
        let meta = Metadata {
            flags: BufferFlags::TIMESTAMP_MONOTONIC | BufferFlags::TSTAMP_SRC_SOE,
            timestamp: Timestamp::new(5, 250_000),
            ..Metadata::default()
        };
        let mut noted = false;
        assert_eq!(
            frame_time(&meta, "test", &mut noted),
            Duration::from_millis(5250)
        );
        assert!(!noted);
    }

    #[test]
    fn other_clocks_are_replaced_by_the_dequeue_time() {
        let meta = Metadata {
            flags: BufferFlags::TIMESTAMP_COPY,
            timestamp: Timestamp::new(5, 250_000),
            ..Metadata::default()
        };
        let before = monotonic_now();
        let mut noted = false;
        let stamped = frame_time(&meta, "test", &mut noted);
        assert!(stamped >= before && stamped <= monotonic_now());
        assert!(noted);
    }
}
