//! Reading a view's image: PNG or JPEG, at the camera's resolution, turned to luma.

use super::ImageProblem;
use crate::geometry::Intrinsics;
use image::GrayImage;
use std::path::Path;

/// Reads an image file as luma (colour images are converted with Rec. 709 weights) and checks
/// that it has the intrinsics' resolution.
pub fn load_luma(path: &Path, intrinsics: &Intrinsics) -> Result<GrayImage, ImageProblem> {
    let bytes = std::fs::read(path).map_err(|cause| match cause.kind() {
        std::io::ErrorKind::NotFound => ImageProblem::NotFound {
            looked_in: std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf()),
        },
        _ => ImageProblem::Unreadable {
            path: path.to_path_buf(),
            cause,
        },
    })?;
    let decoded = image::load_from_memory(&bytes).map_err(|e| ImageProblem::Corrupt {
        cause: one_line(&e.to_string()),
    })?;
    let (width, height) = (decoded.width(), decoded.height());
    if (width, height) != (intrinsics.width, intrinsics.height) {
        return Err(ImageProblem::WrongSize {
            width,
            height,
            expected_width: intrinsics.width,
            expected_height: intrinsics.height,
        });
    }
    Ok(decoded.to_luma8())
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
