//! Edge pieces: edge pixels grouped by connectivity and gradient direction (see the
//! [`super`] module doc for why components alone do not do).

use crate::pipeline::edges::Edges;

/// Region growing over edge pixels: the piece label (1-based, 0 off edges) of each pixel.
pub(super) fn split_pieces(edges: &Edges, max_turn: f32) -> (Vec<u32>, usize) {
    let (w, h) = (edges.image.width() as i64, edges.image.height() as i64);
    let on = edges.image.as_raw();
    let dir = &edges.gradient_rad;
    let mut label = vec![0u32; on.len()];
    let mut next = 0u32;
    let mut stack = Vec::new();
    for seed in 0..on.len() {
        if on[seed] == 0 || label[seed] != 0 {
            continue;
        }
        next += 1;
        label[seed] = next;
        stack.push(seed);
        while let Some(i) = stack.pop() {
            let (x, y) = (i as i64 % w, i as i64 / w);
            for (ox, oy) in NEIGHBOURS {
                let (nx, ny) = (x + ox, y + oy);
                if nx < 0 || ny < 0 || nx >= w || ny >= h {
                    continue;
                }
                let j = (ny * w + nx) as usize;
                if on[j] > 0 && label[j] == 0 && turn(dir[seed], dir[j]) <= max_turn {
                    label[j] = next;
                    stack.push(j);
                }
            }
        }
    }
    (label, next as usize)
}

const NEIGHBOURS: [(i64, i64); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

/// Absolute difference of two directions (rad, [0, π]).
fn turn(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(std::f32::consts::TAU);
    d.min(std::f32::consts::TAU - d)
}
