//! Simulation: rendered frames of a field from a known true pose, with the truth beside them.
//! Used by `render`, the demo and the tests; the core never imports it.

#[cfg(test)]
mod cases;
mod cli;
mod dressing;
mod head_motor;
mod lens;
pub mod lola;
#[cfg(test)]
mod lola_tests;
mod options;
mod paint;
mod placement;
mod posture;
mod props;
mod render;
mod rng;
pub mod robot;
mod scenario;
#[cfg(test)]
mod scenario_tests;
mod sensor;
mod shapes;
mod suite;
mod texture;
mod tracer;
pub mod v4l2_output;
mod visibility;
mod write;

#[cfg(test)]
pub(crate) use cases::facing_own_goal;
pub use cli::{run_render, RenderJob};
pub use dressing::{lab_ball_count, EffectLevel, MAX_HIDDEN_FRACTION};
pub use head_motor::{
    ENCODER_NOISE_DEG, HEAD_MAX_SPEED_DEG_S, HEAD_MIN_STIFFNESS, HEAD_PITCH_LIMITS_DEG, HEAD_TAU_S,
    HEAD_YAW_LIMIT_DEG,
};
pub use options::{LightBands, Materials, RenderOptions};
pub use placement::Site;
pub use posture::{Posture, SITTING_HIP_HEIGHT_MM, SITTING_LEGS};
pub use props::{BallProp, BoardProp, PersonProp, Props, RobotProp, BALL_RADIUS_MM};
pub use render::{render_field, render_frame};
pub use rng::Rng;
pub use scenario::{
    nominal_from_truth, plan_scenario, render_scenario, Scenario, ScenarioParams, ScenarioPlan,
    ScenarioView,
};
pub use suite::accuracy_suite;
pub use visibility::{is_calibratable, visible_lines, DirectionVisibility};
pub use write::{
    frame_name, read_truth, write_scenario, FieldRecord, FitRecord, JointsRecord, RobotRecord,
    SceneFile, SceneView, TruthFile, TruthView,
};

#[cfg(test)]
mod render_tests;
