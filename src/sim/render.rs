//! Ray-cast rendering of a field seen by a camera: each pixel's ray meets the ground, the
//! paint decides its brightness. Supersampled so that thin far lines get the partial
//! coverage a real sensor gives them.

use crate::field::FieldModel;
use crate::geometry::{CameraView, Pixel};
use image::GrayImage;

/// Brightness of the scene's materials (0-255 luma).
#[derive(Debug, Clone, Copy)]
pub struct Materials {
    /// Green carpet.
    pub carpet: f64,
    /// White paint.
    pub paint: f64,
    /// Whatever is beyond the carpet or above the horizon.
    pub background: f64,
}

impl Default for Materials {
    fn default() -> Self {
        Self {
            carpet: 85.0,
            paint: 205.0,
            background: 120.0,
        }
    }
}

/// Samples per pixel side (the renderer averages `SUPERSAMPLE²` rays per pixel).
pub const SUPERSAMPLE: usize = 3;

/// Renders the field as the camera sees it, without any sensor effects.
pub fn render_field(model: &FieldModel, view: &CameraView, materials: &Materials) -> GrayImage {
    let (w, h) = (view.intrinsics.width, view.intrinsics.height);
    let mut image = GrayImage::new(w, h);
    let n = SUPERSAMPLE as f64;
    for y in 0..h {
        for x in 0..w {
            let mut sum = 0.0;
            for sy in 0..SUPERSAMPLE {
                for sx in 0..SUPERSAMPLE {
                    let px = Pixel::new(
                        x as f64 + (sx as f64 + 0.5) / n - 0.5,
                        y as f64 + (sy as f64 + 0.5) / n - 0.5,
                    );
                    sum += match view.ground_point(&px, 1e6) {
                        Some(g) if model.is_painted(&g) => materials.paint,
                        Some(g) if model.on_carpet(&g) => materials.carpet,
                        _ => materials.background,
                    };
                }
            }
            image.put_pixel(x, y, image::Luma([(sum / (n * n)).round() as u8]));
        }
    }
    image
}
