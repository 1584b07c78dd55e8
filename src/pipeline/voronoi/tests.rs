//! Tests of the voronoi stage.
use super::*;
use crate::pipeline::edges::{detect_edges, EdgeParams};
use image::{GrayImage, Luma};

fn bar() -> (Edges, EdgeField) {
    let img = GrayImage::from_fn(300, 120, |x, y| {
        Luma([if (20..280).contains(&x) && (50..55).contains(&y) {
            205
        } else {
            85
        }])
    });
    let valid = GrayImage::from_pixel(300, 120, Luma([255]));
    let edges = detect_edges(&img, &valid, 10.0, &EdgeParams::default()).unwrap();
    let field = edge_field(&edges, &FieldParams::default());
    (edges, field)
}

/// Catches the bounded stamping disagreeing with the definition: within the reach, each
/// pixel's distance is the exact distance to the nearest edge pixel (brute force).
#[test]
fn distances_match_brute_force_within_the_reach() {
    let (edges, field) = bar();
    let (w, h) = edges.image.dimensions();
    let on: Vec<(f64, f64)> = (0..w * h)
        .filter(|i| edges.image.as_raw()[*i as usize] > 0)
        .map(|i| ((i % w) as f64, (i / w) as f64))
        .collect();
    for y in (0..h).step_by(3) {
        for x in (0..w).step_by(3) {
            let p = Point2::new(x as f64, y as f64);
            let exact = on
                .iter()
                .map(|(ex, ey)| (p.x - ex).hypot(p.y - ey))
                .fold(f64::INFINITY, f64::min)
                .min(FieldParams::default().reach_px as f64);
            assert!((field.distance_at(&p) - exact).abs() < 1e-5, "at {p:?}");
        }
    }
}

/// Catches labels by connected component (the thesis' literal reading): the two edges of
/// one painted line join round its ends, but must be different pieces for step 3.
#[test]
fn the_two_edges_of_one_line_are_different_pieces() {
    let (edges, field) = bar();
    let rows: Vec<u32> = (0..120)
        .filter(|&y| edges.image.get_pixel(150, y).0[0] > 0)
        .collect();
    let top = field.piece_at(&Point2::new(150.0, rows[0] as f64));
    let bottom = field.piece_at(&Point2::new(150.0, *rows.last().unwrap() as f64));
    assert!(
        top != 0 && bottom != 0 && top != bottom,
        "{rows:?}: {top} {bottom}"
    );
    // Along one edge the piece does not change.
    assert!((30..270).all(|x| field.piece_at(&Point2::new(x as f64, rows[0] as f64)) == top));
}

/// Catches truncation that runs past the paint or is not shortened by the mask radius:
/// the segment on the bar's edge ends within 1.5 px of the edge's ends.
#[test]
fn truncation_ends_where_the_edge_ends() {
    let (edges, field) = bar();
    let y = (0..120)
        .find(|&y| edges.image.get_pixel(150, y).0[0] > 0)
        .unwrap();
    let xs: Vec<u32> = (0..300)
        .filter(|&x| edges.image.get_pixel(x, y).0[0] > 0)
        .collect();
    let line = PolarLine {
        rho: y as f64,
        theta: std::f64::consts::FRAC_PI_2,
    };
    let [a, b] = field.truncate(&line).unwrap();
    let (lo, hi) = (a.x.min(b.x), a.x.max(b.x));
    let (first, last) = (xs[0] as f64, *xs.last().unwrap() as f64);
    assert!(
        (lo - first).abs() <= 1.5 && (hi - last).abs() <= 1.5,
        "{lo}-{hi} vs {first}-{last}"
    );
    assert!(field.mean_distance(&[a, b]) < 0.1);
}

/// The fast rounding of pixel lookups agrees with `f64::round` and the bounds, halves and
/// negative coordinates included.
#[test]
fn pixel_rounding_matches_round() {
    for k in -40..=80 {
        let v = k as f64 * 0.25 - 3.0;
        let r = v.round();
        let expected = (0.0..10.0).contains(&r).then_some(r as usize);
        assert_eq!(round_index(v, 10), expected, "v = {v}");
    }
    assert_eq!(round_index(f64::NAN, 10), None);
}

/// The capped line-to-line distance is the plain mean wherever it is at most the cap, and
/// infinite beyond it, so comparisons with the cap come out as with the full mean.
#[test]
fn the_capped_line_distance_is_the_mean_up_to_the_cap() {
    use nalgebra::Point2;
    // From a segment at a 2 px offset rising to 6 px: distances 2..6, mean 4.
    let from = [Point2::new(0.0, 2.0), Point2::new(40.0, 6.0)];
    let to = [Point2::new(-10.0, 0.0), Point2::new(50.0, 0.0)];
    let mean = super::line_to_line_upto_px(&from, &to, 1.0, 100.0);
    assert!((mean - 4.0).abs() < 0.01, "{mean}");
    assert_eq!(super::line_to_line_upto_px(&from, &to, 1.0, mean), mean);
    assert_eq!(
        super::line_to_line_upto_px(&from, &to, 1.0, 3.9),
        f64::INFINITY
    );
}
