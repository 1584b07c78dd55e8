//! Simulation: rendered frames of a field from a known true pose, with the truth beside them.
//! Used by `render`, the demo and the tests; the core never imports it.

mod render;
mod rng;

pub use render::{render_field, Materials, SUPERSAMPLE};
pub use rng::Rng;
