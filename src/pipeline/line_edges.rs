//! Line edges in the camera image, without a pose: which edges border a painted field line.
//!
//! The bird's-eye stages (b-e) know the ground scale from the nominal pose. Real clutter
//! (robots, balls, legs, goal nets, sun stripes, walls) is easier to reject where the
//! colours still are, in the camera image, and a frame whose pose is unknown or far off
//! has nothing else. A painted line is a narrow stripe, brighter and less saturated than
//! the carpet on *both* sides of it, so an edge counts as a line edge only when:
//! 1. an edge of the opposite direction lies across a stripe at most
//!    [`LineEdgeParams::max_width`] wide (the line's other side);
//! 2. just outside both edges is carpet (the field's hue, found from the frame itself);
//! 3. the stripe is brighter than both outsides, and on stripes wide enough for the
//!    colour to be resolved (JPEG and YUYV halve chroma), less coloured than them;
//! 4. the kept edges form long or elongated components (balls and robot parts form short
//!    or round ones).
//!
//! Without colour (the renderer's and the daemon's luma frames) step 2 checks only that
//! the outsides are darker than the stripe.

use crate::cv::{gray_from_mat, mat_from_gray};
use crate::pipeline::edges::components::for_each_component;
use image::{GrayImage, RgbImage};
use opencv::core::{Mat, Size, Vector, BORDER_DEFAULT};
use opencv::imgproc;
use opencv::prelude::*;

/// An image as this stage reads it: luma, and the two colour-difference planes (offset
/// 128, as in YUYV) when the source has colour.
#[derive(Debug, Clone)]
pub struct ColourImage {
    /// Luma (BT.601 weights for RGB sources).
    pub luma: GrayImage,
    /// Blue-difference and red-difference planes at full resolution, when known.
    pub chroma: Option<(GrayImage, GrayImage)>,
}

impl ColourImage {
    /// From an RGB image (a file, a debug picture).
    pub fn from_rgb(rgb: &RgbImage) -> Self {
        let (w, h) = rgb.dimensions();
        let (mut y, mut cb, mut cr) = (
            GrayImage::new(w, h),
            GrayImage::new(w, h),
            GrayImage::new(w, h),
        );
        for (i, p) in rgb.pixels().enumerate() {
            let [r, g, b] = p.0.map(f32::from);
            let luma = 0.299 * r + 0.587 * g + 0.114 * b;
            let byte = |v: f32| v.round().clamp(0.0, 255.0) as u8;
            y.as_mut()[i] = byte(luma);
            cb.as_mut()[i] = byte(128.0 + 0.564 * (b - luma));
            cr.as_mut()[i] = byte(128.0 + 0.713 * (r - luma));
        }
        Self {
            luma: y,
            chroma: Some((cb, cr)),
        }
    }

    /// From luma alone (no colour tests).
    #[cfg(test)]
    pub fn from_luma(luma: GrayImage) -> Self {
        Self { luma, chroma: None }
    }
}

/// Settings of the stage. Pixel sizes are for a 480-row image and scale with the height.
#[derive(Debug, Clone, Copy)]
pub struct LineEdgeParams {
    /// Gaussian σ before the gradient and Canny (px).
    pub gradient_sigma_px: f64,
    /// Gaussian σ of the planes the stripe and its outsides are sampled from (px).
    pub sample_sigma_px: f64,
    /// Canny's high threshold is mean + this many σ of the gradient magnitude; low, half
    /// of it. Lower than the bird's-eye stage's: the stripe tests below, not the
    /// threshold, reject the carpet's texture.
    pub high_sigmas: f64,
    /// Widest stripe searched, as a share of the image height (a line close below the
    /// camera).
    pub max_width: f64,
    /// How far outside each edge the carpet is sampled (px).
    pub outside_px: f64,
    /// The stripe must be this much brighter than its brighter outside (luma units).
    pub min_contrast: f64,
    /// Stripes at least this wide (px) must also be less coloured than the outsides.
    pub min_colour_width_px: f64,
    /// ... by this ratio of chroma magnitudes.
    pub max_chroma_ratio: f64,
    /// Carpet: hue within this angle of the frame's carpet hue (degrees).
    pub carpet_hue_deg: f64,
    /// Carpet: chroma at least this share of the carpet's median chroma.
    pub carpet_min_chroma: f64,
    /// Components with fewer pixels go (px, at 480 rows).
    pub min_component_px: f64,
    /// Components shorter than [`Self::long_component_px`] must be this elongated (ratio
    /// of the principal axes' spreads).
    pub min_elongation: f64,
    /// Components at least this long along their major axis stay whatever their shape (px,
    /// at 480 rows): the centre circle's arcs.
    pub long_component_px: f64,
}

impl Default for LineEdgeParams {
    fn default() -> Self {
        Self {
            gradient_sigma_px: 1.5,
            sample_sigma_px: 1.0,
            high_sigmas: 0.5,
            max_width: 0.12,
            outside_px: 2.0,
            min_contrast: 8.0,
            min_colour_width_px: 6.0,
            max_chroma_ratio: 0.8,
            carpet_hue_deg: 35.0,
            carpet_min_chroma: 0.35,
            min_component_px: 20.0,
            min_elongation: 4.0,
            long_component_px: 120.0,
        }
    }
}

/// Canny edge pixels that did not count as line edges, by the first test they failed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LineEdgeRejections {
    /// No opposite edge within the widest stripe.
    pub no_partner: usize,
    /// Not carpet just outside one of the two edges.
    pub outside_not_carpet: usize,
    /// The stripe is not brighter than its outsides.
    pub not_brighter: usize,
    /// The stripe is as coloured as the carpet.
    pub not_white: usize,
    /// In a component with too few pixels.
    pub short_component: usize,
    /// In a short component that is not elongated (a ball's rim, a robot's part).
    pub round_component: usize,
}

/// The carpet colour the frame showed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Carpet {
    /// Hue angle of the carpet in the Cb-Cr plane (degrees, atan2(Cr−128, Cb−128)).
    pub hue_deg: f64,
    /// Median chroma magnitude of the carpet's pixels.
    pub chroma: f64,
}

/// The stage's result.
#[derive(Debug, Clone)]
pub struct LineEdges {
    /// 255 on line-edge pixels.
    pub image: GrayImage,
    /// All Canny edge pixels, for the debug picture.
    pub canny: GrayImage,
    /// Line-edge pixels kept.
    pub count: usize,
    /// What the tests took out.
    pub rejected: LineEdgeRejections,
    /// The carpet colour, when the image has colour and shows enough of it.
    pub carpet: Option<Carpet>,
}

/// A straight piece of field line found in the image (end points in px).
pub type ImageSegment = [[f64; 2]; 2];

/// Line edges of `image` (steps in the module doc).
pub fn line_edges(image: &ColourImage, params: &LineEdgeParams) -> opencv::Result<LineEdges> {
    let (w, h) = image.luma.dimensions();
    let scale = h as f64 / 480.0;
    let luma = mat_from_gray(&image.luma)?;
    let sample_luma = gray_from_mat(&blur(&luma, params.sample_sigma_px)?)?;
    let chroma = match &image.chroma {
        Some((cb, cr)) => Some(ChromaPlanes::new(cb, cr, params.sample_sigma_px)?),
        None => None,
    };
    let carpet = chroma.as_ref().and_then(|c| c.carpet(h));
    // Gradient and Canny on one smoothing, so directions and edges agree.
    let smooth = blur(&luma, params.gradient_sigma_px)?;
    let (mut dx, mut dy) = (Mat::default(), Mat::default());
    imgproc::spatial_gradient(&smooth, &mut dx, &mut dy, 3, BORDER_DEFAULT)?;
    let (gx, gy) = (dx.data_typed::<i16>()?, dy.data_typed::<i16>()?);
    let (mean, sigma) = magnitude_stats(gx, gy);
    let high = (mean + params.high_sigmas * sigma).max(1.0);
    let mut canny = Mat::default();
    imgproc::canny_derivative(&dx, &dy, &mut canny, 0.5 * high, high, true)?;
    let canny = gray_from_mat(&canny)?;

    let stripe = StripeTest {
        edges: canny.as_raw(),
        gx,
        gy,
        luma: &sample_luma,
        chroma: chroma.as_ref(),
        carpet,
        width: w as i64,
        height: h as i64,
        max_width: (params.max_width * h as f64).max(4.0) as i64,
        params,
    };
    let mut kept = GrayImage::new(w, h);
    let mut rejected = LineEdgeRejections::default();
    for (i, &e) in canny.as_raw().iter().enumerate() {
        if e == 0 {
            continue;
        }
        match stripe.partner(i) {
            Ok(j) => {
                kept.as_mut()[i] = 255;
                kept.as_mut()[j] = 255;
            }
            Err(reason) => reason.count(&mut rejected),
        }
    }
    keep_line_like_components(&mut kept, params, scale, &mut rejected);
    let count = kept.as_raw().iter().filter(|&&p| p > 0).count();
    Ok(LineEdges {
        image: kept,
        canny,
        count,
        rejected,
        carpet,
    })
}

/// Straight pieces of the line edges (probabilistic Hough), at least 5 % of the image
/// width long.
pub fn image_segments(edges: &LineEdges) -> opencv::Result<Vec<ImageSegment>> {
    let (w, h) = edges.image.dimensions();
    let min_length = 0.05 * w as f64;
    let mut found = Vector::<opencv::core::Vec4i>::new();
    imgproc::hough_lines_p(
        &mat_from_gray(&edges.image)?,
        &mut found,
        1.0,
        std::f64::consts::PI / 180.0,
        (0.04 * h as f64).max(10.0) as i32,
        min_length,
        3.0,
    )?;
    Ok(found
        .iter()
        .map(|s| [[s[0] as f64, s[1] as f64], [s[2] as f64, s[3] as f64]])
        .collect())
}

/// Debug picture: the frame dimmed, Canny edges that are not line edges red, line edges
/// cyan, straight pieces yellow.
pub fn draw_line_edges(frame: &RgbImage, edges: &LineEdges, segments: &[ImageSegment]) -> RgbImage {
    let mut out = frame.clone();
    for p in out.pixels_mut() {
        p.0 = p.0.map(|c| c / 2);
    }
    for (i, p) in out.pixels_mut().enumerate() {
        if edges.image.as_raw()[i] > 0 {
            p.0 = [0, 255, 255];
        } else if edges.canny.as_raw()[i] > 0 {
            p.0 = [160, 0, 0];
        }
    }
    for [a, b] in segments {
        let n = ((b[0] - a[0]).hypot(b[1] - a[1]).ceil() as usize).max(1);
        for k in 0..=n {
            let t = k as f64 / n as f64;
            let (x, y) = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]));
            if let Some(p) = out.get_pixel_mut_checked(x.round() as u32, y.round() as u32) {
                p.0 = [255, 230, 0];
            }
        }
    }
    out
}

fn blur(src: &Mat, sigma: f64) -> opencv::Result<Mat> {
    let mut out = Mat::default();
    let side = ((sigma * 3.0).ceil() as i32 * 2 + 1).max(3);
    imgproc::gaussian_blur(
        src,
        &mut out,
        Size::new(side, side),
        sigma,
        0.0,
        BORDER_DEFAULT,
    )?;
    Ok(out)
}

fn magnitude_stats(gx: &[i16], gy: &[i16]) -> (f64, f64) {
    let (mut n, mut sum, mut sum2) = (0.0f64, 0.0, 0.0);
    for (x, y) in gx.iter().zip(gy).step_by(3) {
        let m = (*x as f64).hypot(*y as f64);
        n += 1.0;
        sum += m;
        sum2 += m * m;
    }
    let mean = sum / n.max(1.0);
    (mean, (sum2 / n.max(1.0) - mean * mean).max(0.0).sqrt())
}

/// Smoothed Cb and Cr.
struct ChromaPlanes {
    cb: GrayImage,
    cr: GrayImage,
}

impl ChromaPlanes {
    fn new(cb: &GrayImage, cr: &GrayImage, sigma: f64) -> opencv::Result<Self> {
        Ok(Self {
            cb: gray_from_mat(&blur(&mat_from_gray(cb)?, sigma)?)?,
            cr: gray_from_mat(&blur(&mat_from_gray(cr)?, sigma)?)?,
        })
    }

    /// (hue rad, chroma magnitude) at pixel `i`.
    fn at(&self, i: usize) -> (f64, f64) {
        let u = self.cb.as_raw()[i] as f64 - 128.0;
        let v = self.cr.as_raw()[i] as f64 - 128.0;
        (v.atan2(u), u.hypot(v))
    }

    /// The dominant hue of coloured pixels in the lower two thirds of the image, where the
    /// field is whatever the camera looks at.
    fn carpet(&self, height: u32) -> Option<Carpet> {
        const BINS: usize = 72;
        let width = self.cb.width() as usize;
        let start = (height as usize / 3) * width;
        let mut hues = [0.0f64; BINS];
        let mut chromas = Vec::new();
        for i in (start..self.cb.as_raw().len()).step_by(2) {
            let (hue, chroma) = self.at(i);
            if chroma > 8.0 {
                let bin = ((hue + std::f64::consts::PI) / std::f64::consts::TAU * BINS as f64)
                    as usize
                    % BINS;
                hues[bin] += 1.0;
                chromas.push(chroma);
            }
        }
        if chromas.len() < 100 {
            return None;
        }
        let smoothed = |b: usize| hues[(b + BINS - 1) % BINS] + hues[b] + hues[(b + 1) % BINS];
        let peak = (0..BINS).max_by(|&a, &b| smoothed(a).total_cmp(&smoothed(b)))?;
        let hue = (peak as f64 + 0.5) / BINS as f64 * std::f64::consts::TAU - std::f64::consts::PI;
        let mid = chromas.len() / 2;
        let (_, median, _) = chromas.select_nth_unstable_by(mid, f64::total_cmp);
        Some(Carpet {
            hue_deg: hue.to_degrees(),
            chroma: *median,
        })
    }
}

/// Why an edge pixel is not a line edge.
enum Rejection {
    NoPartner,
    OutsideNotCarpet,
    NotBrighter,
    NotWhite,
}

impl Rejection {
    fn count(self, into: &mut LineEdgeRejections) {
        match self {
            Rejection::NoPartner => into.no_partner += 1,
            Rejection::OutsideNotCarpet => into.outside_not_carpet += 1,
            Rejection::NotBrighter => into.not_brighter += 1,
            Rejection::NotWhite => into.not_white += 1,
        }
    }
}

/// Tests 1-3 of the module doc for one edge pixel.
struct StripeTest<'a> {
    edges: &'a [u8],
    gx: &'a [i16],
    gy: &'a [i16],
    luma: &'a GrayImage,
    chroma: Option<&'a ChromaPlanes>,
    carpet: Option<Carpet>,
    width: i64,
    height: i64,
    max_width: i64,
    params: &'a LineEdgeParams,
}

impl StripeTest<'_> {
    fn index(&self, x: f64, y: f64) -> Option<usize> {
        let (xi, yi) = (x.round() as i64, y.round() as i64);
        (xi >= 0 && yi >= 0 && xi < self.width && yi < self.height)
            .then(|| (yi * self.width + xi) as usize)
    }

    fn normal(&self, i: usize) -> (f64, f64) {
        let (x, y) = (self.gx[i] as f64, self.gy[i] as f64);
        let m = x.hypot(y).max(1e-9);
        (x / m, y / m)
    }

    /// The line's other edge for edge pixel `i` (gradient toward the stripe), or why not.
    fn partner(&self, i: usize) -> Result<usize, Rejection> {
        let (px, py) = (
            (i as i64 % self.width) as f64,
            (i as i64 / self.width) as f64,
        );
        let n = self.normal(i);
        let at = |t: f64| self.index(px + t * n.0, py + t * n.1);
        let (mut width, mut partner) = (0.0, None);
        for t in 2..=self.max_width {
            if at(t as f64).is_none() {
                break;
            }
            // The other edge may pass a pixel beside the normal's path (texture, steep
            // rounding): look one pixel to either side of it too.
            let beside = [0.0, 1.0, -1.0]
                .map(|s| self.index(px + t as f64 * n.0 - s * n.1, py + t as f64 * n.1 + s * n.0));
            let opposite = beside.into_iter().flatten().find(|&j| {
                let m = self.normal(j);
                self.edges[j] > 0 && m.0 * n.0 + m.1 * n.1 < -0.7
            });
            if let Some(j) = opposite {
                (width, partner) = (t as f64, Some(j));
                break;
            }
        }
        let partner = partner.ok_or(Rejection::NoPartner)?;
        let out = self.params.outside_px;
        let outsides = [at(-out), at(width + out)];
        let [Some(a), Some(b)] = outsides else {
            return Err(Rejection::OutsideNotCarpet);
        };
        if !self.is_carpet(a) || !self.is_carpet(b) {
            return Err(Rejection::OutsideNotCarpet);
        }
        // The stripe's inside, from just past this edge to just before the other, summed
        // without collecting (this runs for every edge pixel that has a partner).
        let samples = (width as usize).saturating_sub(1).max(2);
        let inside =
            (0..samples).filter_map(|k| at(1.0 + k as f64 * (width - 2.0) / (samples - 1) as f64));
        let luma = |k: usize| self.luma.as_raw()[k] as f64;
        let chroma = |k: usize| self.chroma.map_or(0.0, |c| c.at(k).1);
        let (mut n, mut luma_sum, mut chroma_sum) = (0.0f64, 0.0, 0.0);
        for k in inside {
            (n, luma_sum, chroma_sum) = (n + 1.0, luma_sum + luma(k), chroma_sum + chroma(k));
        }
        let n = n.max(1.0);
        if luma_sum / n < luma(a).max(luma(b)) + self.params.min_contrast {
            return Err(Rejection::NotBrighter);
        }
        if self.chroma.is_some()
            && width >= self.params.min_colour_width_px
            && chroma_sum / n > self.params.max_chroma_ratio * 0.5 * (chroma(a) + chroma(b))
        {
            return Err(Rejection::NotWhite);
        }
        Ok(partner)
    }

    fn is_carpet(&self, i: usize) -> bool {
        match (self.chroma, self.carpet) {
            (Some(planes), Some(carpet)) => {
                let (hue, chroma) = planes.at(i);
                let off = (hue - carpet.hue_deg.to_radians() + std::f64::consts::PI)
                    .rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                off.abs().to_degrees() < self.params.carpet_hue_deg
                    && chroma > self.params.carpet_min_chroma * carpet.chroma
            }
            _ => true,
        }
    }
}

/// Test 4: keeps components that are long, or elongated (principal axes' ratio).
fn keep_line_like_components(
    kept: &mut GrayImage,
    params: &LineEdgeParams,
    scale: f64,
    rejected: &mut LineEdgeRejections,
) {
    let width = kept.width() as usize;
    let (mut short, mut round) = (Vec::new(), Vec::new());
    for_each_component(kept, |component| {
        let n = component.len() as f64;
        if n < params.min_component_px * scale {
            short.extend_from_slice(component);
            return;
        }
        let (mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &i in component {
            let (x, y) = ((i % width) as f64, (i / width) as f64);
            (sx, sy) = (sx + x, sy + y);
            (sxx, syy, sxy) = (sxx + x * x, syy + y * y, sxy + x * y);
        }
        let (mx, my) = (sx / n, sy / n);
        let (a, b, c) = (sxx / n - mx * mx, syy / n - my * my, sxy / n - mx * my);
        let root = ((a - b).powi(2) / 4.0 + c * c).sqrt();
        let (major, minor) = ((a + b) / 2.0 + root, ((a + b) / 2.0 - root).max(1e-3));
        // A long component stays whatever its shape (an arc of the centre circle); the
        // extent along the major axis, not the pixel count, so a ball's ring is not long.
        let extent = (12.0 * major).sqrt();
        if extent < params.long_component_px * scale
            && (major / minor).sqrt() < params.min_elongation
        {
            round.extend_from_slice(component);
        }
    });
    rejected.short_component = short.len();
    rejected.round_component = round.len();
    let px = kept.as_mut();
    short.iter().chain(&round).for_each(|&i| px[i] = 0);
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;

    /// Carpet green with a painted line 8 px wide, a white disc (a ball) and a wide white
    /// block standing on the carpet (a robot's body).
    fn scene() -> RgbImage {
        RgbImage::from_fn(320, 240, |x, y| {
            let (fx, fy) = (x as f64, y as f64);
            let texture = ((x * 7 + y * 13) % 11) as u8;
            let on_line = (fy - (60.0 + 0.3 * fx)).abs() < 4.0;
            let on_ball = (fx - 250.0).hypot(fy - 190.0) < 14.0;
            let on_robot = (40..110).contains(&x) && (150..230).contains(&y);
            if on_line || on_ball || on_robot {
                Rgb([225 + texture / 2, 228, 222])
            } else {
                Rgb([40 + texture, 120 + texture, 50])
            }
        })
    }

    #[test]
    fn keeps_the_painted_line_and_rejects_ball_and_block() {
        let frame = ColourImage::from_rgb(&scene());
        let edges = line_edges(&frame, &LineEdgeParams::default()).unwrap();
        let carpet = edges.carpet.expect("carpet hue found");
        assert!((-170.0..-100.0).contains(&carpet.hue_deg), "{carpet:?}");
        let (mut on_line, mut elsewhere) = (0, 0);
        for (x, y, p) in edges.image.enumerate_pixels() {
            if p.0[0] > 0 {
                let off = (y as f64 - (60.0 + 0.3 * x as f64)).abs();
                if (2.0..6.5).contains(&off) {
                    on_line += 1;
                } else {
                    elsewhere += 1;
                }
            }
        }
        // Both sides of the 320 px line, less the ends.
        assert!(
            on_line > 450,
            "{on_line} px on the line, {:?}",
            edges.rejected
        );
        assert_eq!(elsewhere, 0, "{:?}", edges.rejected);
        let segments = image_segments(&edges).unwrap();
        assert!(!segments.is_empty());
        for [a, b] in segments {
            let slope = (b[1] - a[1]) / (b[0] - a[0]);
            assert!((slope - 0.3).abs() < 0.03, "segment {a:?}-{b:?}");
        }
    }

    #[test]
    fn without_colour_a_bright_stripe_still_counts() {
        let rgb = scene();
        let luma = ColourImage::from_rgb(&rgb).luma;
        let edges = line_edges(&ColourImage::from_luma(luma), &LineEdgeParams::default()).unwrap();
        assert!(edges.carpet.is_none());
        assert!(edges.count > 450, "{:?}", edges.rejected);
    }
}
