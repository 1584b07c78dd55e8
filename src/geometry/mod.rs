//! Geometry: frames, Euler angles, camera projection and the pose records of files.

mod camera;
mod euler;
mod frames;
mod pose;

pub use camera::{
    cv_from_camera, resolution_scale, CameraView, Intrinsics, Pixel, REFERENCE_WIDTH_PX,
};
pub use euler::{rotation_angle_between, EulerZyx};
pub use frames::{Camera, CameraCv, Head, Isometry, Point, Robot, Torso, Vector, World};
pub use pose::{Offset, PoseRecord};
