//! A scenario on disk: `scene.toml` exactly in the scene format of docs/conventions.md (what
//! `nao-camcal calibrate` reads), the frames as PNG, and `truth.toml` beside them with what
//! the calibration must find. Each view is written as the robot the renderer stood there
//! (`[view.robot]` and `[view.joints]`), not as its camera pose: the calibration then
//! builds the nominal pose and its torso split through the same kinematics as for a real
//! robot, and a rendered scene calibrates bit for bit as the renderer's in-memory input.
//!
//! ```toml
//! seed = 17
//! site = "penalty-area"
//! placement_mm = [12.5, -40.0]      # the robot truly stands here off its nominal placement
//! placement_heading_deg = 7.5       # ... turned this far left (only with a heading error)
//! [offset]                          # hidden T_offset (docs/conventions.md#offsets)
//! yaw_deg = 1.2
//! pitch_deg = -0.4
//! roll_deg = 0.3
//! translation_mm = [0.0, 0.0, 0.0]
//! [params]                          # the ScenarioParams it was rendered from
//! [[view]]                          # per view: image, true and nominal pose, joints
//! ```

use super::placement::Site;
use super::props::Props;
use super::scenario::{Scenario, ScenarioParams};
use crate::calibration::Freedom;
use crate::geometry::{Intrinsics, Offset, PoseRecord};
use crate::kinematics::{CameraName, LegJoints};
use serde::{Deserialize, Serialize};
use std::io;
use std::path::{Path, PathBuf};

/// `scene.toml` as docs/conventions.md#scene-file defines it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneFile {
    /// Pinhole intrinsics and distortion of the frames.
    pub camera: Intrinsics,
    /// The field preset.
    pub field: FieldRecord,
    /// What the calibration may change.
    pub fit: FitRecord,
    /// One entry per frame.
    pub view: Vec<SceneView>,
}

/// `[field]` of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FieldRecord {
    /// "spl2020" or "spl2019".
    pub preset: String,
}

/// `[fit]` of a scene.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FitRecord {
    /// "fixed" or "free".
    pub translation: Freedom,
    /// "fixed" or "free".
    pub placement: Freedom,
    /// "free" for a robot set down by eye (written only then: the other scenes' `[fit]`
    /// has no `heading` key).
    #[serde(default, skip_serializing_if = "is_fixed")]
    pub heading: Freedom,
}

fn is_fixed(f: &Freedom) -> bool {
    *f == Freedom::Fixed
}

/// One `[[view]]` of a scene: its frame and where the nominal pose comes from, a camera
/// pose or a robot and its joints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneView {
    /// Frame file, relative to the scene file.
    pub image: String,
    /// Nominal `world_from_camera`, where the view gives it directly.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<PoseRecord>,
    /// Where the robot stands, where the kinematics give the pose.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<RobotRecord>,
    /// Its head joints, with `robot`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints: Option<JointsRecord>,
}

/// `[view.robot]` of a scene: a robot standing upright (IMU and legs at their defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotRecord {
    /// x of the ground point between its feet (mm).
    pub x_mm: f64,
    /// y of that point (mm).
    pub y_mm: f64,
    /// Heading of its x axis (deg).
    pub theta_deg: f64,
    /// Which head camera took the frame.
    pub camera: CameraName,
}

/// `[view.joints]` of a scene: the head joints and, where the posture is known, the legs'
/// pitch joints (deg).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointsRecord {
    /// HeadYaw.
    pub head_yaw_deg: f64,
    /// HeadPitch, positive looks down.
    pub head_pitch_deg: f64,
    /// The legs' pitch joints, as a recorded robot gives them; absent where the scene
    /// leaves the posture unknown.
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub legs: Option<LegPitchRecord>,
}

/// The pitch joints of both legs (deg): what says how high the robot stands.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LegPitchRecord {
    /// LHipPitch.
    pub l_hip_pitch_deg: f64,
    /// LKneePitch.
    pub l_knee_pitch_deg: f64,
    /// LAnklePitch.
    pub l_ankle_pitch_deg: f64,
    /// RHipPitch.
    pub r_hip_pitch_deg: f64,
    /// RKneePitch.
    pub r_knee_pitch_deg: f64,
    /// RAnklePitch.
    pub r_ankle_pitch_deg: f64,
}

impl LegPitchRecord {
    /// The ready stance the renderer's robots stand in.
    pub fn ready() -> Self {
        let r = LegJoints::READY;
        Self {
            l_hip_pitch_deg: r.hip_pitch_deg,
            l_knee_pitch_deg: r.knee_pitch_deg,
            l_ankle_pitch_deg: r.ankle_pitch_deg,
            r_hip_pitch_deg: r.hip_pitch_deg,
            r_knee_pitch_deg: r.knee_pitch_deg,
            r_ankle_pitch_deg: r.ankle_pitch_deg,
        }
    }
}

/// `truth.toml`: the hidden answer of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthFile {
    /// The seed the scene came from.
    pub seed: u64,
    /// Where the robot stood.
    pub site: Site,
    /// The robot's true position minus its nominal one (mm).
    pub placement_mm: [f64; 2],
    /// The robot's true heading minus its nominal one (deg), about the vertical through its
    /// nominal ground point; absent (0) without a heading error.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub placement_heading_deg: f64,
    /// The hidden offset (docs/conventions.md#offsets).
    pub offset: Offset,
    /// The params the scene was rendered from.
    pub params: ScenarioParams,
    /// Props in the scene.
    pub props: Props,
    /// One entry per view, in the scene's order.
    pub view: Vec<TruthView>,
}

/// One view's truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthView {
    /// Frame file, as in the scene.
    pub image: String,
    /// The camera's true `world_from_camera`.
    pub true_pose: PoseRecord,
    /// The nominal pose written in the scene.
    pub nominal_pose: PoseRecord,
    /// HeadYaw joint (deg).
    pub head_yaw_deg: f64,
    /// HeadPitch joint (deg).
    pub head_pitch_deg: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Frame file name of view `i` of `n`: `frame.png` alone, else `frame-0.png`, ...
pub fn frame_name(i: usize, n: usize) -> String {
    if n == 1 {
        "frame.png".to_string()
    } else {
        format!("frame-{i}.png")
    }
}

/// Writes `scene.toml`, the frames and `truth.toml` into `dir` (created if missing) and
/// returns the path of `scene.toml`.
pub fn write_scenario(dir: &Path, scenario: &Scenario) -> io::Result<PathBuf> {
    std::fs::create_dir_all(dir)?;
    let n = scenario.views.len();
    // 1. Frames.
    for (i, view) in scenario.views.iter().enumerate() {
        view.frame
            .save(dir.join(frame_name(i, n)))
            .map_err(|e| io::Error::other(format!("cannot write frame {i}: {e}")))?;
    }
    // 2. The scene: the robot as it nominally stands, and its head joints.
    let robot = RobotRecord {
        x_mm: scenario.placement.x_mm,
        y_mm: scenario.placement.y_mm,
        theta_deg: scenario.placement.theta_deg,
        camera: CameraName::Top,
    };
    let scene = SceneFile {
        camera: scenario.intrinsics,
        field: FieldRecord {
            preset: scenario.preset.clone(),
        },
        fit: FitRecord {
            translation: scenario.fit.translation,
            placement: scenario.fit.placement,
            heading: scenario.fit.heading,
        },
        view: (0..n)
            .map(|i| SceneView {
                image: frame_name(i, n),
                pose: None,
                robot: Some(robot),
                joints: Some(JointsRecord {
                    head_yaw_deg: scenario.views[i].head_yaw_deg,
                    head_pitch_deg: scenario.views[i].head_pitch_deg,
                    // A robot off its nominal height stands in a posture the scene leaves
                    // unknown, as a robot recorded without its leg joints.
                    legs: (scenario.params.height_error_mm == 0.0).then(LegPitchRecord::ready),
                }),
            })
            .collect(),
    };
    // 3. The truth beside it.
    let truth = TruthFile {
        seed: scenario.seed,
        site: scenario.site,
        placement_mm: scenario.placement_error_mm,
        placement_heading_deg: scenario.heading_error_deg,
        offset: scenario.offset,
        params: scenario.params.clone(),
        props: scenario.props.clone(),
        view: scenario
            .views
            .iter()
            .enumerate()
            .map(|(i, v)| TruthView {
                image: frame_name(i, n),
                true_pose: PoseRecord::of(&v.true_pose),
                nominal_pose: PoseRecord::of(&v.nominal_pose),
                head_yaw_deg: v.head_yaw_deg,
                head_pitch_deg: v.head_pitch_deg,
            })
            .collect(),
    };
    let scene_path = dir.join("scene.toml");
    std::fs::write(&scene_path, to_toml(&scene)?)?;
    std::fs::write(dir.join("truth.toml"), to_toml(&truth)?)?;
    Ok(scene_path)
}

/// Reads the `truth.toml` written beside a scene.
pub fn read_truth(path: &Path) -> io::Result<TruthFile> {
    let text = std::fs::read_to_string(path)?;
    toml::from_str(&text).map_err(|e| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}: not a truth file: {e}", path.display()),
        )
    })
}

fn to_toml<T: Serialize>(value: &T) -> io::Result<String> {
    toml::to_string_pretty(value).map_err(io::Error::other)
}
