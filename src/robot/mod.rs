//! The robot's edges: frames from the upper camera (V4L2) and joint samples from the team
//! framework's shared memory. Each adapter sits behind a small trait so the simulated robot
//! (`sim/`) can stand in as a backend of its own; no vision code lives here.

pub mod camera;
pub mod joints;
