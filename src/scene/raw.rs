//! The scene file as written: serde structs that mirror docs/conventions.md#scene-file, with
//! the spans of the values so that validation can name the line. Nothing here is checked yet.

use crate::calibration::Freedom;
use crate::kinematics::CameraName;
use serde::Deserialize;
use std::collections::BTreeMap;
use toml::Spanned;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawScene {
    pub camera: RawCamera,
    pub field: BTreeMap<String, Spanned<toml::Value>>,
    pub fit: Option<RawFit>,
    pub placement: Option<RawPlacement>,
    pub gate: Option<RawGate>,
    #[serde(default)]
    pub view: Vec<RawView>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCamera {
    pub width: Spanned<i64>,
    pub height: Spanned<i64>,
    pub fx: Spanned<f64>,
    pub fy: Spanned<f64>,
    pub cx: Spanned<f64>,
    pub cy: Spanned<f64>,
    pub distortion: Option<Spanned<Vec<Spanned<f64>>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFit {
    pub translation: Option<Freedom>,
    pub placement: Option<Freedom>,
    pub heading: Option<Freedom>,
    pub body: Option<Freedom>,
}

/// How well the robot's placement is known (1σ), `[placement]` of docs/conventions.md#scene-file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPlacement {
    pub sigma_mm: Option<Spanned<f64>>,
    pub sigma_heading_deg: Option<Spanned<f64>>,
    pub sigma_height_mm: Option<Spanned<f64>>,
    pub sigma_tilt_deg: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawGate {
    pub max_rms_px: Option<Spanned<f64>>,
    pub max_rotation_deg: Option<Spanned<f64>>,
    pub max_translation_mm: Option<Spanned<f64>>,
    pub max_sigma_rotation_deg: Option<Spanned<f64>>,
    pub max_sigma_translation_mm: Option<Spanned<f64>>,
    pub min_points_per_direction: Option<Spanned<i64>>,
    pub min_model_support: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawView {
    pub image: Spanned<String>,
    pub pose: Option<RawPose>,
    pub robot: Option<RawRobot>,
    pub joints: Option<RawJoints>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPose {
    pub x_mm: Spanned<f64>,
    pub y_mm: Spanned<f64>,
    pub z_mm: Spanned<f64>,
    pub yaw_deg: Spanned<f64>,
    pub pitch_deg: Spanned<f64>,
    pub roll_deg: Spanned<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRobot {
    pub x_mm: Spanned<f64>,
    pub y_mm: Spanned<f64>,
    pub theta_deg: Spanned<f64>,
    pub torso_roll_deg: Option<Spanned<f64>>,
    pub torso_pitch_deg: Option<Spanned<f64>>,
    #[serde(default)]
    pub camera: CameraName,
}

/// Head joints and, optionally, leg joints by their LoLA names (snake case, in degrees).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawJoints {
    pub head_yaw_deg: Spanned<f64>,
    pub head_pitch_deg: Spanned<f64>,
    pub l_hip_yaw_pitch_deg: Option<Spanned<f64>>,
    pub l_hip_roll_deg: Option<Spanned<f64>>,
    pub l_hip_pitch_deg: Option<Spanned<f64>>,
    pub l_knee_pitch_deg: Option<Spanned<f64>>,
    pub l_ankle_pitch_deg: Option<Spanned<f64>>,
    pub l_ankle_roll_deg: Option<Spanned<f64>>,
    pub r_hip_yaw_pitch_deg: Option<Spanned<f64>>,
    pub r_hip_roll_deg: Option<Spanned<f64>>,
    pub r_hip_pitch_deg: Option<Spanned<f64>>,
    pub r_knee_pitch_deg: Option<Spanned<f64>>,
    pub r_ankle_pitch_deg: Option<Spanned<f64>>,
    pub r_ankle_roll_deg: Option<Spanned<f64>>,
}
