//! Set dressing of a scenario, drawn from its seed: the effect strengths of the frames, the
//! boards around the field, and robots and balls that stand in the view without hiding most
//! of its lines.

use super::options::LightBands;
use super::options::{Materials, NoiseProfile, RenderOptions};
use super::placement::Site;
use super::props::{BallProp, BoardProp, PersonProp, Props, RobotProp};
use super::rng::Rng;
use super::visibility::{is_calibratable, visible_lines, DirectionVisibility};
use crate::field::FieldModel;
use crate::geometry::CameraView;
use nalgebra::Point2;
use serde::{Deserialize, Serialize};

/// How strong the camera and field imperfections are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EffectLevel {
    /// Exact geometry, uniform materials, no blur or noise.
    Clean,
    /// A well-lit competition field.
    #[default]
    Mild,
    /// A dim lab: more blur, noise and vignetting, worn paint, bent lines.
    Strong,
    /// A hall at its worst: as strong, with sun stripes or shadows across the field, at
    /// times a dark hall (low exposure, more noise) and motion blur of a moving head.
    Harsh,
    /// A lab hall as real NAO frames show it: a sharp lens, correlated sensor noise that does
    /// not grow with brightness, carpet grain that fades with range, soft, frayed and
    /// slightly wide lines on a skirt of bled paint, paint bright enough to clip, several
    /// balls (some on lines) and clutter behind the goals. Drawn with values measured on
    /// five real frames.
    Lab,
}

/// Occluders may hide at most this fraction of a view's visible line length.
pub const MAX_HIDDEN_FRACTION: f64 = 0.3;
/// Attempts at placing occluders before trying with one fewer.
const OCCLUDER_ATTEMPTS: usize = 25;
/// Props stand at least this far apart (mm).
const PROP_SPACING_MM: f64 = 450.0;
/// Share of a lab scene's balls that lie on a line.
const LAB_BALLS_ON_LINES: f64 = 0.5;
/// Mixed into a scene's seed for the number of balls in a lab scene.
const LAB_BALLS_STREAM: u64 = 0xBA11_5000_0000_0003;

/// Render options for a level, with a hall's harsh light over it where `harsh_light` asks
/// (the harsh level always has it); blur scales with the resolution (the same optics binned).
pub fn draw_render_options(
    level: EffectLevel,
    harsh_light: bool,
    width_px: u32,
    rng: &mut Rng,
) -> RenderOptions {
    let scale = crate::geometry::resolution_scale(width_px);
    let materials = Materials {
        carpet: rng.uniform(70.0, 100.0),
        paint: rng.uniform(185.0, 225.0),
        background: 120.0,
    };
    let mut o = RenderOptions::clean(materials);
    let (blur, noise, vignetting, gain, field, bend) = match level {
        EffectLevel::Clean => {
            let mut o = RenderOptions::clean(Materials::default());
            if harsh_light {
                draw_harsh_light(&mut o, scale, rng);
            }
            return o;
        }
        EffectLevel::Lab => return draw_lab_options(scale, rng),
        EffectLevel::Mild => (
            (0.4, 0.8),
            (1.0, 3.0),
            (0.05, 0.25),
            (0.9, 1.1),
            0.5,
            (1.0, 3.0),
        ),
        EffectLevel::Strong | EffectLevel::Harsh => (
            (0.8, 1.3),
            (3.0, 6.0),
            (0.2, 0.4),
            (0.75, 1.3),
            1.0,
            (3.0, 6.0),
        ),
    };
    o.blur_sigma_px = rng.uniform(blur.0, blur.1) * scale;
    o.noise_sigma_luma = rng.uniform(noise.0, noise.1);
    o.vignetting_fraction = rng.uniform(vignetting.0, vignetting.1);
    o.exposure_gain = rng.uniform(gain.0, gain.1);
    o.carpet_variation_fraction = 0.12 * field;
    o.carpet_texture_fraction = 0.06 * field;
    o.paint_variation_fraction = 0.1 * field;
    o.line_bend_mm = rng.uniform(bend.0, bend.1);
    o.line_bend_wavelength_mm = rng.uniform(1200.0, 3000.0);
    if level == EffectLevel::Harsh || harsh_light {
        draw_harsh_light(&mut o, scale, rng);
    }
    o
}

/// [`EffectLevel::Lab`]'s options, as measured on real NAO frames of a lab hall (640 px;
/// lengths in pixels scale with the resolution, the per-pixel σ of noise and grain do not).
fn draw_lab_options(scale: f64, rng: &mut Rng) -> RenderOptions {
    // The carpet at the image centre 2 m away; vignetting leaves the 85-115 of real frames'
    // medians. Paint is 2.3-2.8 times as bright, so that near lines clip as real ones do.
    let carpet = rng.uniform(95.0, 125.0);
    let materials = Materials {
        carpet,
        paint: carpet * rng.uniform(2.3, 2.8),
        background: 120.0,
    };
    RenderOptions {
        blur_sigma_px: rng.uniform(0.35, 0.45) * scale,
        noise_sigma_luma: rng.uniform(4.5, 5.0),
        noise_profile: NoiseProfile::Toned,
        noise_correlation_px: 0.55 * scale,
        vignetting_fraction: rng.uniform(0.15, 0.25),
        carpet_variation_fraction: 0.05,
        paint_variation_fraction: 0.05,
        carpet_grain_fraction: 0.075,
        carpet_mottle_fraction: 0.02,
        carpet_mottle_mm: rng.uniform(150.0, 300.0),
        carpet_sheen_exponent: rng.uniform(0.05, 0.25),
        paint_edge_sigma_mm: rng.uniform(1.5, 2.0),
        paint_bleed_fraction: rng.uniform(0.15, 0.2),
        paint_widening_mm: rng.uniform(2.0, 4.0),
        edge_fray_mm: rng.uniform(1.5, 2.0),
        edge_fray_wavelength_mm: rng.uniform(5.0, 10.0),
        line_bend_mm: rng.uniform(1.0, 6.0),
        line_bend_wavelength_mm: rng.uniform(1200.0, 3000.0),
        ..RenderOptions::clean(materials)
    }
}

/// How many balls lie in a lab scene of a seed: 3-9, as in the real lab's frames. From its
/// own stream, so that the scene's other draws do not depend on it.
pub fn lab_ball_count(seed: u64) -> usize {
    3 + Rng::new(seed ^ LAB_BALLS_STREAM).below(7)
}

/// Sun stripes (through windows), shadows, a dark hall and motion blur for
/// [`EffectLevel::Harsh`]: each scene gets light bands of one kind or both, a third of them a
/// dark hall, half of them motion blur.
fn draw_harsh_light(o: &mut RenderOptions, scale: f64, rng: &mut Rng) {
    let bands = |gain: (f64, f64), rng: &mut Rng| LightBands {
        direction_deg: rng.uniform(0.0, 180.0),
        period_mm: rng.uniform(900.0, 2500.0),
        width_mm: rng.uniform(250.0, 700.0),
        phase_mm: rng.uniform(0.0, 2500.0),
        gain: rng.uniform(gain.0, gain.1),
    };
    match rng.below(3) {
        0 => o.sun = Some(bands((1.5, 2.2), rng)),
        1 => o.shadow = Some(bands((0.4, 0.65), rng)),
        _ => {
            o.sun = Some(bands((1.4, 1.9), rng));
            o.shadow = Some(bands((0.45, 0.7), rng));
        }
    }
    if rng.below(3) == 0 {
        o.exposure_gain *= rng.uniform(0.45, 0.6);
        o.noise_sigma_luma *= 1.5;
    }
    if rng.below(2) == 0 {
        o.motion_blur_px = rng.uniform(1.5, 4.0) * scale;
        o.motion_blur_deg = rng.uniform(-30.0, 30.0);
    }
}

/// White boards, adverts and panels beyond the carpet edge, on every side; in a lab also the
/// clutter behind its goals.
pub fn draw_boards(model: &FieldModel, level: EffectLevel, rng: &mut Rng) -> Vec<BoardProp> {
    let d = &model.dimensions;
    let (ex, ey) = (
        d.length_mm / 2.0 + d.border_strip_width_mm,
        d.width_mm / 2.0 + d.border_strip_width_mm,
    );
    let mut boards = Vec::new();
    for _ in 0..rng.below(5) + 6 {
        let gap = rng.uniform(100.0, 1000.0);
        let length = rng.uniform(800.0, 3000.0);
        let (from, to) = match rng.below(4) {
            0 | 1 => {
                let x = if rng.unit() < 0.5 {
                    -ex - gap
                } else {
                    ex + gap
                };
                let y = rng.uniform(-ey, ey - length);
                ([x, y], [x, y + length])
            }
            _ => {
                let y = if rng.unit() < 0.5 {
                    -ey - gap
                } else {
                    ey + gap
                };
                let x = rng.uniform(-ex, ex - length);
                ([x, y], [x + length, y])
            }
        };
        let bottom_mm = if rng.unit() < 0.5 {
            0.0
        } else {
            rng.uniform(50.0, 400.0)
        };
        boards.push(BoardProp {
            from_mm: from,
            to_mm: to,
            bottom_mm,
            top_mm: bottom_mm + rng.uniform(400.0, 1400.0),
            luma: rng.uniform(170.0, 245.0),
            lettering: rng.unit() < 0.5,
        });
    }
    if level == EffectLevel::Lab {
        boards.extend(draw_goal_clutter(model, rng));
    }
    boards
}

/// What stands behind a lab's goals: desks, monitors, cabinets and robot crates, dark or
/// bright, at all heights, from just beyond the carpet to the wall.
fn draw_goal_clutter(model: &FieldModel, rng: &mut Rng) -> Vec<BoardProp> {
    let d = &model.dimensions;
    let carpet_end = d.length_mm / 2.0 + d.border_strip_width_mm;
    let mut clutter = Vec::new();
    for side in [-1.0, 1.0] {
        for _ in 0..rng.below(6) + 5 {
            let x = side * (carpet_end + rng.uniform(150.0, 1500.0));
            let y = rng.uniform(-2000.0, 2000.0);
            let half = rng.uniform(100.0, 600.0);
            let bottom_mm = if rng.unit() < 0.5 {
                0.0
            } else {
                rng.uniform(300.0, 900.0)
            };
            clutter.push(BoardProp {
                from_mm: [x, y - half],
                to_mm: [x, y + half],
                bottom_mm,
                top_mm: bottom_mm + rng.uniform(150.0, 1200.0),
                luma: if rng.unit() < 0.5 {
                    rng.uniform(15.0, 70.0)
                } else {
                    rng.uniform(150.0, 250.0)
                },
                lettering: rng.unit() < 0.3,
            });
        }
    }
    clutter
}

/// Places robots, balls and people on the field in front of the cameras, keeping every view
/// calibratable and hiding at most [`MAX_HIDDEN_FRACTION`] of its visible line length; in a
/// lab, [`LAB_BALLS_ON_LINES`] of the balls lie on a line.
/// Returns the props with occluders and each view's visibility with them.
pub fn place_occluders(
    model: &FieldModel,
    views: &[CameraView],
    (own, site): (Point2<f64>, Site),
    base: Props,
    counts: (usize, usize, usize),
    level: EffectLevel,
    rng: &mut Rng,
) -> (Props, Vec<Vec<DirectionVisibility>>) {
    let clear: Vec<_> = views
        .iter()
        .map(|v| visible_lines(model, v, &base))
        .collect();
    let width = views.first().map_or(640, |v| v.intrinsics.width);
    let (mut robots, mut balls, mut people) = counts;
    loop {
        for _ in 0..OCCLUDER_ATTEMPTS {
            let mut props = base.clone();
            let mut taken = vec![own];
            for i in 0..robots + balls + people {
                let Some(mut p) = spot_in_view(model, views, &taken, rng) else {
                    break;
                };
                let ball = (robots..robots + balls).contains(&i);
                if ball && level == EffectLevel::Lab && rng.unit() < LAB_BALLS_ON_LINES {
                    let on_line = onto_nearest_line(model, p, rng);
                    if taken.iter().all(|t| (t - on_line).norm() > PROP_SPACING_MM) {
                        p = on_line;
                    }
                }
                taken.push(p);
                if i < robots {
                    props.robots.push(RobotProp {
                        x_mm: p.x,
                        y_mm: p.y,
                        heading_deg: rng.uniform(-180.0, 180.0),
                    });
                } else if i < robots + balls {
                    props.balls.push(BallProp {
                        x_mm: p.x,
                        y_mm: p.y,
                        spin_deg: rng.uniform(0.0, 360.0),
                    });
                } else {
                    props.people.push(PersonProp {
                        x_mm: p.x,
                        y_mm: p.y,
                        heading_deg: rng.uniform(-180.0, 180.0),
                        luma: if rng.below(4) == 0 {
                            rng.uniform(150.0, 200.0)
                        } else {
                            rng.uniform(35.0, 80.0)
                        },
                    });
                }
            }
            let seen: Vec<_> = views
                .iter()
                .map(|v| visible_lines(model, v, &props))
                .collect();
            let acceptable = seen.iter().zip(&clear).all(|(with, without)| {
                let total = |v: &[DirectionVisibility]| v.iter().map(|d| d.length_mm).sum::<f64>();
                is_calibratable(with, width, site.min_line_length())
                    && total(with) >= (1.0 - MAX_HIDDEN_FRACTION) * total(without)
            });
            if acceptable {
                return (props, seen);
            }
        }
        // Too crowded for these views: one fewer occluder (ends at none, always acceptable
        // because the views were chosen calibratable without occluders).
        if people > 0 {
            people -= 1;
        } else if balls > 0 {
            balls -= 1;
        } else if robots > 0 {
            robots -= 1;
        } else {
            return (base, clear);
        }
    }
}

/// The point of the nearest line (or the centre circle) to `p`, moved across it by up to a
/// ball's radius: where a ball rolled to a stop on the paint.
fn onto_nearest_line(model: &FieldModel, p: Point2<f64>, rng: &mut Rng) -> Point2<f64> {
    let across = rng.uniform(-50.0, 50.0);
    let mut best = (f64::MAX, p);
    for l in &model.lines {
        let along = (p - l.start).dot(&l.direction()).clamp(0.0, l.length());
        let foot = l.start + l.direction() * along;
        let d = (p - foot).norm();
        if d < best.0 {
            best = (d, foot + l.normal() * across);
        }
    }
    if let Some(c) = model.circle {
        let r = p - c.centre;
        let d = (r.norm() - c.radius_mm).abs();
        if d < best.0 && r.norm() > 1.0 {
            best = (d, c.centre + r.normalize() * (c.radius_mm + across));
        }
    }
    best.1
}

/// A free spot on the field 0.6-4 m in front of a random view, away from taken spots.
fn spot_in_view(
    model: &FieldModel,
    views: &[CameraView],
    taken: &[Point2<f64>],
    rng: &mut Rng,
) -> Option<Point2<f64>> {
    let d = &model.dimensions;
    for _ in 0..50 {
        let view = &views[rng.below(views.len())];
        let axis = view.world_from_camera.inner.rotation * nalgebra::Vector3::x();
        let bearing = axis.y.atan2(axis.x) + rng.uniform(-0.45, 0.45);
        let range = rng.uniform(600.0, 4000.0);
        let c = view.centre().inner;
        let p = Point2::new(c.x + range * bearing.cos(), c.y + range * bearing.sin());
        let inside =
            p.x.abs() <= d.length_mm / 2.0 + 300.0 && p.y.abs() <= d.width_mm / 2.0 + 300.0;
        if inside && taken.iter().all(|t| (t - p).norm() > PROP_SPACING_MM) {
            return Some(p);
        }
    }
    None
}
