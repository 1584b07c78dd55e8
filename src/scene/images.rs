//! Reading a view's image: PNG or JPEG, at the camera's resolution, turned to luma.
//!
//! The header's size is checked before anything is decoded (a 400 KB PNG can declare
//! 20000 × 20000 px, 1.2 GB to decode), and a JPEG must end in its end-of-image marker: the
//! decoder fills a cut-off file's missing rows silently, and a half frame calibrates wrong.

use super::ImageProblem;
use crate::files::read_regular;
use crate::geometry::Intrinsics;
use image::{DynamicImage, GrayImage, ImageFormat, ImageReader};
use std::io::Cursor;
use std::path::Path;

/// Largest image file read (bytes): a 1280 × 960 frame is at most 3.7 MB as a PNG.
pub const MAX_IMAGE_BYTES: u64 = 64 << 20;

/// Largest side of an image decoded without a `[camera]` size to hold it to (px).
pub const MAX_IMAGE_SIDE: u32 = 4096;

/// Reads an image file as luma (colour images are converted with Rec. 709 weights) and checks
/// that it has the intrinsics' resolution.
pub fn load_luma(path: &Path, intrinsics: &Intrinsics) -> Result<GrayImage, ImageProblem> {
    let expected = (intrinsics.width, intrinsics.height);
    load_image(path, Some(expected)).map(|image| image.to_luma8())
}

/// Reads a PNG or JPEG file whole: of size `expected` when given, else of at most
/// [`MAX_IMAGE_SIDE`] px a side; the size is judged from the header, before decoding.
pub fn load_image(path: &Path, expected: Option<(u32, u32)>) -> Result<DynamicImage, ImageProblem> {
    let bytes = read_regular(path, MAX_IMAGE_BYTES).map_err(ImageProblem::File)?;
    decode_image(&bytes, expected)
}

/// Decodes a whole PNG or JPEG file's bytes as [`load_image`] does (public for the fuzz
/// target: the decoder is where a crafted file would do harm).
pub fn decode_image(
    bytes: &[u8],
    expected: Option<(u32, u32)>,
) -> Result<DynamicImage, ImageProblem> {
    let corrupt = |e: &dyn std::fmt::Display| ImageProblem::Corrupt {
        cause: one_line(&e.to_string()),
    };
    let reader = || {
        ImageReader::new(Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| corrupt(&e))
    };
    let format = reader()?.format();
    if !matches!(format, Some(ImageFormat::Png | ImageFormat::Jpeg)) {
        return Err(ImageProblem::Corrupt {
            cause: "neither PNG nor JPEG".into(),
        });
    }
    let (width, height) = reader()?.into_dimensions().map_err(|e| corrupt(&e))?;
    match expected {
        Some((expected_width, expected_height))
            if (width, height) != (expected_width, expected_height) =>
        {
            return Err(ImageProblem::WrongSize {
                width,
                height,
                expected_width,
                expected_height,
            })
        }
        None if width > MAX_IMAGE_SIDE || height > MAX_IMAGE_SIDE => {
            return Err(ImageProblem::TooLarge {
                width,
                height,
                max: MAX_IMAGE_SIDE,
            })
        }
        _ => {}
    }
    if format == Some(ImageFormat::Jpeg) && !bytes.ends_with(&[0xFF, 0xD9]) {
        return Err(ImageProblem::Truncated);
    }
    let mut reader = reader()?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(width);
    limits.max_image_height = Some(height);
    reader.limits(limits);
    reader.decode().map_err(|e| corrupt(&e))
}

/// A message on one line: line breaks become "; ".
pub(crate) fn one_line(message: &str) -> String {
    message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}
