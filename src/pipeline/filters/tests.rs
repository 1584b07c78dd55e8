//! Each filter step on a constructed case: one painted bar, hand-made lines around it.

use super::*;
use crate::pipeline::edges::{detect_edges, EdgeParams};
use crate::pipeline::voronoi::{edge_field, FieldParams};
use image::{GrayImage, Luma};
use std::f64::consts::FRAC_PI_2;

/// Ground size of one pixel in these images (mm).
const MM_PER_PX: f64 = 10.0;

/// A 5 px wide horizontal bar of paint on carpet, its edge field, and the rows of its top
/// and bottom edges.
fn bar() -> (EdgeField, f64, f64) {
    let img = GrayImage::from_fn(300, 120, |x, y| {
        Luma([if (20..280).contains(&x) && (50..55).contains(&y) {
            205
        } else {
            85
        }])
    });
    let valid = GrayImage::from_pixel(300, 120, Luma([255]));
    let edges = detect_edges(&img, &valid, MM_PER_PX, &EdgeParams::default()).unwrap();
    let rows: Vec<u32> = (0..120)
        .filter(|&y| edges.image.get_pixel(150, y).0[0] > 0)
        .collect();
    let (top, bottom) = (rows[0] as f64, rows[rows.len() - 1] as f64);
    assert!(bottom - top >= 3.0, "edge rows {rows:?}");
    (edge_field(&edges, &FieldParams::default()), top, bottom)
}

/// The horizontal line y = `y`.
fn row(y: f64) -> PolarLine {
    PolarLine {
        rho: y,
        theta: FRAC_PI_2,
    }
}

fn run(field: &EdgeField, lines: &[PolarLine]) -> FilterOutcome {
    filter_lines(field, lines, MM_PER_PX, &FilterParams::default())
}

/// Why the line nearest to `l` went, or `None` when it was kept.
fn fate(out: &FilterOutcome, l: &PolarLine) -> Option<LineRejection> {
    let same = |x: &PolarLine| (x.rho - l.rho).abs() < 1e-9 && (x.theta - l.theta).abs() < 1e-9;
    out.rejected
        .iter()
        .find(|(d, _)| same(&d.polar))
        .map(|(_, why)| *why)
}

/// Catches step 1 letting a line through that runs beside an edge, not on it.
#[test]
fn step_1_removes_a_line_three_pixels_beside_the_edge() {
    let (field, top, _) = bar();
    let beside = row(top - 2.7);
    let out = run(&field, &[row(top), beside]);
    assert_eq!(
        fate(&out, &beside),
        Some(LineRejection::FarFromEdges),
        "{out:?}"
    );
    assert_eq!(out.kept.len(), 1);
}

/// Catches eq. 4.1 inverted or skipped: a line 1 px off an edge that a perfect line holds is
/// that line's shadow.
#[test]
fn step_2_removes_the_shadow_of_a_perfect_line() {
    let (field, top, _) = bar();
    let shadow = row(top - 1.0);
    let out = run(&field, &[row(top), shadow]);
    assert_eq!(
        fate(&out, &shadow),
        Some(LineRejection::ShadowOfBetterLine),
        "{out:?}"
    );
    assert_eq!(out.kept.len(), 1);
}

/// Catches step 3 missing the thesis' diagonal: a line from one edge of the bar to the other
/// is near both on average, so only the shared-piece test removes it.
#[test]
fn step_3_removes_a_diagonal_from_one_edge_to_the_other() {
    let (field, top, bottom) = bar();
    let a = nalgebra::Point2::new(30.0, top);
    let b = nalgebra::Point2::new(270.0, bottom);
    let diagonal = PolarLine::through(&a, &b);
    let out = run(&field, &[row(top), row(bottom), diagonal]);
    assert_eq!(
        fate(&out, &diagonal),
        Some(LineRejection::CrossesTwoEdges),
        "{out:?}"
    );
    assert_eq!(out.kept.len(), 2, "{:?}", out.kept);
}

/// Catches step 4 leaving two lines on one edge, or averaging them off it: two lines
/// straddling the edge by 0.6 px become one line on the edge.
#[test]
fn step_4_merges_two_lines_on_one_edge_into_one_on_the_edge() {
    let (field, top, _) = bar();
    let (above, below) = (row(top - 0.6), row(top + 0.6));
    let out = run(&field, &[above, below]);
    assert_eq!(
        fate(&out, &above),
        Some(LineRejection::MergedIntoGroup),
        "{out:?}"
    );
    assert_eq!(fate(&out, &below), Some(LineRejection::MergedIntoGroup));
    assert_eq!(out.kept.len(), 1);
    let kept = out.kept[0].polar;
    assert!(kept.angle_to(&row(top)).to_degrees() < 0.1, "{kept:?}");
    assert!(
        (kept.signed_distance(&nalgebra::Point2::new(150.0, top))).abs() < 0.1,
        "{kept:?}"
    );
}

/// Catches step 5 keeping lines off both field directions (or dropping perpendicular ones).
#[test]
fn step_5_keeps_perpendicular_lines_and_removes_a_slanted_one() {
    // A T of two bars plus a bar slanted by 25°.
    let slant = 25f64.to_radians();
    let img = GrayImage::from_fn(300, 300, |x, y| {
        let (x, y) = (x as f64, y as f64);
        let horizontal = (20.0..280.0).contains(&x) && (50.0..55.0).contains(&y);
        let vertical = (150.0..155.0).contains(&x) && (55.0..280.0).contains(&y);
        let (u, v) = (x - 60.0, y - 120.0);
        let (along, across) = (
            u * slant.cos() + v * slant.sin(),
            -u * slant.sin() + v * slant.cos(),
        );
        let slanted = (0.0..140.0).contains(&along) && (0.0..6.0).contains(&across);
        Luma([if horizontal || vertical || slanted {
            205
        } else {
            85
        }])
    });
    let valid = GrayImage::from_pixel(300, 300, Luma([255]));
    let edges = detect_edges(&img, &valid, MM_PER_PX, &EdgeParams::default()).unwrap();
    let field = edge_field(&edges, &FieldParams::default());
    let lines =
        crate::pipeline::hough::hough_lines(&edges, MM_PER_PX, &Default::default()).unwrap();
    let out = run(&field, &lines);
    let off = |l: &DetectedLine| (l.polar.theta - FRAC_PI_2 - slant).abs().to_degrees() < 3.0;
    assert!(out.kept.iter().all(|l| !off(l)), "{:?}", out.kept);
    assert!(out
        .rejected
        .iter()
        .any(|(l, why)| off(l) && *why == LineRejection::OffPrincipalDirection));
    assert_eq!(
        out.kept.len(),
        4,
        "two edges per bar of the T: {:?}",
        out.kept
    );
    assert!(
        out.principal_rad
            .unwrap()
            .to_degrees()
            .min(90.0 - out.principal_rad.unwrap().to_degrees())
            < 1.0
    );
}
