//! Tests of the edges stage.
use super::*;
use crate::pipeline::detected::distance_to_segment;
use crate::pipeline::scenes;
use image::Luma;

/// Largest L2 Sobel 3×3 magnitude of an 8-bit image.
const MAX_GRADIENT: f64 = 4.0 * 255.0 * std::f64::consts::SQRT_2;

/// Share of edge pixels within `tol_px` of a truth edge piece.
fn share_on_truth(s: &scenes::Scene, e: &Edges, tol_px: f64) -> f64 {
    let (w, _) = e.image.dimensions();
    let on: Vec<_> = (0..e.image.as_raw().len())
        .filter(|&i| e.image.as_raw()[i] > 0)
        .map(|i| nalgebra::Point2::new((i % w as usize) as f64, (i / w as usize) as f64))
        .collect();
    let near = on.iter().filter(|p| {
        s.truth
            .iter()
            .flat_map(|t| &t.pieces)
            .any(|seg| distance_to_segment(p, seg) <= tol_px)
    });
    near.count() as f64 / on.len() as f64
}

/// Catches thresholds on the wrong scale or inverted, and edges off the paint: on every
/// realistic view, 0 < low < high < the gradient's range, and at least 90 % of the edge
/// pixels lie within 2 px of a model edge (the rest are the penalty mark's rim).
#[test]
fn auto_thresholds_are_sensible_and_edges_lie_on_the_model_edges() {
    for statistic in [
        ThresholdStatistic::GradientMagnitude,
        ThresholdStatistic::Intensity,
    ] {
        for (label, preset, pose) in scenes::views() {
            let s = scenes::scene(preset, pose, pose);
            let b = &s.birds_eye;
            let params = EdgeParams {
                statistic,
                ..EdgeParams::default()
            };
            let e = detect_edges(&b.image, &b.valid, b.mm_per_px, &params).unwrap();
            let t = e.thresholds;
            assert!(
                0.0 < t.low && t.low < t.high && t.high < MAX_GRADIENT,
                "{label}: {t:?}"
            );
            let share = share_on_truth(&s, &e, 2.0);
            assert!(
                share >= 0.9,
                "{label} {statistic:?}: {share:.2} of edges on the model"
            );
            assert!(
                e.removed.border_px > 0,
                "{label}: the warp's border made no edges?"
            );
        }
    }
}

/// Catches the warp's step to black becoming an edge: no edge pixel lies within the
/// border of the valid region.
#[test]
fn no_edge_lies_on_the_border_of_the_valid_region() {
    let s = scenes::own_goal();
    let b = &s.birds_eye;
    let p = EdgeParams::default();
    let e = detect_edges(&b.image, &b.valid, b.mm_per_px, &p).unwrap();
    let inner = erode(&b.valid, p.border_px);
    let stray = e
        .image
        .as_raw()
        .iter()
        .zip(inner.as_raw())
        .filter(|(e, m)| **e > 0 && **m == 0)
        .count();
    assert_eq!(stray, 0);
}

/// Catches the two cleaning filters doing nothing: a speck of paint (short component)
/// and a dark patch (edges with no paint near) go, the long bar's edges stay.
#[test]
fn specks_and_edges_without_paint_are_removed_and_counted() {
    let img = GrayImage::from_fn(300, 120, |x, y| {
        let bar = (20..280).contains(&x) && (50..55).contains(&y);
        let speck = (40..43).contains(&x) && (20..23).contains(&y);
        let dark = (200..260).contains(&x) && (80..110).contains(&y);
        Luma([match (bar || speck, dark) {
            (true, _) => 205,
            (_, true) => 30,
            _ => 85,
        }])
    });
    let valid = GrayImage::from_pixel(300, 120, Luma([255]));
    let e = detect_edges(&img, &valid, 10.0, &EdgeParams::default()).unwrap();
    assert!(e.removed.short_component_px > 0, "{:?}", e.removed);
    assert!(e.removed.without_paint_px > 0, "{:?}", e.removed);
    let at = |x, y| e.image.get_pixel(x, y).0[0] > 0;
    assert!((15..30).all(|y| !at(41, y)), "the speck left edges");
    assert!((75..115).all(|y| !at(230, y)), "the dark patch left edges");
    assert!((45..60).any(|y| at(150, y)), "the bar lost its edges");
}

/// The border erosion must equal OpenCV's erosion by a square with a zero border, on a
/// mask with holes, ragged edges and a region touching the image border.
#[test]
fn erosion_matches_opencv() {
    use opencv::core::{Point, Scalar, Size, BORDER_CONSTANT};
    let mask = GrayImage::from_fn(61, 43, |x, y| {
        let inside = (x + 2 * y) % 17 != 0 && (x * y) % 23 != 5 && x < 55 && y > 2;
        Luma([if inside { 255 } else { 0 }])
    });
    for r in [1u32, 3] {
        let ours = erode(&mask, r);
        let side = 2 * r as i32 + 1;
        let kernel = opencv::imgproc::get_structuring_element(
            opencv::imgproc::MORPH_RECT,
            Size::new(side, side),
            Point::new(-1, -1),
        )
        .unwrap();
        let mut out = opencv::core::Mat::default();
        opencv::imgproc::erode(
            &crate::cv::mat_from_gray(&mask).unwrap(),
            &mut out,
            &kernel,
            Point::new(-1, -1),
            1,
            BORDER_CONSTANT,
            Scalar::all(0.0),
        )
        .unwrap();
        assert_eq!(ours, crate::cv::gray_from_mat(&out).unwrap(), "radius {r}");
    }
}

/// The whole-frame shortcut of `erode` gives what the two passes give.
#[test]
fn a_whole_frame_erodes_as_the_passes_would() {
    let (w, h, r) = (40, 30, 3);
    let full = GrayImage::from_pixel(w, h, Luma([255]));
    let fast = erode(&full, r);
    assert_eq!(fast, erode_by_passes(&full, r as usize));
    assert_eq!(fast.get_pixel(r, r).0[0], 255);
    assert_eq!(fast.get_pixel(r - 1, 10).0[0], 0);
    assert_eq!(fast.get_pixel(w - 1 - r, h - 1 - r).0[0], 255);
    assert_eq!(fast.get_pixel(w - r, 10).0[0], 0);
}

/// Catches the noise floor doing nothing, or taking the lines with the noise: on a dark,
/// noisy carpet (a dark hall) with a faint stripe across it, thresholds from the gradient's
/// mean and σ alone leave edges all over the carpet; with the high threshold at 5σ of the
/// noise (the default) the carpet is nearly clean and the stripe keeps both
/// its edges.
#[test]
fn a_noise_floor_keeps_a_dark_halls_carpet_clean_and_its_faint_stripe() {
    let mut rng = crate::sim::Rng::new(7);
    let (w, h) = (320u32, 240u32);
    let stripe = |y: u32| (118..124).contains(&y);
    let img = GrayImage::from_fn(w, h, |_, y| {
        let base = if stripe(y) { 70.0 } else { 35.0 };
        Luma([(base + 9.0 * rng.normal()).clamp(0.0, 255.0) as u8])
    });
    let valid = GrayImage::from_pixel(w, h, Luma([255]));
    let carpet_share = |noise_sigmas: f64| {
        let params = EdgeParams {
            min_component_mm: 20.0,
            min_paint_px: 0,
            high_sigmas: 0.3,
            noise_sigmas,
            ..EdgeParams::default()
        };
        let e = detect_edges(&img, &valid, 1.0, &params).unwrap();
        let on = |x, y| e.image.get_pixel(x, y).0[0] > 0;
        let carpet = (0..h)
            .filter(|&y| !(112..130).contains(&y))
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| on(x, y))
            .count() as f64
            / (w * (h - 18)) as f64;
        let columns_with_both_edges = (10..w - 10)
            .filter(|&x| (114..121).any(|y| on(x, y)) && (121..128).any(|y| on(x, y)))
            .count() as f64
            / (w - 20) as f64;
        (carpet, columns_with_both_edges)
    };
    let (noisy, _) = carpet_share(0.0);
    let (clean, stripe_kept) = carpet_share(5.0);
    assert!(
        noisy > 0.05,
        "without the floor only {noisy:.3} of the carpet is edge"
    );
    assert!(
        clean < 0.005,
        "with the floor {clean:.4} of the carpet is edge"
    );
    assert!(
        stripe_kept > 0.9,
        "the stripe kept both edges at {stripe_kept:.2} of columns"
    );
}
