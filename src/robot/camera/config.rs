//! The camera's settings: the `[camera]` table of the daemon's config file
//! (`config/nao-camcal.toml`), every key with a default. The daemon's config holds one and
//! checks its values (`daemon/config/validate.rs`); [`super::open`] takes it.

use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Which frame source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum FrameSourceKind {
    /// A V4L2 capture device (the robot's camera, or vivid in tests).
    #[default]
    V4l2,
    /// The simulated robot's frame socket (`nao-camcal sim`).
    Sim,
}

/// How the upside-down upper-camera image is turned upright.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum FlipMode {
    /// Rotate the luma by 180° in software (works on every driver).
    #[default]
    Software,
    /// Ask the driver (V4L2 horizontal and vertical flip controls).
    Driver,
    /// The image is already upright.
    None,
}

/// `[camera]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// `"v4l2"` or `"sim"`.
    pub source: FrameSourceKind,
    /// V4L2 device node.
    pub device: PathBuf,
    /// Frame width (px): 640 or 1280 on the NAO V6.
    pub width: u32,
    /// Frame height (px): 480 or 960.
    pub height: u32,
    /// Frames per second asked of the driver.
    pub fps: u32,
    /// How the image is turned upright.
    pub flip: FlipMode,
    /// mmap buffers.
    pub buffers: u32,
    /// Frames further apart than this mean a stalled camera, which is reopened (ms).
    pub stall_timeout_ms: u64,
    /// Socket of the simulated robot's frames (`source = "sim"`).
    pub sim_socket: PathBuf,
    /// V4L2 controls set at open, by the driver's control name in lower case with
    /// underscores (e.g. `auto_exposure`, `gain`, `white_balance_automatic`).
    pub controls: BTreeMap<String, i64>,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            source: FrameSourceKind::V4l2,
            device: PathBuf::from("/dev/video-top"),
            width: 640,
            height: 480,
            fps: 30,
            flip: FlipMode::Software,
            buffers: 4,
            stall_timeout_ms: 1000,
            sim_socket: PathBuf::from("/tmp/nao-camcal-sim/frames.sock"),
            controls: BTreeMap::new(),
        }
    }
}
