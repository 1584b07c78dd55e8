//! Luma from YUYV (YUV 4:2:2, bytes `Y0 U Y1 V`): the Y bytes are every second byte. The
//! calibration only sees grey, so chroma is dropped here, and the 180° turn of the
//! upside-down upper camera happens in the same pass (reversing rows and the bytes within
//! them), so that the frame is copied out of the driver's buffer exactly once.

use image::GrayImage;

/// A YUYV buffer shorter than its format says (a truncated or corrupted driver buffer).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("YUYV buffer holds {got} bytes, the format needs {need}")]
pub struct ShortBuffer {
    /// Bytes in the buffer.
    pub got: usize,
    /// Bytes the format needs: `stride * (height - 1) + 2 * width`.
    pub need: usize,
}

/// The Y plane of a `width`×`height` YUYV image whose rows start `stride` bytes apart (the
/// driver's `bytesperline`; 0 or less than `2 * width` means packed rows), turned by 180°
/// when `rotate_180`.
pub fn luma_from_yuyv(
    yuyv: &[u8],
    width: u32,
    height: u32,
    stride: usize,
    rotate_180: bool,
) -> Result<GrayImage, ShortBuffer> {
    let (w, h) = (width as usize, height as usize);
    let row_bytes = 2 * w;
    let stride = stride.max(row_bytes);
    let need = match h {
        0 => 0,
        _ => stride * (h - 1) + row_bytes,
    };
    if yuyv.len() < need {
        return Err(ShortBuffer {
            got: yuyv.len(),
            need,
        });
    }
    let mut luma = GrayImage::new(width, height);
    if w == 0 {
        return Ok(luma);
    }
    let source_row = |r: usize| &yuyv[r * stride..r * stride + row_bytes];
    for (r, out) in luma.chunks_exact_mut(w).enumerate() {
        if rotate_180 {
            let ys = source_row(h - 1 - r).iter().step_by(2).rev();
            out.iter_mut().zip(ys).for_each(|(o, y)| *o = *y);
        } else {
            let ys = source_row(r).iter().step_by(2);
            out.iter_mut().zip(ys).for_each(|(o, y)| *o = *y);
        }
    }
    Ok(luma)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2×2 image, Y values 10, 11 / 20, 21, chroma 128, rows padded to 6 bytes.
    const PADDED: [u8; 12] = [10, 128, 11, 128, 0xee, 0xee, 20, 128, 21, 128, 0xee, 0xee];

    #[test]
    fn stride_padding_is_skipped() {
        let luma = luma_from_yuyv(&PADDED, 2, 2, 6, false).unwrap();
        assert_eq!(luma.as_raw(), &[10, 11, 20, 21]);
        let turned = luma_from_yuyv(&PADDED, 2, 2, 6, true).unwrap();
        assert_eq!(turned.as_raw(), &[21, 20, 11, 10]);
    }

    #[test]
    fn last_row_needs_no_padding() {
        let luma = luma_from_yuyv(&PADDED[..10], 2, 2, 6, false).unwrap();
        assert_eq!(luma.as_raw(), &[10, 11, 20, 21]);
    }

    #[test]
    fn short_buffer_is_refused_with_sizes() {
        let error = luma_from_yuyv(&PADDED[..9], 2, 2, 6, true).unwrap_err();
        assert_eq!(error, ShortBuffer { got: 9, need: 10 });
    }
}
