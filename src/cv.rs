//! The few conversions between the `image` crate's buffers (our frames and debug pictures)
//! and OpenCV's `Mat` (the stages' working images).

use image::GrayImage;
use opencv::core::{Mat, MatTraitConst, CV_8UC1};
use opencv::prelude::*;

/// A `Mat` copy of a grey image.
pub fn mat_from_gray(image: &GrayImage) -> opencv::Result<Mat> {
    let borrowed =
        Mat::new_rows_cols_with_data(image.height() as i32, image.width() as i32, image.as_raw())?;
    borrowed.try_clone()
}

/// A grey image copy of an 8-bit single-channel `Mat`.
pub fn gray_from_mat(mat: &Mat) -> opencv::Result<GrayImage> {
    if mat.typ() != CV_8UC1 {
        return Err(opencv::Error::new(
            opencv::core::StsBadArg,
            "expected an 8-bit single-channel image",
        ));
    }
    let mat = if mat.is_continuous() {
        mat.clone()
    } else {
        mat.try_clone()?
    };
    let bytes = mat.data_bytes()?.to_vec();
    Ok(
        GrayImage::from_raw(mat.cols() as u32, mat.rows() as u32, bytes)
            .expect("Mat size matches its data"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gray_round_trips_through_mat() {
        let img = GrayImage::from_fn(7, 5, |x, y| image::Luma([(x * 10 + y) as u8]));
        let back = gray_from_mat(&mat_from_gray(&img).unwrap()).unwrap();
        assert_eq!(img, back);
    }
}
