//! Debug pictures of the stages, one PNG per stage per view, like the thesis figures. Costs
//! nothing unless asked: stages draw only when the sink is enabled.

use image::RgbImage;
use std::path::{Path, PathBuf};

/// Where stage pictures go.
pub trait DebugSink {
    /// Whether anybody looks: stages skip drawing when not.
    fn enabled(&self) -> bool {
        false
    }
    /// Keeps the picture of one stage of one view (`stage` like "2-edges").
    fn save(&mut self, _view: usize, _stage: &str, _image: &RgbImage) {}
}

/// Discards everything.
#[derive(Debug, Default)]
pub struct NoDebug;
impl DebugSink for NoDebug {}

/// Writes `view{N}-{stage}.png` files into a folder.
#[derive(Debug)]
pub struct DebugDir {
    dir: PathBuf,
    /// Pictures that could not be written, with why (reported, never fatal).
    pub failures: Vec<String>,
}

impl DebugDir {
    /// A sink into `dir`, created if missing.
    pub fn new(dir: &Path) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            failures: Vec::new(),
        })
    }
}

impl DebugSink for DebugDir {
    fn enabled(&self) -> bool {
        true
    }
    fn save(&mut self, view: usize, stage: &str, image: &RgbImage) {
        let path = self.dir.join(format!("view{view}-{stage}.png"));
        if let Err(e) = image.save(&path) {
            self.failures.push(format!("{}: {e}", path.display()));
        }
    }
}

/// Grey to colour, for drawing over a frame.
pub fn to_rgb(gray: &image::GrayImage) -> RgbImage {
    RgbImage::from_fn(gray.width(), gray.height(), |x, y| {
        let v = gray.get_pixel(x, y).0[0];
        image::Rgb([v, v, v])
    })
}

/// Draws a straight segment (no anti-aliasing), clipped to the picture.
pub fn draw_segment(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), colour: [u8; 3]) {
    let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).clamp(1, 20_000);
    for i in 0..=steps {
        let t = i as f64 / steps as f64;
        let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
        draw_dot(img, (x, y), 0, colour);
    }
}

/// Draws a filled square dot of half-size `r` px.
pub fn draw_dot(img: &mut RgbImage, p: (f64, f64), r: i64, colour: [u8; 3]) {
    let (cx, cy) = (p.0.round() as i64, p.1.round() as i64);
    for y in cy - r..=cy + r {
        for x in cx - r..=cx + r {
            if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
                img.put_pixel(x as u32, y as u32, image::Rgb(colour));
            }
        }
    }
}
