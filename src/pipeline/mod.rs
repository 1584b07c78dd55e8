//! The calibration pipeline, one stage per file, in the order data flows through it:
//! warp (a), edges (b), hough (c), voronoi (d), filters (e) — run together by `lines` —,
//! matching (f), corners and pnp (g), measure (i); the fit and the gate live in
//! `calibration`.

pub mod align;
pub mod parallel;
pub mod warp;

pub mod edges;
pub mod expected;
pub mod filters;
pub mod hough;
pub mod line_edges;
pub mod lines;
pub mod voronoi;

pub mod contrast;
pub mod corners;
pub mod detected;
pub mod matching;
pub mod measure;
pub mod pnp;

#[cfg(test)]
#[path = "lines/scenes.rs"]
pub(crate) mod scenes;
