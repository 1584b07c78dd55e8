//! The daemon's subcommands' arguments: `run`, `trigger`, `joints`, `doctor`, `sim` and
//! `demo`, turned into the options of `nao_camcal::daemon::cli`.

use clap::Args;
use nao_camcal::daemon::cli::{DemoOptions, JointsOptions, SimOptions};
use nao_camcal::sim::Posture;
use std::path::PathBuf;

/// `nao-camcal run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Configuration file (default: ~/.config/nao-camcal/nao-camcal.toml, then
    /// /etc/nao-camcal/nao-camcal.toml, then built-in defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Standalone: be LoLA's client and move the head through the poses itself (as
    /// `[joints] source = "lola"`). Stop the team framework first; the robot must sit.
    #[arg(long)]
    pub standalone: bool,
}

/// `nao-camcal trigger`.
#[derive(Debug, Args)]
pub struct TriggerArgs {
    /// Configuration file (for the trigger socket's path).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// `nao-camcal joints`.
#[derive(Debug, Args)]
pub struct JointsArgs {
    /// Configuration file (for the joint backend).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Backend to read instead of the configured one: nao-camcal, bhuman-lbh, naodevils or lola.
    #[arg(long)]
    pub source: Option<String>,
    /// Print JSON instead of a line for a person.
    #[arg(long)]
    pub json: bool,
}

impl JointsArgs {
    /// The options these arguments ask for.
    pub fn options(self) -> JointsOptions {
        JointsOptions {
            config: self.config,
            source: self.source,
            json: self.json,
        }
    }
}

/// `nao-camcal doctor`.
#[derive(Debug, Args)]
pub struct DoctorArgs {
    /// Configuration file to check.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// `nao-camcal sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// Daemon configuration the simulated robot serves (joint memory name, frame socket,
    /// camera size, field, placement).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Seed of the hidden truth and of the rendering.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the hidden truth here (TOML) for comparison.
    #[arg(long)]
    pub truth_out: Option<PathBuf>,
    /// Play the gesture and head motion again every this many seconds.
    #[arg(long, allow_negative_numbers = true)]
    pub repeat_s: Option<f64>,
    /// Do not play the gesture (trigger with `nao-camcal trigger` instead).
    #[arg(long)]
    pub no_gesture: bool,
    /// Stop after this many seconds (default: run until Ctrl-C).
    #[arg(long, allow_negative_numbers = true)]
    pub duration_s: Option<f64>,
    /// Write the frames to this V4L2 video output node (YUYV at the config's camera size,
    /// upside down unless `[camera] flip = "none"`) instead of serving them on the frame
    /// socket: vivid's output node, looped to the capture node the daemon reads.
    #[arg(long, value_name = "DEVICE")]
    pub frames_to: Option<PathBuf>,
    /// How long the head holds each pose (s).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub hold_s: f64,
    /// A head pose as `YAW,PITCH` in degrees; repeat for several (default: five yaws over
    /// ±40° at pitch 18°).
    #[arg(long = "pose", value_name = "YAW,PITCH", allow_hyphen_values = true)]
    pub poses: Vec<String>,
    /// No hidden torso tilt (the IMU reads true): one head pose cannot tell torso tilt from
    /// camera pitch, so a single-pose calibration needs a level torso.
    #[arg(long)]
    pub level_torso: bool,
    /// Serve LoLA on `[joints] lola_socket` instead of publishing joints into the shared
    /// memory: the head goes where LoLA's client commands, no script, no gesture.
    #[arg(long, conflicts_with_all = ["repeat_s", "no_gesture", "poses", "hold_s"])]
    pub lola: bool,
    /// With --lola: the robot sitting or standing.
    #[arg(long, requires = "lola", default_value = "sitting", value_parser = parse_posture)]
    pub posture: Posture,
    /// With --lola: press the chest button this many seconds after the start, for 1.3 s.
    #[arg(
        long,
        requires = "lola",
        value_name = "S",
        allow_negative_numbers = true
    )]
    pub chest_press_at_s: Option<f64>,
}

fn parse_posture(text: &str) -> Result<Posture, String> {
    text.parse()
}

impl SimArgs {
    /// The options these arguments ask for.
    pub fn options(self) -> SimOptions {
        SimOptions {
            config: self.config,
            seed: self.seed,
            truth_out: self.truth_out,
            repeat_s: self.repeat_s,
            no_gesture: self.no_gesture,
            duration_s: self.duration_s,
            frames_to: self.frames_to,
            hold_s: self.hold_s,
            poses: self.poses,
            level_torso: self.level_torso,
            lola: self.lola,
            posture: self.posture,
            chest_press_at_s: self.chest_press_at_s,
        }
    }
}

/// `nao-camcal demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Seed of the simulated robot's hidden truth.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Keep the offsets, backup, history (and debug pictures) in this directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Standalone: a sitting robot served over LoLA; the daemon moves its head itself.
    #[arg(long)]
    pub lola: bool,
}

impl DemoArgs {
    /// The options these arguments ask for.
    pub fn options(self) -> DemoOptions {
        DemoOptions {
            seed: self.seed,
            out: self.out,
            lola: self.lola,
        }
    }
}
