//! Connected components of edge pixels: removal of short ones (thesis §4.1, first cleaning
//! step) and a visitor for stages that judge components by their shape.

use image::GrayImage;

/// Calls `visit` with the pixel indices (row-major) of every 8-connected component of
/// non-zero pixels. A flood fill over edge pixels only: edges are about 1 % of an image.
pub(crate) fn for_each_component(edges: &GrayImage, mut visit: impl FnMut(&[usize])) {
    let (w, h) = (edges.width() as i64, edges.height() as i64);
    let px = edges.as_raw();
    let mut seen = vec![false; px.len()];
    let (mut stack, mut component) = (Vec::new(), Vec::new());
    for seed in 0..px.len() {
        if px[seed] == 0 || seen[seed] {
            continue;
        }
        seen[seed] = true;
        stack.push(seed);
        component.clear();
        while let Some(i) = stack.pop() {
            component.push(i);
            let (x, y) = (i as i64 % w, i as i64 / w);
            for (nx, ny) in (y - 1..=y + 1).flat_map(|ny| (x - 1..=x + 1).map(move |nx| (nx, ny))) {
                if nx >= 0 && ny >= 0 && nx < w && ny < h {
                    let j = (ny * w + nx) as usize;
                    if px[j] > 0 && !seen[j] {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
        visit(&component);
    }
}

/// Zeroes 8-connected components with fewer than `min_px` pixels; returns how many went.
pub(super) fn remove_small_components(edges: &mut GrayImage, min_px: usize) -> usize {
    let mut small = Vec::new();
    for_each_component(edges, |component| {
        if component.len() < min_px {
            small.extend_from_slice(component);
        }
    });
    let px = edges.as_mut();
    small.iter().for_each(|&i| px[i] = 0);
    small.len()
}
