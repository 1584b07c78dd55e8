//! Standalone mode (`[joints] source = "lola"`, or `run --standalone`): with the team
//! framework stopped, nao-camcal is LoLA's client (`robot::lola`) and moves the head itself.
//! A calibration is started by the chest button (held `[trigger] chest_hold_ms`; the
//! framework is stopped, so the button has no game role), SIGUSR1 or `nao-camcal trigger`:
//!
//! 1. `posture.rs`: the robot must sit still, else a clear refusal and nothing moves;
//! 2. `tour.rs`: the head is stiffened (low, ramped) and taken through every pose of
//!    `[standalone]`, held at each until the collector has its view;
//! 3. the head is let go (stiffness ramped to 0) before the fit; `leds.rs` shows the state.
//!
//! Whatever ends the calibration (written, refused, failed, a stop signal, LoLA gone, a
//! panic) lets the head go: the tour releases it when dropped, the LoLA client's watchdog
//! drops a goal that is not renewed, and closing the client sends stiffness 0 before it
//! disconnects.

pub mod leds;
pub mod posture;
pub mod tour;

pub use posture::{check_sitting, check_sitting_still};
pub use tour::{HeadTour, TourStep};
