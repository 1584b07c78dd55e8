//! The daemon's configuration (`config/nao-camcal.toml`): one struct per table, every key
//! with a default so that an empty file is a working NAO V6 configuration. Unknown keys are
//! errors: a typo must stop the start, not be ignored. The tables of the parts below the
//! daemon are their own: `[camera]` is `robot::camera::CameraConfig`, `[joints]`
//! `robot::joints::JointsConfig`, `[output]` `store::OutputConfig`; this file assembles them.
//!
//! [`load`] reads and [`parse`] checks a file in two passes: serde for the shape (unknown keys,
//! types), then `config/validate.rs` for the values (ranges, pairs of keys, names that must
//! exist). Either pass reports the first problem as one line with the file, the line and the
//! key, because that line is all a person sees when the service refuses to start.

mod locate;
pub(crate) mod validate;

use crate::calibration::Freedom;
use crate::robot::camera::CameraConfig;
use crate::robot::joints::JointsConfig;
use crate::store::OutputConfig;
use locate::Document;
use serde::Deserialize;
use std::path::{Path, PathBuf};
pub use validate::FRAME_SIZES;

/// Why a configuration was refused. Its message is one line naming the file, the line, the
/// key and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error(
        "cannot read config {}: {reason} (give --config PATH or create it from config/nao-camcal.toml)",
        crate::files::echo_path(path)
    )]
    Read {
        /// The config file.
        path: PathBuf,
        /// The operating system's reason, like "No such file or directory".
        reason: String,
    },
    /// The file is not TOML, has an unknown key, a value of the wrong type or out of range.
    #[error("{}", describe(path, *line, key, problem))]
    Invalid {
        /// The config file.
        path: PathBuf,
        /// 1-based line of the offending key, when the file has it.
        line: Option<usize>,
        /// The key as `[table] key` (`key` at the top level); empty for a TOML syntax error.
        key: String,
        /// What was expected and what was found.
        problem: String,
    },
}

fn describe(path: &Path, line: Option<usize>, key: &str, problem: &str) -> String {
    use crate::files::{echo, echo_path, echo_words};
    let at = match line {
        Some(line) => format!("{}:{line}", echo_path(path)),
        None => echo_path(path),
    };
    let (key, problem) = (echo(key), echo_words(problem));
    if key.is_empty() {
        format!("{at}: {problem}")
    } else {
        format!("{at}: {key}: {problem}")
    }
}

/// Largest config file read (bytes): the commented reference config is 9 KB.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// Reads and checks the configuration at `path`.
pub fn load(path: &Path) -> Result<DaemonConfig, ConfigError> {
    let text = crate::files::read_text(path, MAX_CONFIG_BYTES).map_err(|problem| {
        let reason = match problem {
            crate::files::ReadProblem::Io(e) => io_reason(&e),
            crate::files::ReadProblem::NotFound { .. } => "No such file or directory".into(),
            other => other.to_string(),
        };
        ConfigError::Read {
            path: path.to_path_buf(),
            reason,
        }
    })?;
    parse(&text, path)
}

/// Checks the configuration `text`; `path` only names the file in errors.
pub fn parse(text: &str, path: &Path) -> Result<DaemonConfig, ConfigError> {
    let invalid = |line, key, problem| ConfigError::Invalid {
        path: path.to_path_buf(),
        line,
        key,
        problem,
    };
    let document = Document::parse(text).map_err(|e| {
        let line = e.span().map(|s| locate::line_of(text, s.start));
        invalid(line, String::new(), locate::one_line(e.message()))
    })?;
    let config: DaemonConfig = toml::from_str(text).map_err(|e| {
        let at = e.span().map(|s| s.start);
        let (line, key) = match at {
            Some(at) => (Some(locate::line_of(text, at)), document.key_at(at)),
            None => (None, String::new()),
        };
        invalid(line, key, locate::plain_serde_message(e.message()))
    })?;
    validate::check(&config).map_err(|p| {
        let line = document.line_of_key(p.table, &p.key);
        invalid(line, locate::key_name(p.table, &p.key), p.problem)
    })?;
    Ok(config)
}

/// An I/O error's reason without Rust's "(os error N)" suffix.
fn io_reason(e: &std::io::Error) -> String {
    let text = e.to_string();
    match text.find(" (os error") {
        Some(i) => text[..i].to_string(),
        None => text,
    }
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct DaemonConfig {
    /// `[camera]`: where frames come from.
    pub camera: CameraConfig,
    /// `[intrinsics]`: pinhole model of the frames; default the NAO V6 upper camera.
    pub intrinsics: Option<IntrinsicsConfig>,
    /// `[field]`: the field the robot stands on.
    pub field: FieldConfig,
    /// `[placement]`: where the robot stands while it calibrates.
    pub placement: PlacementConfig,
    /// `[joints]`: where head joints, IMU angles and touch sensors come from.
    pub joints: JointsConfig,
    /// `[trigger]`: what starts a calibration.
    pub trigger: TriggerConfig,
    /// `[calibration]`: how views are collected and what is fitted.
    pub calibration: CalibrationConfig,
    /// `[gate]`: bounds a result must meet to be written.
    pub gate: crate::calibration::GateOptions,
    /// `[output]`: where and how offsets are written.
    pub output: OutputConfig,
    /// `[debug]`: overlay pictures for review.
    pub debug: DebugConfig,
    /// `[standalone]`: how the head is moved with `[joints] source = "lola"`.
    pub standalone: StandaloneConfig,
}

impl DaemonConfig {
    /// Intrinsics of the configured frames: `[intrinsics]`, else the NAO V6 upper camera.
    pub fn intrinsics(&self) -> crate::geometry::Intrinsics {
        let (width, height) = (self.camera.width, self.camera.height);
        match &self.intrinsics {
            Some(k) => crate::geometry::Intrinsics {
                width,
                height,
                fx: k.fx,
                fy: k.fy,
                cx: k.cx,
                cy: k.cy,
                distortion: k.distortion,
            },
            None => crate::geometry::Intrinsics::nao_v6_upper(width, height),
        }
    }
}

/// The simulated robot of this configuration serves the daemon it configures.
impl From<&DaemonConfig> for crate::sim::robot::SimSettings {
    fn from(config: &DaemonConfig) -> Self {
        Self {
            field_preset: config.field.preset.clone(),
            intrinsics: config.intrinsics(),
            placement: config.placement.placement(),
            camera: config.camera.clone(),
            joints: config.joints.clone(),
        }
    }
}

/// `[intrinsics]`, at the configured frame size.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntrinsicsConfig {
    /// Focal length along x (px).
    pub fx: f64,
    /// Focal length along y (px).
    pub fy: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
    /// OpenCV k1, k2, p1, p2, k3.
    #[serde(default)]
    pub distortion: [f64; 5],
}

/// `[field]`.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FieldConfig {
    /// `"spl2020"` or `"spl2019"`.
    pub preset: String,
}

impl Default for FieldConfig {
    fn default() -> Self {
        Self {
            preset: "spl2020".into(),
        }
    }
}

/// `[placement]`: the placement plate the robot stands on (world frame,
/// docs/conventions.md#frames).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlacementConfig {
    /// x of the ground point between the feet (mm).
    pub x_mm: f64,
    /// y of that point (mm).
    pub y_mm: f64,
    /// Heading of the robot (deg).
    pub theta_deg: f64,
    /// How well the position is known (1σ of x and y, mm): with `placement = "free"` the
    /// fitted shift gets this prior, and its uncertainty enters the offset's σ. None: the
    /// shift is the frames' alone to find.
    pub sigma_mm: Option<f64>,
    /// How well the heading is known (1σ, deg): the heading is then fitted with this prior
    /// at every head pose (at one head pitch the yaw offset's σ then holds it). None: the
    /// heading follows `[calibration] heading`.
    pub sigma_heading_deg: Option<f64>,
}

impl PlacementConfig {
    /// The placement in the kinematics' terms.
    pub fn placement(&self) -> crate::kinematics::Placement {
        crate::kinematics::Placement {
            x_mm: self.x_mm,
            y_mm: self.y_mm,
            theta_deg: self.theta_deg,
        }
    }
}

impl Default for PlacementConfig {
    /// On the own penalty mark's line, facing the own goal: the penalty area in view.
    fn default() -> Self {
        Self {
            x_mm: -2000.0,
            y_mm: 0.0,
            theta_deg: 180.0,
            sigma_mm: None,
            sigma_heading_deg: None,
        }
    }
}

/// `[trigger]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TriggerConfig {
    /// The SPL calibration gesture: front head button, then the chest button held.
    pub gesture: bool,
    /// SIGUSR1 (`systemctl kill -s USR1 nao-camcal`).
    pub signal: bool,
    /// The Unix socket of `nao-camcal trigger` (mode 0600).
    pub socket: bool,
    /// Socket path; default `$RUNTIME_DIRECTORY/trigger.sock`, else
    /// `$XDG_RUNTIME_DIR/nao-camcal/trigger.sock`, else `/tmp/nao-camcal-<uid>/trigger.sock`.
    pub socket_path: Option<PathBuf>,
    /// How long the chest button must be held (ms).
    pub chest_hold_ms: u64,
    /// Longest time from the front head button's release to the chest press (ms).
    pub head_to_chest_ms: u64,
}

impl Default for TriggerConfig {
    fn default() -> Self {
        Self {
            gesture: true,
            signal: true,
            socket: true,
            socket_path: None,
            chest_hold_ms: 1000,
            head_to_chest_ms: 3000,
        }
    }
}

/// Whether a correction that only head motion reveals is fitted: the body (torso) roll and
/// pitch (revealed by head yaw), the robot's heading (revealed by head pitch).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum BodyFit {
    /// Fitted when the views span enough head motion (`body_min_yaw_span_deg` of head yaw,
    /// `heading_min_pitch_span_deg` of head pitch).
    #[default]
    Auto,
    /// Never fitted.
    Fixed,
    /// Always fitted (the calibration fails at a single head pose).
    Free,
}

/// `[calibration]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CalibrationConfig {
    /// Most views taken (one per still head pose).
    pub max_views: usize,
    /// Fewest views needed.
    pub min_views: usize,
    /// Longest time spent collecting views (s).
    pub collect_s: f64,
    /// The head is still when both head joints move slower than this (deg/s).
    pub still_speed_deg_s: f64,
    /// ... for at least this long (ms).
    pub still_for_ms: u64,
    /// Two views are distinct head poses when they differ by at least this (deg).
    pub min_pose_change_deg: f64,
    /// Camera translation: `"fixed"` (a rotation offset) or `"free"` (6-DoF).
    pub translation: Freedom,
    /// Ground-plane correction of the placement: `"free"` by default (a plate is off by a
    /// centimetre or two).
    pub placement: Freedom,
    /// Body roll and pitch correction: `"auto"`, `"fixed"` or `"free"`.
    pub body: BodyFit,
    /// Head-yaw span from which `body = "auto"` fits the body correction (deg).
    pub body_min_yaw_span_deg: f64,
    /// The robot's heading, with placement free: `"auto"`, `"fixed"` or `"free"`. A robot
    /// set down by eye faces a few degrees off; at one head pitch that looks exactly like a
    /// camera yaw, so it is fitted only from views at different head pitches.
    pub heading: BodyFit,
    /// Head-pitch span from which `heading = "auto"` fits the heading (deg).
    pub heading_min_pitch_span_deg: f64,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        Self {
            max_views: 10,
            min_views: 1,
            collect_s: 20.0,
            still_speed_deg_s: 3.0,
            still_for_ms: 300,
            min_pose_change_deg: 5.0,
            translation: Freedom::Fixed,
            placement: Freedom::Free,
            body: BodyFit::Auto,
            body_min_yaw_span_deg: 40.0,
            heading: BodyFit::Auto,
            heading_min_pitch_span_deg: 8.0,
        }
    }
}

/// `[standalone]`: with `[joints] source = "lola"` nao-camcal is LoLA's client and moves the
/// head itself through every yaw at every pitch, holding it still at each for a view.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StandaloneConfig {
    /// Head yaws visited (deg, positive looks left).
    pub yaws_deg: Vec<f64>,
    /// Head pitches, each visited at every yaw (deg, positive looks down).
    pub pitches_deg: Vec<f64>,
    /// Head stiffness while it is moved and held (0 to 1): low, so a hand can overrule it.
    pub head_stiffness: f32,
    /// Time to ramp the stiffness from 0 to `head_stiffness`, and back (ms).
    pub ramp_ms: u64,
    /// Top head speed (deg/s).
    pub head_speed_deg_s: f64,
    /// Longest time for the head to reach a pose before the calibration fails (ms).
    pub reach_ms: u64,
    /// Longest time the head is held at a pose waiting for a view before it moves on (ms).
    pub hold_ms: u64,
    /// A head goal not renewed for this long is dropped and the head let go (ms).
    pub watchdog_ms: u64,
}

impl StandaloneConfig {
    /// The poses in the order visited: the yaws left to right at the first pitch, back
    /// right to left at the next, so the head never sweeps across twice.
    pub fn poses(&self) -> Vec<[f64; 2]> {
        let mut poses = Vec::new();
        for (k, &pitch) in self.pitches_deg.iter().enumerate() {
            let mut yaws = self.yaws_deg.clone();
            if k % 2 == 1 {
                yaws.reverse();
            }
            poses.extend(yaws.into_iter().map(|yaw| [yaw, pitch]));
        }
        poses
    }
}

impl Default for StandaloneConfig {
    fn default() -> Self {
        Self {
            yaws_deg: vec![-40.0, -20.0, 0.0, 20.0, 40.0],
            pitches_deg: vec![5.0, 20.0],
            head_stiffness: 0.3,
            ramp_ms: 400,
            head_speed_deg_s: 60.0,
            reach_ms: 4000,
            hold_ms: 3000,
            watchdog_ms: 1000,
        }
    }
}

/// `[debug]`.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct DebugConfig {
    /// Where each calibration keeps overlay PNGs (one folder per calibration); none by default.
    pub dir: Option<PathBuf>,
}
