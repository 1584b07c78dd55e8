//! Stage b (thesis §4.1): Canny edges of the bird's-eye view with automatic thresholds, then
//! filtered so that mostly the edges of the paint remain.
//!
//! Thresholds: the thesis takes Kerry Wong's rule, mean ± one standard deviation of the
//! *intensity*. Canny compares the *gradient magnitude*, and intensity statistics track the
//! brightness of the carpet more than the contrast of the lines, so by default we take the
//! statistic of the quantity Canny thresholds: mean μ and deviation σ of the L2 Sobel (3×3)
//! gradient magnitude over the eroded valid region. High = μ + σ. On a field the magnitude
//! is heavy-tailed (flat carpet, a few strong edges), so μ − σ is below zero; the low
//! threshold is therefore max(μ − σ, [`EdgeParams::low_to_high`] · high). The intensity
//! rule stays available as [`ThresholdStatistic::Intensity`].
//!
//! Known limits: a frame with almost no paint gives a low σ and a noisy edge image; the
//! filters below and the line stages' length thresholds carry the load there.

use crate::cv::{gray_from_mat, mat_from_gray};
use components::remove_small_components;
use image::GrayImage;
use opencv::core::{Mat, Point, Size, BORDER_DEFAULT};
use opencv::imgproc;
use opencv::prelude::*;

pub(crate) mod components;

/// Which statistic sets the Canny thresholds (both as mean ± one σ over the valid region).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ThresholdStatistic {
    /// Of the L2 Sobel gradient magnitude, the quantity Canny compares (default).
    GradientMagnitude,
    /// Of the smoothed intensity, as the thesis and Kerry Wong state it.
    Intensity,
}

/// How edges are found and cleaned.
#[derive(Debug, Clone, Copy)]
pub struct EdgeParams {
    /// Gaussian blur before Canny (σ, px; 0 = none). Kernel side 5 px.
    pub blur_sigma_px: f64,
    /// How far into the valid region edges are dropped (px): the warp's step to black,
    /// widened by the blur and Sobel kernels, must not become an edge.
    pub border_px: u32,
    /// Which statistic sets the thresholds.
    pub statistic: ThresholdStatistic,
    /// Lowest ratio of low to high threshold (OpenCV advises 1:2 to 1:3).
    pub low_to_high: f64,
    /// The high threshold is mean + this many σ of the statistic (the thesis: one).
    pub high_sigmas: f64,
    /// Floor of the high threshold (gradient units), so a blank view gives no noise edges.
    pub min_high: f64,
    /// Connected edges shorter than this are dropped (mm on the ground); below the shortest
    /// field-line edge (a goal-area side, about 550 mm) but above carpet texture.
    pub min_component_mm: f64,
    /// Radius of the neighbourhood that must hold paint (px).
    pub paint_radius_px: u32,
    /// Paint pixels the neighbourhood must hold for its edge pixel to stay.
    pub min_paint_px: u32,
    /// Paint is brighter than mean + this many σ of the valid region's intensity.
    pub paint_sigmas: f64,
    /// Bright areas wider than this in both directions are taken out before Canny by a white
    /// top-hat (mm on the ground; 0 = off): boards, walls and lit patches are wide, painted
    /// lines (even far ones, smeared in depth by the warp) are not, and their strong edges
    /// would otherwise set thresholds that faint far lines cannot pass.
    pub tophat_width_mm: f64,
    /// The high threshold is at least this many σ of the frame's noise in the gradient (0 =
    /// off), the σ read from the median gradient magnitude, which the flat carpet sets: in a
    /// dark, noisy hall mean + σ of the gradient lies inside the noise and every carpet
    /// speck becomes an edge. Only noisy frames reach this floor.
    pub noise_sigmas: f64,
}

impl Default for EdgeParams {
    fn default() -> Self {
        Self {
            blur_sigma_px: 1.0,
            border_px: 3,
            statistic: ThresholdStatistic::GradientMagnitude,
            low_to_high: 0.5,
            high_sigmas: 1.0,
            min_high: 20.0,
            min_component_mm: 300.0,
            paint_radius_px: 2,
            min_paint_px: 2,
            paint_sigmas: 1.0,
            tophat_width_mm: 0.0,
            noise_sigmas: 5.0,
        }
    }
}

/// The thresholds Canny ran with and the statistic they came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CannyThresholds {
    /// Hysteresis low threshold (gradient units: L2 of 3×3 Sobel, at most 4·255·√2).
    pub low: f64,
    /// Hysteresis high threshold (gradient units).
    pub high: f64,
    /// Mean of the statistic over the valid region.
    pub mean: f64,
    /// Its standard deviation.
    pub sigma: f64,
}

/// Edge pixels that the filters took out, by filter.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EdgeRemovals {
    /// Within [`EdgeParams::border_px`] of the valid region's border.
    pub border_px: usize,
    /// Without paint in their neighbourhood (grass, background).
    pub without_paint_px: usize,
    /// In connected components shorter than [`EdgeParams::min_component_mm`].
    pub short_component_px: usize,
}

/// The cleaned edge image.
#[derive(Debug, Clone)]
pub struct Edges {
    /// 255 on edge pixels, 0 elsewhere.
    pub image: GrayImage,
    /// Gradient direction at each pixel (rad, atan2(dy, dx); toward brighter), row-major.
    pub gradient_rad: Vec<f32>,
    /// The thresholds used.
    pub thresholds: CannyThresholds,
    /// What the filters removed.
    pub removed: EdgeRemovals,
    /// Edge pixels kept.
    pub count: usize,
}

/// Canny edges of `image` inside `valid`, cleaned (steps in the body).
pub fn detect_edges(
    image: &GrayImage,
    valid: &GrayImage,
    mm_per_px: f64,
    params: &EdgeParams,
) -> opencv::Result<Edges> {
    let (w, h) = image.dimensions();
    // 1. Smooth, then the Sobel gradient Canny will use.
    let src = mat_from_gray(image)?;
    let mut smooth = Mat::default();
    if params.blur_sigma_px > 0.0 {
        let k = Size::new(5, 5);
        imgproc::gaussian_blur(
            &src,
            &mut smooth,
            k,
            params.blur_sigma_px,
            0.0,
            BORDER_DEFAULT,
        )?;
    } else {
        smooth = src;
    }
    if params.tophat_width_mm > 0.0 {
        let side = ((params.tophat_width_mm / mm_per_px).round() as i32).max(5) | 1;
        let kernel = imgproc::get_structuring_element(
            imgproc::MORPH_RECT,
            Size::new(side, side),
            Point::new(-1, -1),
        )?;
        let mut tophat = Mat::default();
        imgproc::morphology_ex(
            &smooth,
            &mut tophat,
            imgproc::MORPH_TOPHAT,
            &kernel,
            Point::new(-1, -1),
            1,
            BORDER_DEFAULT,
            imgproc::morphology_default_border_value()?,
        )?;
        smooth = tophat;
    }
    let (mut dx, mut dy) = (Mat::default(), Mat::default());
    imgproc::spatial_gradient(&smooth, &mut dx, &mut dy, 3, BORDER_DEFAULT)?;
    // 2. The valid region shrunk by the border.
    let inner = erode(valid, params.border_px);
    // 3. Thresholds from the statistic over the inner region.
    let (gx, gy) = (dx.data_typed::<i16>()?, dy.data_typed::<i16>()?);
    let smooth_px = smooth.data_bytes()?;
    let n = w as usize * h as usize;
    let (mut grad_sums, mut int_sums) = (Sums::default(), Sums::default());
    let mut magnitudes = MagnitudeHistogram::new();
    let inner_px = inner.as_raw();
    for i in (0..n).step_by(STAT_STRIDE) {
        if inner_px[i] > 0 {
            let g = ((gx[i] as f32).powi(2) + (gy[i] as f32).powi(2)).sqrt();
            grad_sums.add(g as f64);
            int_sums.add(smooth_px[i] as f64);
            magnitudes.add(g);
        }
    }
    let (grad_stats, int_stats) = (grad_sums.mean_sigma(), int_sums.mean_sigma());
    let (mean, sigma) = match params.statistic {
        ThresholdStatistic::GradientMagnitude => grad_stats,
        ThresholdStatistic::Intensity => int_stats,
    };
    let high = (mean + params.high_sigmas * sigma)
        .max(params.min_high)
        .max(params.noise_sigmas * magnitudes.noise_sigma());
    let low = (mean - sigma).max(params.low_to_high * high).min(high);
    let thresholds = CannyThresholds {
        low,
        high,
        mean,
        sigma,
    };
    // 4. Canny on our gradient, so the statistic and the thresholds share a scale.
    let mut canny = Mat::default();
    imgproc::canny_derivative(&dx, &dy, &mut canny, low, high, true)?;
    let mut edges = gray_from_mat(&canny)?;
    let mut removed = EdgeRemovals::default();
    // 5. Drop the border of the valid region.
    for (e, m) in edges.as_mut().iter_mut().zip(inner_px) {
        if *e > 0 && *m == 0 {
            *e = 0;
            removed.border_px += 1;
        }
    }
    // 6. Drop edge pixels with no paint near them (thesis: "checked for white pixels");
    // counted at edge pixels only (about 1 % of the view). No count is below zero.
    if params.min_paint_px > 0 {
        let paint_level = int_stats.0 + params.paint_sigmas * int_stats.1;
        let (wu, hu, r) = (w as usize, h as usize, params.paint_radius_px as usize);
        let px = edges.as_mut();
        for y in 0..hu {
            let ys = y.saturating_sub(r)..=(y + r).min(hu - 1);
            for x in 0..wu {
                if px[y * wu + x] == 0 {
                    continue;
                }
                let xs = x.saturating_sub(r)..=(x + r).min(wu - 1);
                let mut paint = 0u32;
                for py in ys.clone() {
                    let row = &smooth_px[py * wu..(py + 1) * wu];
                    paint += row[xs.clone()]
                        .iter()
                        .filter(|&&v| v as f64 > paint_level)
                        .count() as u32;
                }
                if paint < params.min_paint_px {
                    px[y * wu + x] = 0;
                    removed.without_paint_px += 1;
                }
            }
        }
    }
    // 7. Drop short connected components (8-connected; pixel count ≈ length in px).
    let min_px = (params.min_component_mm / mm_per_px).round() as usize;
    removed.short_component_px = remove_small_components(&mut edges, min_px);
    let mut count = 0;
    let mut gradient_rad = vec![0.0f32; n];
    for (i, &e) in edges.as_raw().iter().enumerate() {
        if e > 0 {
            count += 1;
            gradient_rad[i] = (gy[i] as f32).atan2(gx[i] as f32);
        }
    }
    Ok(Edges {
        image: edges,
        gradient_rad,
        thresholds,
        removed,
        count,
    })
}

/// Every how many pixels (row-major) the statistic samples: plenty for a mean and a σ.
const STAT_STRIDE: usize = 3;

/// Gradient magnitudes counted in bins, for their median without keeping or sorting them.
struct MagnitudeHistogram {
    bins: [u32; MAGNITUDE_BINS],
    count: u32,
}

/// Bins of [`MagnitudeHistogram`]: a 3×3 Sobel magnitude of 8-bit pixels stays below 1443.
const MAGNITUDE_BINS: usize = 4096;
/// Width of one bin (gradient units).
const MAGNITUDE_BIN: f32 = 0.5;

impl MagnitudeHistogram {
    fn new() -> Self {
        Self {
            bins: [0; MAGNITUDE_BINS],
            count: 0,
        }
    }

    fn add(&mut self, magnitude: f32) {
        let bin = ((magnitude / MAGNITUDE_BIN) as usize).min(MAGNITUDE_BINS - 1);
        self.bins[bin] += 1;
        self.count += 1;
    }

    /// The σ of the noise in each gradient component, from the median magnitude (0 for
    /// none): where noise alone sets a magnitude it is Rayleigh distributed, with its median
    /// at √(2 ln 2) ≈ 1.177 σ.
    fn noise_sigma(&self) -> f64 {
        let half = self.count.div_ceil(2);
        let mut seen = 0;
        for (bin, &n) in self.bins.iter().enumerate() {
            seen += n;
            if n > 0 && seen >= half {
                let median = (bin as f32 + 0.5) * MAGNITUDE_BIN;
                return median as f64 / (2.0 * std::f64::consts::LN_2).sqrt();
            }
        }
        0.0
    }
}

/// Running sums for a mean and a standard deviation.
#[derive(Default)]
struct Sums {
    n: f64,
    s: f64,
    s2: f64,
}

impl Sums {
    fn add(&mut self, v: f64) {
        self.n += 1.0;
        self.s += v;
        self.s2 += v * v;
    }

    /// Mean and standard deviation; (0, 0) when empty.
    fn mean_sigma(&self) -> (f64, f64) {
        if self.n == 0.0 {
            return (0.0, 0.0);
        }
        let mean = self.s / self.n;
        (mean, (self.s2 / self.n - mean * mean).max(0.0).sqrt())
    }
}

/// The mask eroded by a square of half-side `r`; outside the image counts as invalid.
/// Separable: a pixel stays when its row window and then its column window hold no zero,
/// found from the runs of nonzero pixels.
fn erode(mask: &GrayImage, r: u32) -> GrayImage {
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let r = r as usize;
    let src = mask.as_raw();
    // A whole frame (the alignment's) erodes to its inner rectangle: no passes needed.
    if src.iter().all(|&v| v > 0) {
        return GrayImage::from_fn(w as u32, h as u32, |x, y| {
            let (x, y) = (x as usize, y as usize);
            let inside = x >= r && y >= r && x + r < w && y + r < h;
            image::Luma([if inside { 255 } else { 0 }])
        });
    }
    erode_by_passes(mask, r)
}

/// [`erode`] by a pass along rows, then one along columns.
fn erode_by_passes(mask: &GrayImage, r: usize) -> GrayImage {
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let src = mask.as_raw();
    // Along rows: a run of 2r + 1 nonzero pixels ending at x keeps its centre x - r.
    let mut rows = vec![0u8; w * h];
    for y in 0..h {
        let (line, kept) = (&src[y * w..(y + 1) * w], &mut rows[y * w..(y + 1) * w]);
        let mut run = 0;
        for x in 0..w {
            run = if line[x] > 0 { run + 1 } else { 0 };
            if run > 2 * r {
                kept[x - r] = 255;
            }
        }
    }
    // Along columns, row by row with one run per column.
    let mut out = vec![0u8; w * h];
    let mut runs = vec![0u32; w];
    for y in 0..h {
        let line = &rows[y * w..(y + 1) * w];
        for (run, &v) in runs.iter_mut().zip(line) {
            *run = if v > 0 { *run + 1 } else { 0 };
        }
        if y >= 2 * r {
            let kept = &mut out[(y - r) * w..(y - r + 1) * w];
            for (o, &run) in kept.iter_mut().zip(&runs) {
                if run as usize > 2 * r {
                    *o = 255;
                }
            }
        }
    }
    GrayImage::from_raw(w as u32, h as u32, out).expect("size matches")
}

/// The edge image in white on black (thesis figure 5.2b).
pub fn draw_edges(edges: &Edges) -> image::RgbImage {
    crate::debug::to_rgb(&edges.image)
}

#[cfg(test)]
mod tests;
