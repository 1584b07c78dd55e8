//! The distance transform of the alignment's orientation masks: the two-pass 3×3 chamfer
//! that OpenCV's `distanceTransform(DIST_L2, 3)` runs (weights 0.955 and 1.3693, 16-bit
//! fixed point), written out here so that the four masks share one pass over the grid and
//! skip OpenCV's per-call setup; results are the same to the bit.

/// Fixed-point shift of the chamfer weights (OpenCV's `DIST_SHIFT`).
const SHIFT: u32 = 16;
/// Horizontal and vertical step (OpenCV's L2 weight for a 3×3 mask).
const HV: u32 = (0.955 * (1u32 << SHIFT) as f64 + 0.5) as u32;
/// Diagonal step.
const DIAG: u32 = (1.3693 * (1u32 << SHIFT) as f64 + 0.5) as u32;
/// Distance outside the grid and before any edge is reached.
const FAR: u32 = i32::MAX as u32;

/// Distance (cells) from each cell to the nearest zero cell of `mask` (row-major,
/// `width` × `height`); far beyond every edge the value is large, not infinite.
pub(super) fn distance_transform(mask: &[u8], width: usize, height: usize) -> Vec<f32> {
    // A working grid with a one-cell border of FAR all round. Each pass first takes the
    // three neighbours of the row already done (independent per cell, so it vectorises),
    // then the one neighbour along the row, in order.
    let stride = width + 2;
    let mut t = vec![FAR; stride * (height + 2)];
    let mut near = vec![FAR; width];
    for y in 0..height {
        let row = (y + 1) * stride + 1;
        let (done, rest) = t.split_at_mut(row);
        let up = &done[row - stride - 1..row - stride + width + 1];
        for (x, n) in near.iter_mut().enumerate() {
            let a = up[x].saturating_add(DIAG);
            let b = up[x + 1].saturating_add(HV);
            let c = up[x + 2].saturating_add(DIAG);
            *n = a.min(b).min(c);
        }
        let cells = &mut rest[..width];
        let mask_row = &mask[y * width..(y + 1) * width];
        let mut left = FAR;
        for x in 0..width {
            let v = if mask_row[x] == 0 {
                0
            } else {
                near[x].min(left.saturating_add(HV))
            };
            cells[x] = v;
            left = v;
        }
    }
    let scale = 1.0 / (1u32 << SHIFT) as f32;
    let mut out = vec![0.0f32; width * height];
    for y in (0..height).rev() {
        let row = (y + 1) * stride + 1;
        let (head, below) = t.split_at_mut(row + stride - 1);
        let down = &below[..width + 2];
        for (x, n) in near.iter_mut().enumerate() {
            let a = down[x + 2].saturating_add(DIAG);
            let b = down[x + 1].saturating_add(HV);
            let c = down[x].saturating_add(DIAG);
            *n = a.min(b).min(c);
        }
        let cells = &mut head[row..row + width];
        let out_row = &mut out[y * width..(y + 1) * width];
        let mut right = FAR;
        for x in (0..width).rev() {
            let mut v = cells[x];
            if v > HV {
                v = v.min(near[x]).min(right.saturating_add(HV));
                cells[x] = v;
            }
            out_row[x] = v as f32 * scale;
            right = v;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Mat, CV_32F};
    use opencv::prelude::*;

    /// Same distances as OpenCV's transform on a mask of scattered and clustered zeros.
    #[test]
    fn matches_opencv_distance_transform() {
        let (w, h) = (53usize, 37usize);
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as u32
        };
        let mut mask = vec![255u8; w * h];
        for _ in 0..40 {
            let i = next() as usize % (w * h);
            mask[i] = 0;
        }
        for x in 5..30 {
            mask[20 * w + x] = 0;
        }
        let ours = distance_transform(&mask, w, h);
        let src = Mat::new_rows_cols_with_data(h as i32, w as i32, &mask).unwrap();
        let mut dst = Mat::default();
        opencv::imgproc::distance_transform(&src, &mut dst, opencv::imgproc::DIST_L2, 3, CV_32F)
            .unwrap();
        let theirs = dst.data_typed::<f32>().unwrap();
        for (i, (a, b)) in ours.iter().zip(theirs).enumerate() {
            assert!((a - b).abs() < 1e-4, "cell {i}: ours {a}, OpenCV {b}");
        }
    }
}
