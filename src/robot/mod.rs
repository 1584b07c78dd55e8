//! The robot's edges: frames from the upper camera (V4L2) and joint samples from the team
//! framework's shared memory. Each adapter sits behind a small trait so the simulated robot
//! (`sim/`) can stand in as a backend of its own; no vision code lives here.

pub mod camera;
pub mod joints;
pub mod lola;

use std::time::Duration;

/// Now on CLOCK_MONOTONIC: the clock of V4L2 buffer timestamps (uvcvideo, vivid) and of joint
/// samples, so that a frame and the joints of its moment can be paired.
pub fn monotonic_now() -> Duration {
    let mut now = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut now) };
    Duration::new(
        now.tv_sec.max(0) as u64,
        now.tv_nsec.clamp(0, 999_999_999) as u32,
    )
}
