//! Removal of short connected edge components (thesis §4.1, first cleaning step).

use image::GrayImage;

/// Zeroes 8-connected components with fewer than `min_px` pixels; returns how many went.
/// A flood fill over edge pixels only: edges are about 1 % of the view.
pub(super) fn remove_small_components(edges: &mut GrayImage, min_px: usize) -> usize {
    let (w, h) = (edges.width() as i64, edges.height() as i64);
    let px = edges.as_mut();
    let mut seen = vec![false; px.len()];
    let (mut stack, mut component) = (Vec::new(), Vec::new());
    let mut removed = 0;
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
        if component.len() < min_px {
            component.iter().for_each(|&i| px[i] = 0);
            removed += component.len();
        }
    }
    removed
}
