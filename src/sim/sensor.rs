//! What the lens and the sensor do to the scene's brightness: Gaussian optics blur,
//! vignetting, exposure gain, noise that grows a little with brightness, 8-bit quantisation.

use super::options::RenderOptions;
use super::rng::Rng;
use image::GrayImage;

/// Mixed into the frame seed for the noise stream, so it differs from the texture streams.
const NOISE_STREAM: u64 = 0x5E45_0A15_E000_0001;

/// Turns scene brightness (row-major, `width`×`height`) into an 8-bit frame.
pub fn expose(
    mut radiance: Vec<f32>,
    width: usize,
    height: usize,
    options: &RenderOptions,
    seed: u64,
) -> GrayImage {
    // 1. Motion blur of a moving head, then the optics blur.
    if options.motion_blur_px > 0.0 {
        radiance = motion_blur(
            &radiance,
            width,
            height,
            options.motion_blur_px,
            options.motion_blur_deg,
        );
    }
    if options.blur_sigma_px > 0.0 {
        radiance = gaussian_blur(&radiance, width, height, options.blur_sigma_px);
    }
    // 2. Vignetting (quadratic fall-off to the corners) and exposure gain.
    let (cx, cy) = ((width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0);
    let corner2 = cx * cx + cy * cy;
    let mut rng = Rng::new(seed ^ NOISE_STREAM);
    let mut spare: Option<f64> = None;
    let mut pixels = Vec::with_capacity(width * height);
    for y in 0..height {
        for x in 0..width {
            let r2 = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)) / corner2;
            let gain = options.exposure_gain * (1.0 - options.vignetting_fraction * r2);
            let mut v = radiance[y * width + x] as f64 * gain;
            // 3. Sensor noise, σ scaled by sqrt(0.5 + v/255) so mid-grey gets the nominal σ.
            if options.noise_sigma_luma > 0.0 {
                let sigma = options.noise_sigma_luma * (0.5 + v.max(0.0) / 255.0).sqrt();
                let z = spare.take().unwrap_or_else(|| {
                    let (a, b) = normal_pair(&mut rng);
                    spare = Some(b);
                    a
                });
                v += sigma * z;
            }
            // 4. Quantisation.
            pixels.push(v.round().clamp(0.0, 255.0) as u8);
        }
    }
    // Infallible: the buffer has exactly width × height bytes.
    GrayImage::from_raw(width as u32, height as u32, pixels).expect("buffer matches the frame size")
}

/// Two independent standard normals from one Box-Muller step (half the logarithms).
fn normal_pair(rng: &mut Rng) -> (f64, f64) {
    let u1 = rng.unit().max(1e-300);
    let (s, c) = (std::f64::consts::TAU * rng.unit()).sin_cos();
    let radius = (-2.0 * u1.ln()).sqrt();
    (radius * c, radius * s)
}

/// The mean along a straight track of `length_px` centred on each pixel, in direction
/// `angle_deg`: what a sensor integrates while the image slides during the exposure.
/// Bilinear samples one pixel apart, clamped borders.
pub fn motion_blur(
    src: &[f32],
    width: usize,
    height: usize,
    length_px: f64,
    angle_deg: f64,
) -> Vec<f32> {
    let steps = length_px.ceil().max(1.0) as usize;
    let (s, c) = angle_deg.to_radians().sin_cos();
    let offsets: Vec<(f64, f64)> = (0..=steps)
        .map(|k| {
            let t = (k as f64 / steps as f64 - 0.5) * length_px;
            (t * c, t * s)
        })
        .collect();
    let at = |x: f64, y: f64| {
        let (x, y) = (
            x.clamp(0.0, width as f64 - 1.0),
            y.clamp(0.0, height as f64 - 1.0),
        );
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(width - 1), (y0 + 1).min(height - 1));
        let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
        let row = |y: usize| src[y * width + x0] * (1.0 - fx) + src[y * width + x1] * fx;
        row(y0) * (1.0 - fy) + row(y1) * fy
    };
    let mut out = vec![0.0f32; src.len()];
    for y in 0..height {
        for x in 0..width {
            let sum: f32 = offsets
                .iter()
                .map(|(dx, dy)| at(x as f64 + dx, y as f64 + dy))
                .sum();
            out[y * width + x] = sum / offsets.len() as f32;
        }
    }
    out
}

/// Separable Gaussian blur with clamped borders.
pub fn gaussian_blur(src: &[f32], width: usize, height: usize, sigma_px: f64) -> Vec<f32> {
    let radius = (3.0 * sigma_px).ceil() as isize;
    let mut kernel: Vec<f32> = (-radius..=radius)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma_px * sigma_px)).exp() as f32)
        .collect();
    let total: f32 = kernel.iter().sum();
    kernel.iter_mut().for_each(|k| *k /= total);
    let clamp = |i: isize, n: usize| i.clamp(0, n as isize - 1) as usize;
    let mut tmp = vec![0.0f32; src.len()];
    for y in 0..height {
        let row = &src[y * width..(y + 1) * width];
        for x in 0..width {
            let mut acc = 0.0;
            for (k, weight) in kernel.iter().enumerate() {
                acc += weight * row[clamp(x as isize + k as isize - radius, width)];
            }
            tmp[y * width + x] = acc;
        }
    }
    let mut out = vec![0.0f32; src.len()];
    for y in 0..height {
        for (k, weight) in kernel.iter().enumerate() {
            let sy = clamp(y as isize + k as isize - radius, height);
            let (src_row, dst_row) = (
                &tmp[sy * width..(sy + 1) * width],
                &mut out[y * width..(y + 1) * width],
            );
            for (d, s) in dst_row.iter_mut().zip(src_row) {
                *d += weight * s;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blur_keeps_mean_and_softens_a_step() {
        let (w, h) = (32, 8);
        let src: Vec<f32> = (0..w * h)
            .map(|i| if i % w < 16 { 0.0 } else { 100.0 })
            .collect();
        let out = gaussian_blur(&src, w, h, 1.0);
        let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
        assert!((mean(&src) - mean(&out)).abs() < 1e-3);
        // The step stays centred between columns 15 and 16.
        assert!(
            (out[15] + out[16] - 100.0).abs() < 1e-3,
            "{} {}",
            out[15],
            out[16]
        );
        assert!(out[15] > 10.0 && out[16] < 90.0);
    }

    #[test]
    fn motion_blur_smears_along_its_direction_only() {
        let (w, h) = (40, 40);
        // A vertical step at column 20 and a horizontal one at row 20.
        let src: Vec<f32> = (0..w * h)
            .map(|i| if i % w >= 20 { 100.0 } else { 0.0 } + if i / w >= 20 { 50.0 } else { 0.0 })
            .collect();
        let out = motion_blur(&src, w, h, 6.0, 0.0);
        let px = |v: &[f32], x: usize, y: usize| v[y * w + x];
        // Horizontal motion: the vertical step spreads over ±3 columns ...
        assert!(
            (px(&out, 18, 5) - 100.0 * 2.0 / 7.0).abs() < 1e-3,
            "{}",
            px(&out, 18, 5)
        );
        assert_eq!(px(&out, 16, 5), 0.0);
        // ... the horizontal step not at all.
        assert_eq!(px(&out, 5, 19), 0.0);
        assert_eq!(px(&out, 5, 20), 50.0);
    }
}
