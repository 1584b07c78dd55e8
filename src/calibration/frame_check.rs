//! Checks that catch inputs no calibration can use, before any work: a frame that is black,
//! saturated, flat or without edges, and a nominal pose whose camera sees no ground.
//!
//! They are deliberately simple: a few statistics of the luma and a count of strong luma steps.
//! They do not recognise the field; a frame that passes may still hold no field line, and the
//! pipeline then fails with its own reason. What they reject is never a usable frame.

use crate::geometry::{Camera, CameraView, Intrinsics, Isometry, Pixel, World};
use image::GrayImage;

/// Darkest accepted mean luma (of 255).
pub const MIN_MEAN_LUMA: f64 = 20.0;
/// Largest accepted share of saturated pixels (luma ≥ [`SATURATED_LUMA`]), percent.
pub const MAX_SATURATED_PERCENT: f64 = 50.0;
/// Luma counted as saturated.
pub const SATURATED_LUMA: u8 = 250;
/// Smallest accepted standard deviation of the luma.
pub const MIN_LUMA_STDDEV: f64 = 4.0;
/// A luma step between neighbours two pixels apart (at 640 px width; farther apart in wider
/// frames, whose edges spread over more pixels) counted as a strong edge in a bright frame.
pub const STRONG_STEP_LUMA: u8 = 40;
/// In a darker frame the step is this share of its mean luma, but not below
/// [`MIN_STRONG_STEP_LUMA`]: in a dark hall a line 40 grey levels above the carpet is rare,
/// and the pipeline calibrates from such frames.
pub const STRONG_STEP_OF_MEAN: f64 = 0.6;
/// The smallest step counted as strong, well above the sensor noise of a dark frame.
pub const MIN_STRONG_STEP_LUMA: u8 = 20;
/// Smallest accepted share of pixels on a strong edge, percent. A single white line across
/// a 640×480 frame gives about 0.3 %.
pub const MIN_STRONG_EDGE_PERCENT: f64 = 0.05;
/// Ground farther than this does not count as seen (mm): lines beyond are too thin to detect.
pub const GROUND_RANGE_MM: f64 = 10_000.0;
/// Smallest accepted share of the image on ground within [`GROUND_RANGE_MM`], percent.
pub const MIN_GROUND_PERCENT: f64 = 10.0;

/// Why a frame cannot be calibrated from.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameProblem {
    /// No pixels.
    #[error("frame is empty ({width}×{height} px)")]
    Empty {
        /// Width (px).
        width: u32,
        /// Height (px).
        height: u32,
    },
    /// Nearly black.
    #[error(
        "frame is black: mean luma {mean_luma:.1} of 255, expected at least {min_mean_luma} \
         (lens covered or exposure far too short?)"
    )]
    TooDark {
        /// Mean luma of the frame.
        mean_luma: f64,
        /// Darkest accepted mean.
        min_mean_luma: f64,
    },
    /// Mostly white.
    #[error(
        "frame is saturated: {saturated_percent:.0} % of the pixels at luma {SATURATED_LUMA} \
         or more, expected at most {max_saturated_percent} % (exposure too long?)"
    )]
    Saturated {
        /// Share of saturated pixels (percent).
        saturated_percent: f64,
        /// Largest accepted share (percent).
        max_saturated_percent: f64,
    },
    /// One flat tone.
    #[error(
        "frame is flat: luma standard deviation {luma_stddev:.1}, expected at least \
         {min_luma_stddev} (no contrast: a grey or blank frame?)"
    )]
    Flat {
        /// Standard deviation of the luma.
        luma_stddev: f64,
        /// Smallest accepted standard deviation.
        min_luma_stddev: f64,
    },
    /// Too few strong edges to hold any field line.
    #[error(
        "frame shows no field lines: {strong_edge_percent:.3} % of the pixels on a strong edge \
         (luma step ≥ {step_luma}), expected at least {min_strong_edge_percent} %"
    )]
    NoEdges {
        /// The step counted as strong in this frame (luma).
        step_luma: u8,
        /// Share of pixels on a strong edge (percent).
        strong_edge_percent: f64,
        /// Smallest accepted share (percent).
        min_strong_edge_percent: f64,
    },
}

/// Why a nominal pose cannot show the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseProblem {
    /// The optical centre is not above the ground.
    #[error("camera height z_mm = {z_mm}: expected a height above the ground > 0 mm")]
    BelowGround {
        /// Height of the optical centre (mm).
        z_mm: f64,
    },
    /// The camera looks above the horizon.
    #[error(
        "the camera sees no ground: {ground_percent:.1} % of the image shows ground within \
         {range_m} m, expected at least {min_ground_percent} % (looking at the sky? pitch_deg \
         is positive looking down)",
        range_m = GROUND_RANGE_MM / 1000.0
    )]
    NoGround {
        /// Share of the image on ground within range (percent).
        ground_percent: f64,
        /// Smallest accepted share (percent).
        min_ground_percent: f64,
    },
}

/// Rejects frames that are empty, black, saturated, flat or without strong edges.
pub fn check_frame(frame: &GrayImage) -> Result<(), FrameProblem> {
    let (width, height) = frame.dimensions();
    let n = frame.as_raw().len();
    if n == 0 {
        return Err(FrameProblem::Empty { width, height });
    }
    // 1. Brightness and saturation.
    let n_f = n as f64;
    let mean = frame.as_raw().iter().map(|&v| v as f64).sum::<f64>() / n_f;
    if mean < MIN_MEAN_LUMA {
        return Err(FrameProblem::TooDark {
            mean_luma: mean,
            min_mean_luma: MIN_MEAN_LUMA,
        });
    }
    let saturated = frame
        .as_raw()
        .iter()
        .filter(|&&v| v >= SATURATED_LUMA)
        .count();
    let saturated_percent = 100.0 * saturated as f64 / n_f;
    if saturated_percent > MAX_SATURATED_PERCENT {
        return Err(FrameProblem::Saturated {
            saturated_percent,
            max_saturated_percent: MAX_SATURATED_PERCENT,
        });
    }
    // 2. Contrast.
    let variance = frame
        .as_raw()
        .iter()
        .map(|&v| (v as f64 - mean).powi(2))
        .sum::<f64>()
        / n_f;
    if variance.sqrt() < MIN_LUMA_STDDEV {
        return Err(FrameProblem::Flat {
            luma_stddev: variance.sqrt(),
            min_luma_stddev: MIN_LUMA_STDDEV,
        });
    }
    // 3. Strong edges: central differences along x or y.
    let step_luma = (STRONG_STEP_OF_MEAN * mean)
        .round()
        .clamp(MIN_STRONG_STEP_LUMA as f64, STRONG_STEP_LUMA as f64) as u8;
    let strong_edge_percent = 100.0 * strong_edge_pixels(frame, step_luma) as f64 / n_f;
    if strong_edge_percent < MIN_STRONG_EDGE_PERCENT {
        return Err(FrameProblem::NoEdges {
            step_luma,
            strong_edge_percent,
            min_strong_edge_percent: MIN_STRONG_EDGE_PERCENT,
        });
    }
    Ok(())
}

fn strong_edge_pixels(frame: &GrayImage, step_luma: u8) -> usize {
    let (w, h) = (frame.width() as usize, frame.height() as usize);
    let raw = frame.as_raw();
    let at = |x: usize, y: usize| raw[y * w + x];
    // Neighbours `k` px to each side: 1 at 640 px width, 2 at 1280.
    let k = (w / 640).max(1);
    let mut count = 0;
    for y in k..h.saturating_sub(k) {
        for x in k..w.saturating_sub(k) {
            let gx = at(x + k, y).abs_diff(at(x - k, y));
            let gy = at(x, y + k).abs_diff(at(x, y - k));
            if gx.max(gy) >= step_luma {
                count += 1;
            }
        }
    }
    count
}

/// The share of the image (percent) whose rays meet the ground within [`GROUND_RANGE_MM`].
pub fn ground_percent(intrinsics: &Intrinsics, world_from_camera: &Isometry<World, Camera>) -> f64 {
    const SAMPLES_X: u32 = 32;
    const SAMPLES_Y: u32 = 24;
    let view = CameraView::new(*intrinsics, *world_from_camera);
    let mut hits = 0;
    for j in 0..SAMPLES_Y {
        for i in 0..SAMPLES_X {
            let px = Pixel::new(
                (i as f64 + 0.5) / SAMPLES_X as f64 * intrinsics.width as f64 - 0.5,
                (j as f64 + 0.5) / SAMPLES_Y as f64 * intrinsics.height as f64 - 0.5,
            );
            if view.ground_point(&px, GROUND_RANGE_MM).is_some() {
                hits += 1;
            }
        }
    }
    100.0 * hits as f64 / (SAMPLES_X * SAMPLES_Y) as f64
}

/// Rejects a nominal pose below the ground or one that sees hardly any ground nearby.
pub fn check_sees_ground(
    intrinsics: &Intrinsics,
    world_from_camera: &Isometry<World, Camera>,
) -> Result<(), PoseProblem> {
    let z_mm = world_from_camera.origin().z();
    if z_mm.is_nan() || z_mm <= 0.0 {
        return Err(PoseProblem::BelowGround { z_mm });
    }
    let ground_percent = ground_percent(intrinsics, world_from_camera);
    if ground_percent < MIN_GROUND_PERCENT {
        return Err(PoseProblem::NoGround {
            ground_percent,
            min_ground_percent: MIN_GROUND_PERCENT,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::PoseRecord;
    use image::Luma;

    fn carpet_with_lines() -> GrayImage {
        GrayImage::from_fn(640, 480, |x, y| {
            let on_line = (200..215).contains(&y) || (x + y / 2) % 200 < 12;
            Luma([if on_line { 225 } else { 95 }])
        })
    }

    #[test]
    fn a_carpet_with_white_lines_passes() {
        assert_eq!(check_frame(&carpet_with_lines()), Ok(()));
    }

    /// A dark hall: carpet at 25, lines at 55 with a soft edge, at both resolutions. Such
    /// frames were refused before although the pipeline calibrates from them.
    #[test]
    fn a_dark_hall_with_faint_lines_passes() {
        for width in [640u32, 1280] {
            let s = width / 640;
            let frame = GrayImage::from_fn(width, width * 3 / 4, |x, y| {
                let d = ((x / s + y / s / 2) % 200) as i32;
                // 12 px line, ramps of 2 px (scaled) each side.
                let level = match d {
                    0..=11 => 55,
                    12..=13 => 45 - (d - 12) * 10,
                    198..=199 => 35 + (d - 198) * 10,
                    _ => 25,
                };
                Luma([level as u8])
            });
            assert_eq!(check_frame(&frame), Ok(()), "{width} px");
        }
    }

    #[test]
    fn black_saturated_flat_and_edgeless_frames_are_named() {
        let black = GrayImage::from_pixel(640, 480, Luma([3]));
        assert!(matches!(
            check_frame(&black),
            Err(FrameProblem::TooDark { .. })
        ));
        let white = GrayImage::from_pixel(640, 480, Luma([255]));
        assert!(matches!(
            check_frame(&white),
            Err(FrameProblem::Saturated { .. })
        ));
        let grey = GrayImage::from_pixel(640, 480, Luma([110]));
        assert!(matches!(check_frame(&grey), Err(FrameProblem::Flat { .. })));
        // A smooth gradient has contrast but no edge.
        let ramp = GrayImage::from_fn(640, 480, |x, _| Luma([40 + (x / 4) as u8]));
        assert!(matches!(
            check_frame(&ramp),
            Err(FrameProblem::NoEdges { .. })
        ));
        // A dark frame of noise only: its steps stay below the dark frames' threshold.
        let mut state = 7u32;
        let noise = GrayImage::from_fn(640, 480, |_, _| {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            Luma([24 + ((state >> 24) % 16) as u8])
        });
        assert!(matches!(
            check_frame(&noise),
            Err(FrameProblem::NoEdges { step_luma: 20, .. })
        ));
        let empty = GrayImage::new(0, 0);
        assert!(matches!(
            check_frame(&empty),
            Err(FrameProblem::Empty { .. })
        ));
    }

    fn pose(z_mm: f64, pitch_deg: f64) -> Isometry<World, Camera> {
        PoseRecord {
            x_mm: -1500.0,
            y_mm: 0.0,
            z_mm,
            yaw_deg: 180.0,
            pitch_deg,
            roll_deg: 0.0,
        }
        .to_isometry()
    }

    #[test]
    fn looking_down_sees_ground_and_looking_up_does_not() {
        let k = Intrinsics::nao_v6_upper(640, 480);
        assert_eq!(check_sees_ground(&k, &pose(480.0, 20.0)), Ok(()));
        assert!(ground_percent(&k, &pose(480.0, 20.0)) > 80.0);
        assert!(matches!(
            check_sees_ground(&k, &pose(480.0, -30.0)),
            Err(PoseProblem::NoGround { .. })
        ));
        assert!(matches!(
            check_sees_ground(&k, &pose(-5.0, 20.0)),
            Err(PoseProblem::BelowGround { .. })
        ));
    }
}
