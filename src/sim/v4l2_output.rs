//! The simulated robot's frames into a V4L2 *output* node (vivid's video output in the
//! loopback test): YUYV through mmap buffers, so that the daemon reads them back from the
//! paired capture node with its real V4L2 code.
//!
//! A driver that loops output to capture shows the output buffer at the head of its queue;
//! an empty queue shows the driver's own test pattern instead. Rendering is far slower than
//! the output's frame rate under emulation, so [`V4l2Output::show`] is meant to be called in
//! a loop of its own that keeps every buffer queued with the newest frame, while frames are
//! rendered elsewhere.

use image::GrayImage;
use std::collections::HashMap;
use std::io;
use std::mem::ManuallyDrop;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;
use tracing::{debug, info};
use v4l::buffer::Type;
use v4l::capability::Flags as CapabilityFlags;
use v4l::io::mmap::Stream as MmapStream;
use v4l::io::traits::{OutputStream, Stream as _};
use v4l::video::Output;
use v4l::{Device, Format, FourCC};

const YUYV: FourCC = FourCC { repr: *b"YUYV" };
/// `V4L2_FIELD_NONE`: progressive frames.
const FIELD_NONE: u32 = 1;

/// One frame as the output node takes it: packed YUYV rows, numbered so that a buffer that
/// already holds it is not copied again.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct YuyvFrame {
    /// Which frame this is; a new frame gets a new number.
    pub number: u64,
    /// `2 * width * height` bytes, rows top first.
    pub bytes: Arc<Vec<u8>>,
}

/// Packed YUYV of a grey image (chroma 128, i.e. grey), turned by 180° when `rotate_180`:
/// the NAO's upper camera is mounted upside down and delivers its image so.
pub fn yuyv_from_luma(luma: &GrayImage, rotate_180: bool) -> Vec<u8> {
    let (w, h) = (luma.width() as usize, luma.height() as usize);
    let mut out = vec![128u8; 2 * w * h];
    let raw = luma.as_raw();
    for (r, row) in out.chunks_exact_mut(2 * w).enumerate() {
        let ys: Box<dyn Iterator<Item = &u8>> = match rotate_180 {
            true => Box::new(raw[(h - 1 - r) * w..(h - r) * w].iter().rev()),
            false => Box::new(raw[r * w..(r + 1) * w].iter()),
        };
        for (pair, y) in row.chunks_exact_mut(2).zip(ys) {
            pair[0] = *y;
        }
    }
    out
}

/// A V4L2 video output node streaming YUYV frames from mmap buffers.
pub struct V4l2Output {
    name: String,
    description: String,
    stream: ManuallyDrop<MmapStream<'static>>,
    frame_bytes: usize,
    stride: usize,
    width: usize,
    buffers: u32,
    /// Which frame each buffer holds, by the buffer's address (the stream hands out slices,
    /// not indices).
    holds: HashMap<usize, u64>,
    started: bool,
}

impl V4l2Output {
    /// Opens `device`, sets YUYV at `width`×`height` and allocates `buffers` mmap buffers.
    /// Errors are one line naming the device and the fix.
    pub fn open(device: &Path, width: u32, height: u32, buffers: u32) -> Result<Self, String> {
        let name = device.display().to_string();
        let dev = Device::with_path(device).map_err(|e| match e.raw_os_error() {
            Some(libc::ENOENT) => format!(
                "video output {name} not found: load a driver with an output node (modprobe vivid) or fix --frames-to"
            ),
            _ => format!("cannot open video output {name}: {e}"),
        })?;
        let caps = dev
            .query_caps()
            .map_err(|e| format!("{name} is not a V4L2 device ({e}): give a video output node"))?;
        if !caps
            .capabilities
            .contains(CapabilityFlags::VIDEO_OUTPUT | CapabilityFlags::STREAMING)
        {
            return Err(format!(
                "{name} ({}, driver {}) is not a streaming video output node: give the output node (vivid's vid-out)",
                caps.card, caps.driver
            ));
        }
        let given = Output::set_format(&dev, &Format::new(width, height, YUYV))
            .map_err(|e| format!("{name}: setting YUYV {width}x{height} failed: {e}"))?;
        if given.fourcc != YUYV || (given.width, given.height) != (width, height) {
            return Err(format!(
                "{name} takes {} {}x{}, not YUYV {width}x{height}: set its DV timings to {width}x{height} first (v4l2-ctl --set-dv-bt-timings)",
                given.fourcc, given.width, given.height
            ));
        }
        let stride = (given.stride as usize).max(2 * width as usize);
        let frame_bytes = stride * height as usize;
        let mut stream = MmapStream::with_buffers(&dev, Type::VideoOutput, buffers)
            .map_err(|e| format!("{name}: allocating {buffers} output buffers failed: {e}"))?;
        stream.set_timeout(Duration::from_secs(2));
        let description = format!(
            "V4L2 output {name} ({}, driver {}): {}x{} YUYV, {buffers} buffers",
            caps.card, caps.driver, given.width, given.height
        );
        info!(device = %name, "{description}");
        Ok(Self {
            name,
            description,
            stream: ManuallyDrop::new(stream),
            frame_bytes,
            stride,
            width: width as usize,
            buffers,
            holds: HashMap::new(),
            started: false,
        })
    }

    /// One line naming the node and its mode.
    pub fn describe(&self) -> String {
        self.description.clone()
    }

    /// Queues the buffer filled last, waits (at most 2 s) for the driver to give one back and
    /// fills that with `frame` unless it holds it already. Called in a loop, it keeps the
    /// driver's queue full at the output's own frame rate.
    pub fn show(&mut self, frame: &YuyvFrame) -> io::Result<()> {
        if !self.started {
            self.start()?;
        }
        let (bytes, meta) = OutputStream::next(&mut *self.stream)?;
        let key = bytes.as_ptr() as usize;
        if self.holds.get(&key) != Some(&frame.number) {
            let row = 2 * self.width;
            for (dst, src) in bytes
                .chunks_mut(self.stride)
                .zip(frame.bytes.chunks_exact(row))
            {
                dst[..row].copy_from_slice(src);
            }
            self.holds.insert(key, frame.number);
        }
        meta.bytesused = self.frame_bytes as u32;
        meta.field = FIELD_NONE;
        Ok(())
    }

    /// Queues all buffers but the first (the stream's next one to fill) with a black frame,
    /// then starts streaming: a driver starts only with buffers queued.
    fn start(&mut self) -> io::Result<()> {
        for index in 1..self.buffers as usize {
            OutputStream::queue(&mut *self.stream, index)?;
        }
        self.stream.start()?;
        self.started = true;
        debug!(device = %self.name, buffers = self.buffers, "output streaming");
        Ok(())
    }
}

impl Drop for V4l2Output {
    /// The `v4l` stream panics in its drop when STREAMOFF fails with anything but ENODEV (a
    /// driver unloaded under it); the simulator must not.
    fn drop(&mut self) {
        // SAFETY: the stream is taken once, here, and never used again.
        let stream = unsafe { ManuallyDrop::take(&mut self.stream) };
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| drop(stream)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yuyv_carries_the_luma_with_grey_chroma() {
        let luma = GrayImage::from_raw(2, 2, vec![1, 2, 3, 4]).unwrap();
        assert_eq!(
            yuyv_from_luma(&luma, false),
            [1, 128, 2, 128, 3, 128, 4, 128]
        );
        assert_eq!(
            yuyv_from_luma(&luma, true),
            [4, 128, 3, 128, 2, 128, 1, 128]
        );
    }

    #[test]
    fn upside_down_frames_come_back_upright_through_the_capture_flip() {
        let luma = GrayImage::from_fn(6, 4, |x, y| image::Luma([(10 * y + x) as u8]));
        let written = yuyv_from_luma(&luma, true);
        let read = crate::robot::camera::luma_from_yuyv(&written, 6, 4, 12, true).unwrap();
        assert_eq!(read, luma);
    }

    #[test]
    fn a_missing_output_node_names_the_fix() {
        let error = V4l2Output::open(Path::new("/dev/nonexistent-video"), 640, 480, 4)
            .err()
            .unwrap();
        assert!(
            error.contains("not found") && error.contains("--frames-to"),
            "{error}"
        );
    }
}
