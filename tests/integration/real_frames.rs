//! The line-edge stage on real robot frames (`../shared/data/real-frames/`, not in the
//! repository): precision against the four hand-made line masks, and hand-checked
//! expectations on the others (which lines are found, that balls, robots, legs and goal
//! posts give no line edges). Skips with a printed reason where the folder is absent.
//!
//! `NAO_CAMCAL_REAL_FRAMES_OUT=DIR` also writes each frame's debug overlay there.

use image::{GrayImage, RgbImage};
use nao_camcal::pipeline::line_edges::{
    draw_line_edges, image_segments, line_edges, ColourImage, LineEdgeParams, LineEdges,
};
use std::path::{Path, PathBuf};

/// An edge pixel counts as on a line when a mask pixel lies within this distance: the edge
/// sits on the mask's border, and the masks were drawn by hand.
const TOLERANCE_PX: i64 = 3;

fn folder() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/real-frames");
    if dir.join("README.md").is_file() {
        Some(dir)
    } else {
        println!(
            "skipped: {} is absent (the real frames are not in the repository)",
            dir.display()
        );
        None
    }
}

fn detect(dir: &Path, name: &str) -> (RgbImage, LineEdges) {
    let rgb = image::open(dir.join(name))
        .unwrap_or_else(|e| panic!("{name}: {e}"))
        .to_rgb8();
    let edges = line_edges(&ColourImage::from_rgb(&rgb), &LineEdgeParams::default()).unwrap();
    if let Ok(out) = std::env::var("NAO_CAMCAL_REAL_FRAMES_OUT") {
        let segments = image_segments(&edges).unwrap();
        let picture = draw_line_edges(&rgb, &edges, &segments);
        std::fs::create_dir_all(&out).unwrap();
        picture
            .save(Path::new(&out).join(format!("{name}.line-edges.png")))
            .unwrap();
    }
    (rgb, edges)
}

/// The line pixels of a mask: YOEO's class images (1 = line) or TORSO-21's grey line masks.
fn line_mask(dir: &Path, mask: &str) -> GrayImage {
    let img = image::open(dir.join("masks").join(mask)).unwrap().to_rgb8();
    let line = |v: u8| {
        if mask.ends_with("_seg.png") {
            v == 1
        } else {
            v == 127
        }
    };
    GrayImage::from_fn(img.width(), img.height(), |x, y| {
        image::Luma([if line(img.get_pixel(x, y).0[0]) {
            255
        } else {
            0
        }])
    })
}

/// (edge pixels within the tolerance of a mask line pixel, all edge pixels).
fn hits(edges: &GrayImage, mask: &GrayImage) -> (usize, usize) {
    let (w, h) = (mask.width() as i64, mask.height() as i64);
    let near = |x: i64, y: i64| {
        (-TOLERANCE_PX..=TOLERANCE_PX).any(|dy| {
            (-TOLERANCE_PX..=TOLERANCE_PX).any(|dx| {
                let (u, v) = (x + dx, y + dy);
                dx * dx + dy * dy <= TOLERANCE_PX * TOLERANCE_PX
                    && u >= 0
                    && v >= 0
                    && u < w
                    && v < h
                    && mask.get_pixel(u as u32, v as u32).0[0] > 0
            })
        })
    };
    let (mut on, mut all) = (0, 0);
    for (x, y, p) in edges.enumerate_pixels() {
        if p.0[0] > 0 {
            all += 1;
            if near(x as i64, y as i64) {
                on += 1;
            }
        }
    }
    (on, all)
}

/// Mask pixels with a non-mask 4-neighbour: where line edges should be.
fn mask_border(mask: &GrayImage) -> GrayImage {
    let (w, h) = mask.dimensions();
    let on = |x: i64, y: i64| {
        x >= 0
            && y >= 0
            && x < w as i64
            && y < h as i64
            && mask.get_pixel(x as u32, y as u32).0[0] > 0
    };
    GrayImage::from_fn(w, h, |x, y| {
        let (x, y) = (x as i64, y as i64);
        let border = on(x, y) && !(on(x - 1, y) && on(x + 1, y) && on(x, y - 1) && on(x, y + 1));
        image::Luma([if border { 255 } else { 0 }])
    })
}

const MASKED: [(&str, &str); 4] = [
    (
        "yoeo_nao_138-16_02_2018__12_01_43_0417_upper.png",
        "yoeo_nao_138-16_02_2018__12_01_43_0417_upper_seg.png",
    ),
    ("yoeo_hl_1028-img00671.png", "yoeo_hl_1028-img00671_seg.png"),
    (
        "torso21_segmentation_1_1.png",
        "torso21_segmentation_1_0_linemask.png",
    ),
    (
        "torso21_segmentation_2_1.png",
        "torso21_segmentation_2_0_linemask.png",
    ),
];

#[test]
fn line_edges_are_on_the_masked_lines() {
    let Some(dir) = folder() else { return };
    let (mut on, mut all) = (0, 0);
    for (frame, mask) in MASKED {
        let (_, edges) = detect(&dir, frame);
        let mask = line_mask(&dir, mask);
        let (o, a) = hits(&edges.image, &mask);
        let (found, border) = hits(&mask_border(&mask), &edges.image);
        println!(
            "{frame}: {o} of {a} line-edge px on the mask ({:.1} %), {:.1} % of the mask's border found, carpet {:?}, rejected {:?}",
            100.0 * o as f64 / a.max(1) as f64,
            100.0 * found as f64 / border.max(1) as f64,
            edges.carpet,
            edges.rejected
        );
        assert!(a >= 150, "{frame}: only {a} line-edge px found");
        (on, all) = (on + o, all + a);
    }
    let precision = on as f64 / all as f64;
    println!("all masked frames: precision {:.1} %", 100.0 * precision);
    assert!(precision >= 0.90, "precision {precision:.3} below 0.90");
}

/// What a person saw in a frame without a mask: painted lines (two points on each, px)
/// and clutter (boxes: x0, y0, x1, y1) where no line may be found.
struct Expectation {
    frame: &'static str,
    lines: &'static [(&'static str, [f64; 4])],
    clutter: &'static [(&'static str, [f64; 4])],
}

const EXPECTATIONS: [Expectation; 9] = [
    Expectation {
        frame: "htwk_ChinaTest2015GAB03B_AnyBallTest3_00049806_U.png",
        lines: &[("halfway line", [150.0, 92.0, 250.0, 85.0])],
        clutter: &[("ball", [0.0, 195.0, 45.0, 240.0])],
    },
    Expectation {
        frame: "htwk_ChinaTest2015GAB03B_AnyBallTest3_00051659_U.png",
        lines: &[("halfway line", [20.0, 195.0, 165.0, 173.0])],
        clutter: &[
            ("ball", [255.0, 230.0, 305.0, 275.0]),
            ("goal", [5.0, 50.0, 170.0, 135.0]),
        ],
    },
    Expectation {
        frame: "htwk_ChinaTest2015GAB03B_AnyBallTest3_00070111_U.png",
        lines: &[("side line", [160.0, 200.0, 460.0, 217.0])],
        clutter: &[
            ("ball", [520.0, 275.0, 565.0, 315.0]),
            ("goal", [360.0, 100.0, 490.0, 175.0]),
        ],
    },
    Expectation {
        frame: "yoeo_hl_frame2146.jpg",
        lines: &[("goal line", [150.0, 250.0, 245.0, 208.0])],
        clutter: &[
            ("goal post", [180.0, 0.0, 260.0, 195.0]),
            ("robot", [405.0, 60.0, 465.0, 165.0]),
            ("ball", [466.0, 124.0, 492.0, 146.0]),
        ],
    },
    Expectation {
        frame: "yoeo_hl_frame2150.jpg",
        lines: &[("goal line", [130.0, 280.0, 370.0, 184.0])],
        clutter: &[
            ("goal post", [205.0, 0.0, 245.0, 225.0]),
            ("robot", [385.0, 95.0, 440.0, 200.0]),
            ("ball", [444.0, 157.0, 467.0, 181.0]),
            ("legs", [465.0, 0.0, 545.0, 135.0]),
        ],
    },
    Expectation {
        frame: "yoeo_hl_frame6554.jpg",
        lines: &[
            ("goal line", [10.0, 247.0, 350.0, 143.0]),
            ("goal-area line", [90.0, 260.0, 460.0, 130.0]),
        ],
        clutter: &[
            ("goal post", [130.0, 0.0, 180.0, 195.0]),
            ("robot", [575.0, 120.0, 625.0, 212.0]),
            ("ball", [610.0, 188.0, 640.0, 216.0]),
        ],
    },
    Expectation {
        frame: "yoeo_hl_montreal-game02_aa_000001.png",
        lines: &[("goal-area line", [310.0, 257.0, 700.0, 372.0])],
        clutter: &[
            ("ball", [298.0, 313.0, 340.0, 352.0]),
            ("robot", [86.0, 183.0, 137.0, 322.0]),
            ("robot at the goal", [528.0, 193.0, 570.0, 282.0]),
            ("goal post", [700.0, 0.0, 735.0, 285.0]),
        ],
    },
    Expectation {
        frame: "yoeo_hl_montreal-game02_ad_000165.png",
        lines: &[("goal line", [455.0, 90.0, 735.0, 190.0])],
        clutter: &[
            ("ball", [381.0, 121.0, 417.0, 157.0]),
            ("robot", [198.0, 0.0, 264.0, 195.0]),
            ("robot at the goal", [570.0, 38.0, 617.0, 150.0]),
        ],
    },
    Expectation {
        frame: "torso21_viz_627-frame0089.jpg",
        lines: &[
            ("penalty-area line", [20.0, 268.0, 600.0, 238.0]),
            ("goal line", [20.0, 222.0, 590.0, 193.0]),
        ],
        clutter: &[("ball", [522.0, 258.0, 620.0, 362.0])],
    },
];

/// Share of points along `line` with a line-edge pixel within 6 px.
fn coverage(edges: &GrayImage, [x0, y0, x1, y1]: [f64; 4]) -> f64 {
    let n = 50;
    let on = (0..=n)
        .filter(|&k| {
            let t = k as f64 / n as f64;
            let (x, y) = ((x0 + t * (x1 - x0)) as i64, (y0 + t * (y1 - y0)) as i64);
            (-6..=6i64).any(|dy| {
                (-6..=6i64).any(|dx| {
                    edges
                        .get_pixel_checked((x + dx) as u32, (y + dy) as u32)
                        .is_some_and(|p| p.0[0] > 0)
                })
            })
        })
        .count();
    on as f64 / (n + 1) as f64
}

#[test]
fn lines_are_found_and_clutter_yields_none() {
    let Some(dir) = folder() else { return };
    let mut failures = Vec::new();
    for e in &EXPECTATIONS {
        let (_, edges) = detect(&dir, e.frame);
        let segments = image_segments(&edges).unwrap();
        for (what, line) in e.lines {
            let c = coverage(&edges.image, *line);
            println!("{}: {what}: {:.0} % of it found", e.frame, 100.0 * c);
            if c < 0.5 {
                failures.push(format!(
                    "{}: {what} found along {:.0} %",
                    e.frame,
                    100.0 * c
                ));
            }
        }
        for (what, [x0, y0, x1, y1]) in e.clutter {
            let inside = |p: &[f64; 2]| p[0] >= *x0 && p[0] <= *x1 && p[1] >= *y0 && p[1] <= *y1;
            let hit: Vec<_> = segments
                .iter()
                .filter(|[a, b]| inside(&[(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0]))
                .collect();
            let px = edges
                .image
                .enumerate_pixels()
                .filter(|(x, y, p)| p.0[0] > 0 && inside(&[*x as f64, *y as f64]))
                .count();
            println!(
                "{}: {what}: {} segments, {px} line-edge px",
                e.frame,
                hit.len()
            );
            if !hit.is_empty() {
                failures.push(format!("{}: the {what} yields a line {:?}", e.frame, hit));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
