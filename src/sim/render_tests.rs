//! The renderer against the truth it was given: paint where the model projects it, occlusion
//! by depth, distortion, determinism.

use super::*;
use crate::field::{FieldDimensions, FieldModel};
use crate::geometry::{CameraView, Intrinsics, Pixel, Point, PoseRecord, World};
use crate::sim::options::LightBands;
use nalgebra::Vector3;

fn model(preset: &str) -> FieldModel {
    FieldModel::new(FieldDimensions::preset(preset).unwrap())
}

/// 1.5 m before the halfway line at the field's middle, looking along x at it (320×240).
fn halfway_view() -> CameraView {
    let pose = PoseRecord {
        x_mm: -1500.0,
        y_mm: 0.0,
        z_mm: 500.0,
        yaw_deg: 0.0,
        pitch_deg: 18.0,
        roll_deg: 0.0,
    };
    CameraView::new(Intrinsics::nao_v6_upper(320, 240), pose.to_isometry())
}

fn penalty_view(width: u32, distortion: [f64; 5]) -> CameraView {
    let pose = PoseRecord {
        x_mm: -2600.0,
        y_mm: 600.0,
        z_mm: 480.0,
        yaw_deg: 160.0,
        pitch_deg: 18.0,
        roll_deg: 0.0,
    };
    let intrinsics = Intrinsics {
        distortion,
        ..Intrinsics::nao_v6_upper(width, width * 3 / 4)
    };
    CameraView::new(intrinsics, pose.to_isometry())
}

fn busy_props() -> Props {
    Props {
        goals: true,
        room: true,
        robots: vec![RobotProp {
            x_mm: -3300.0,
            y_mm: 200.0,
            heading_deg: 20.0,
        }],
        balls: vec![BallProp {
            x_mm: -3100.0,
            y_mm: 900.0,
            spin_deg: 10.0,
        }],
        boards: vec![BoardProp {
            from_mm: [-5400.0, -2000.0],
            to_mm: [-5400.0, 2000.0],
            bottom_mm: 0.0,
            top_mm: 900.0,
            luma: 230.0,
            lettering: true,
        }],
        people: vec![PersonProp {
            x_mm: -3600.0,
            y_mm: -700.0,
            heading_deg: 90.0,
            luma: 50.0,
        }],
    }
}

/// Classifies every pixel from the model alone and checks the frame agrees: pixels whose
/// corners and centre are all on paint read paint, pixels whose footprint is farther from
/// paint than its own size read carpet. Returns (paint pixels, carpet pixels) checked.
fn check_against_model(
    m: &FieldModel,
    view: &CameraView,
    frame: &image::GrayImage,
) -> (usize, usize) {
    let index = super::paint::PaintIndex::new(m);
    let (mut paint, mut carpet) = (0, 0);
    for y in 0..frame.height() {
        for x in 0..frame.width() {
            let probes = [
                (-0.5, -0.5),
                (0.5, -0.5),
                (-0.5, 0.5),
                (0.5, 0.5),
                (0.0, 0.0),
            ];
            let grounds: Option<Vec<_>> = probes
                .iter()
                .map(|(dx, dy)| view.ground_point(&Pixel::new(x as f64 + dx, y as f64 + dy), 1e5))
                .collect();
            let Some(g) = grounds else { continue };
            if !g.iter().all(|p| m.on_carpet(p)) {
                continue;
            }
            let size = (0..4)
                .flat_map(|i| (0..4).map(move |j| (i, j)))
                .map(|(i, j)| (g[i] - g[j]).norm())
                .fold(0.0, f64::max);
            let value = frame.get_pixel(x, y).0[0];
            if g.iter().all(|p| m.is_painted(p)) {
                assert!(value >= 180, "pixel ({x},{y}) on paint reads {value}");
                paint += 1;
            } else if g.iter().all(|p| index.distance_mm(p) > size + 1.0) {
                assert_eq!(value, 85, "pixel ({x},{y}) on carpet reads {value}");
                carpet += 1;
            }
        }
    }
    (paint, carpet)
}

/// Catches paint drawn in the wrong place, a supersampling decision that misses paint, and a
/// camera frame or sign error between the renderer and `CameraView::project`.
#[test]
fn paint_and_carpet_appear_where_the_model_projects_them() {
    let m = model("spl2020");
    let view = penalty_view(320, [0.0; 5]);
    let frame = render_field(&m, &view, &Materials::default());
    let (paint, carpet) = check_against_model(&m, &view, &frame);
    assert!(
        paint > 300 && carpet > 20_000,
        "{paint} paint, {carpet} carpet pixels"
    );
    // The goal area's front line centre projects onto bright pixels, 200 mm beside it is carpet.
    let on = view
        .project(&Point::<World>::new(-3900.0, 1000.0, 0.0))
        .unwrap();
    let off = view
        .project(&Point::<World>::new(-3700.0, 1000.0, 0.0))
        .unwrap();
    let at = |p: Pixel| frame.get_pixel(p.x.round() as u32, p.y.round() as u32).0[0];
    assert!(
        at(on) > 190 && at(off) == 85,
        "on {} off {}",
        at(on),
        at(off)
    );
}

/// Catches distortion applied with the wrong sign or not at all: the frame must agree with
/// the distorted model, and the distortion must move the lines by several pixels.
#[test]
fn distortion_moves_lines_where_the_lens_model_says() {
    let m = model("spl2020");
    let distorted = penalty_view(320, [-0.1, 0.02, 0.001, -0.001, 0.0]);
    let pinhole = penalty_view(320, [0.0; 5]);
    let frame = render_field(&m, &distorted, &Materials::default());
    let (paint, carpet) = check_against_model(&m, &distorted, &frame);
    assert!(
        paint > 300 && carpet > 20_000,
        "{paint} paint, {carpet} carpet pixels"
    );
    // A ground point near the lower left image corner moves inward by several pixels.
    let near_corner = Pixel::new(10.0, 230.0);
    let g = pinhole.ground_point(&near_corner, 1e5).unwrap();
    let moved = distorted
        .project(&Point::<World>::new(g.x, g.y, 0.0))
        .unwrap();
    assert!(
        moved.x > near_corner.x + 3.0 && moved.y < near_corner.y - 2.0,
        "barrel distortion moved {near_corner:?} to {moved:?}"
    );
}

/// Catches occluders drawn without depth: the post in front hides the goal line behind it,
/// and a line in front of a robot stays visible.
#[test]
fn a_goal_post_hides_the_goal_line_behind_it() {
    let m = model("spl2020");
    let materials = Materials {
        carpet: 40.0,
        paint: 250.0,
        background: 120.0,
    };
    let options = RenderOptions::clean(materials);
    // Camera behind the goal line beside the net, looking past the post at (4575, 800) at
    // the goal line point (4500, 518) behind it.
    let centre = Vector3::new(5000.0, 2400.0, 500.0);
    let target = Point::<World>::new(4500.0, 518.0, 0.0);
    let look = target.inner.coords - centre;
    let yaw = look.y.atan2(look.x).to_degrees();
    let pitch = (-look.z).atan2(look.xy().norm()).to_degrees();
    let pose = PoseRecord {
        x_mm: centre.x,
        y_mm: centre.y,
        z_mm: centre.z,
        yaw_deg: yaw,
        pitch_deg: pitch,
        roll_deg: 0.0,
    };
    let view = CameraView::new(Intrinsics::nao_v6_upper(320, 240), pose.to_isometry());
    let px = view.project(&target).unwrap();
    let at = |f: &image::GrayImage| f.get_pixel(px.x.round() as u32, px.y.round() as u32).0[0];
    let open = render_frame(&m, &view, &Props::default(), &options, 1);
    let goals = Props {
        goals: true,
        ..Props::default()
    };
    let hidden = render_frame(&m, &view, &goals, &options, 1);
    assert_eq!(at(&open), 250, "the goal line must show without the goal");
    assert!(
        (130..=225).contains(&at(&hidden)),
        "post expected, read {}",
        at(&hidden)
    );
    // A robot standing behind the halfway line does not hide the line in front of it.
    let view = halfway_view();
    let robot = Props {
        robots: vec![RobotProp {
            x_mm: 150.0,
            y_mm: 0.0,
            heading_deg: 180.0,
        }],
        ..Props::default()
    };
    let frame = render_frame(&m, &view, &robot, &options, 1);
    let line = view.project(&Point::<World>::new(0.0, 0.0, 0.0)).unwrap();
    let body = view
        .project(&Point::<World>::new(150.0, 0.0, 400.0))
        .unwrap();
    let at = |p: Pixel| frame.get_pixel(p.x.round() as u32, p.y.round() as u32).0[0];
    assert_eq!(at(line), 250, "halfway line in front of the robot");
    assert!(
        (100..=225).contains(&at(body)),
        "robot torso expected, read {}",
        at(body)
    );
}

/// Catches hidden non-determinism (threads, unseeded noise): one seed, one frame.
#[test]
fn the_same_seed_gives_the_same_bytes() {
    let m = model("spl2019");
    let view = penalty_view(160, [-0.05, 0.0, 0.0, 0.0, 0.0]);
    let options = RenderOptions::typical();
    let a = render_frame(&m, &view, &busy_props(), &options, 42);
    let b = render_frame(&m, &view, &busy_props(), &options, 42);
    let c = render_frame(&m, &view, &busy_props(), &options, 43);
    assert_eq!(a.as_raw(), b.as_raw());
    assert_ne!(a.as_raw(), c.as_raw());
}

/// Fastest of three runs (ms): the machine is shared.
fn best_ms(f: impl Fn()) -> f64 {
    (0..3)
        .map(|_| {
            let start = std::time::Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .fold(f64::MAX, f64::min)
}

/// Prints render timings; run with `--ignored --nocapture` in release.
#[test]
#[ignore]
fn render_timings() {
    let m = model("spl2020");
    for width in [640, 1280] {
        for distortion in [[0.0; 5], [-0.08, 0.01, 0.001, -0.001, 0.0]] {
            let view = penalty_view(width, distortion);
            let options = RenderOptions {
                blur_sigma_px: 0.7 * width as f64 / 640.0,
                ..RenderOptions::typical()
            };
            let plain = best_ms(|| drop(render_field(&m, &view, &Materials::default())));
            let effects = best_ms(|| drop(render_frame(&m, &view, &Props::default(), &options, 5)));
            let props = best_ms(|| {
                drop(render_frame(
                    &m,
                    &view,
                    &busy_props(),
                    &RenderOptions::default(),
                    5,
                ))
            });
            let all = best_ms(|| drop(render_frame(&m, &view, &busy_props(), &options, 5)));
            println!(
                "{width} distortion {}: plain {plain:.1} ms, effects {effects:.1}, props {props:.1}, all {all:.1}",
                distortion[0] != 0.0
            );
        }
    }
}

/// Writes the accuracy suite to /tmp/nao-camcal-suite for a look; run with `--ignored`.
#[test]
#[ignore]
fn write_the_suite_for_inspection() {
    let start = std::time::Instant::now();
    let args = RenderJob {
        out: std::path::PathBuf::from("/tmp/nao-camcal-suite"),
        seed: 1,
        count: 1,
        params: ScenarioParams::default(),
        lab_balls: false,
        suite: true,
    };
    let paths = run_render(&args).unwrap();
    println!(
        "{} scenes in {:.1} s",
        paths.len(),
        start.elapsed().as_secs_f64()
    );
}

/// Legs hide the ground behind them: dark trousers above light shoes, carpet between.
#[test]
fn a_person_hides_the_ground_behind_the_legs() {
    let m = model("spl2020");
    let options = RenderOptions::clean(Materials {
        carpet: 80.0,
        paint: 250.0,
        background: 120.0,
    });
    let view = halfway_view();
    // Facing the camera, legs side by side across its view, 1 m in front of it.
    let person = Props {
        people: vec![PersonProp {
            x_mm: -500.0,
            y_mm: 0.0,
            heading_deg: 180.0,
            luma: 50.0,
        }],
        ..Props::default()
    };
    let frame = render_frame(&m, &view, &person, &options, 1);
    let at = |x: f64, y: f64, z: f64| {
        let p = view.project(&Point::<World>::new(x, y, z)).unwrap();
        frame.get_pixel(p.x.round() as u32, p.y.round() as u32).0[0]
    };
    // The front of the left leg (y = +110 mm), at knee height, and its shoe; between the
    // legs the carpet shows.
    // Props are shaded by a light from above one side: dark trousers stay dark.
    let trousers = at(-565.0, 110.0, 400.0);
    let shoe = at(-575.0, 110.0, 40.0);
    assert!(
        (15..=60).contains(&trousers),
        "trousers expected, read {trousers}"
    );
    assert!((120..=230).contains(&shoe), "shoe expected, read {shoe}");
    assert_eq!(at(-500.0, 0.0, 0.0), 80, "carpet between the legs");
}

/// Sun bands brighten the ground inside them and nowhere else, with soft edges.
#[test]
fn light_bands_brighten_inside_and_soften_their_edges() {
    let sun = LightBands {
        direction_deg: 0.0,
        period_mm: 1000.0,
        width_mm: 300.0,
        phase_mm: 0.0,
        gain: 2.0,
    };
    // Bands run along x; across them (y) a band covers [0, 300) mm of every 1000 mm.
    assert_eq!(sun.factor(123.0, 150.0), 2.0);
    assert_eq!(sun.factor(-4000.0, 1150.0), 2.0);
    assert_eq!(sun.factor(0.0, 650.0), 1.0);
    assert!(
        (sun.factor(0.0, 300.0) - 1.5).abs() < 1e-9,
        "half way at the edge"
    );
    let shadow = LightBands { gain: 0.5, ..sun };
    assert_eq!(shadow.factor(0.0, 150.0), 0.5);
}

/// Looking down the field across the halfway line's left half (640×480): near and far
/// carpet, with lines.
fn carpet_view() -> CameraView {
    let pose = PoseRecord {
        x_mm: -2100.0,
        y_mm: -800.0,
        z_mm: 500.0,
        yaw_deg: 70.0,
        pitch_deg: 22.0,
        roll_deg: 0.0,
    };
    CameraView::new(Intrinsics::nao_v6_upper(640, 480), pose.to_isometry())
}

/// Which pixels show carpet more than 100 mm from paint, with their ground range (mm) in
/// `range_mm`.
fn plain_carpet(
    m: &FieldModel,
    view: &CameraView,
    range_mm: std::ops::Range<f64>,
) -> impl Fn(u32, u32) -> bool {
    let index = super::paint::PaintIndex::new(m);
    let c = view.centre().inner;
    let w = view.intrinsics.width;
    let keep: Vec<bool> = (0..view.intrinsics.height)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| {
            view.ground_point(&Pixel::new(x as f64, y as f64), 1e5)
                .is_some_and(|g| {
                    let range = ((g.x - c.x).powi(2) + (g.y - c.y).powi(2)).sqrt();
                    m.on_carpet(&g) && index.distance_mm(&g) > 100.0 && range_mm.contains(&range)
                })
        })
        .collect();
    move |x, y| keep[(y * w + x) as usize]
}

/// A lab level's options with only the sensor noise, or only the carpet's grain, left: a
/// uniform carpet of `carpet` luma.
fn lab_sensor_only(carpet: f64, grain: bool) -> RenderOptions {
    let mut rng = Rng::new(11);
    let lab = super::dressing::draw_render_options(EffectLevel::Lab, false, 640, &mut rng);
    RenderOptions {
        materials: Materials {
            carpet,
            ..lab.materials
        },
        vignetting_fraction: 0.0,
        carpet_variation_fraction: 0.0,
        carpet_mottle_fraction: 0.0,
        carpet_sheen_exponent: 0.0,
        carpet_grain_fraction: if grain {
            lab.carpet_grain_fraction
        } else {
            0.0
        },
        noise_sigma_luma: if grain { 0.0 } else { lab.noise_sigma_luma },
        ..lab
    }
}

/// Mean, σ and lag-1 autocorrelation (mean of x and y) of a frame's pixels where `keep`.
fn pixel_stats(frame: &image::GrayImage, keep: impl Fn(u32, u32) -> bool) -> (f64, f64, f64) {
    let (w, h) = frame.dimensions();
    let at = |x: u32, y: u32| frame.get_pixel(x, y).0[0] as f64;
    let kept: Vec<(u32, u32)> = (0..h - 1)
        .flat_map(|y| (0..w - 1).map(move |x| (x, y)))
        .filter(|&(x, y)| keep(x, y) && keep(x + 1, y) && keep(x, y + 1))
        .collect();
    assert!(kept.len() > 2000, "only {} pixels", kept.len());
    let n = kept.len() as f64;
    let mean = kept.iter().map(|&(x, y)| at(x, y)).sum::<f64>() / n;
    let var = kept
        .iter()
        .map(|&(x, y)| (at(x, y) - mean).powi(2))
        .sum::<f64>()
        / n;
    let lag = kept
        .iter()
        .map(|&(x, y)| {
            let d = at(x, y) - mean;
            d * ((at(x + 1, y) - mean) + (at(x, y + 1) - mean)) / 2.0
        })
        .sum::<f64>()
        / n;
    (mean, var.sqrt(), lag / var)
}

/// The lab camera's noise as real frames show it: the nominal σ on a dark and on a bright
/// carpet alike (the shot noise of the other levels grows by 16 % between the two), and
/// shared between neighbours (white noise has no lag-1 correlation).
#[test]
fn lab_noise_is_correlated_and_does_not_grow_with_brightness() {
    let m = model("spl2020");
    let view = carpet_view();
    let carpet = plain_carpet(&m, &view, 0.0..1e9);
    let mut sigmas = Vec::new();
    for luma in [70.0, 140.0] {
        let options = lab_sensor_only(luma, false);
        let frame = render_frame(&m, &view, &Props::default(), &options, 3);
        let (mean, sigma, lag1) = pixel_stats(&frame, &carpet);
        assert!((mean - luma).abs() < 0.5, "mean {mean} on carpet {luma}");
        let nominal = options.noise_sigma_luma;
        assert!(
            (sigma / nominal - 1.0).abs() < 0.05,
            "σ {sigma:.2} on carpet {luma}, nominal {nominal:.2}"
        );
        assert!((0.25..0.6).contains(&lag1), "lag-1 correlation {lag1:.3}");
        sigmas.push(sigma);
    }
    assert!(
        (sigmas[1] / sigmas[0] - 1.0).abs() < 0.04,
        "σ {:.2} dark, {:.2} bright",
        sigmas[0],
        sigmas[1]
    );
}

/// The lab carpet's grain fades with range as more blades share a pixel: 7.5 % of the
/// carpet at 1.15 m, falling as range^−1.2, so a quarter as strong at 3-4 m.
#[test]
fn lab_carpet_grain_fades_with_range() {
    let m = model("spl2020");
    let view = carpet_view();
    let frame = render_frame(
        &m,
        &view,
        &Props::default(),
        &lab_sensor_only(100.0, true),
        3,
    );
    let (_, near, _) = pixel_stats(&frame, plain_carpet(&m, &view, 1000.0..1300.0));
    let (_, far, _) = pixel_stats(&frame, plain_carpet(&m, &view, 3000.0..4000.0));
    let expect = |r: f64| 7.5 * (r / 1150.0f64).powf(-1.2);
    assert!(
        (near / expect(1150.0) - 1.0).abs() < 0.15,
        "near σ {near:.2}, expected about {:.2}",
        expect(1150.0)
    );
    let ratio = expect(3500.0) / expect(1150.0);
    assert!(
        (far / near / ratio - 1.0).abs() < 0.2,
        "far σ {far:.2} against near {near:.2}, expected a ratio of {ratio:.2}"
    );
}
