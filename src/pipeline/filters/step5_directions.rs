//! Step 5 (thesis §4.2.6): in the bird's-eye view field lines are parallel or perpendicular,
//! so every line should be near one of two principal directions 90° apart. Directions are
//! compared modulo 90°. Each line collects inliers within the tolerance (weighted by segment
//! length); the line with the most inlier length wins and the principal direction is the
//! length-weighted circular mean of its inliers. Lines off both directions go (goal posts,
//! which the view stretches away from the camera).

use super::{Candidate, FilterParams};
use std::f64::consts::FRAC_PI_2;

/// The principal direction (rad, [0, π/2)) and which candidates are off it.
pub(crate) fn run(c: &[Candidate], params: &FilterParams) -> (Option<f64>, Vec<bool>) {
    let tol = params.principal_tolerance_deg.to_radians();
    let angle = |x: &Candidate| x.line.polar.theta.rem_euclid(FRAC_PI_2);
    let weight = |x: &Candidate| x.line.length_px();
    // 1. The line with the most inlier length.
    let inliers = |a: f64| c.iter().filter(move |x| off_by(angle(x), a) <= tol);
    let Some(seed) = c
        .iter()
        .map(|x| (angle(x), inliers(angle(x)).map(weight).sum::<f64>()))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(a, _)| a)
    else {
        return (None, Vec::new());
    };
    // 2. Circular mean with period 90°: angles times 4 on the unit circle.
    let (s, co) = inliers(seed).fold((0.0, 0.0), |(s, co), x| {
        let phi = 4.0 * angle(x);
        (s + weight(x) * phi.sin(), co + weight(x) * phi.cos())
    });
    let principal = (s.atan2(co) / 4.0).rem_euclid(FRAC_PI_2);
    // 3. Off both directions.
    let drop = c
        .iter()
        .map(|x| off_by(angle(x), principal) > tol)
        .collect();
    (Some(principal), drop)
}

/// Angle between two directions modulo 90° (rad, [0, π/4]).
pub(crate) fn off_by(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(FRAC_PI_2);
    d.min(FRAC_PI_2 - d)
}
