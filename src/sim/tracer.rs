//! Shading of one ray: the nearest of ground (carpet, paint, floor), props and room, with the
//! field's imperfections (uneven carpet and paint, bent lines) and the goal nets composited
//! in front. The renderer calls it for pixel corners and supersamples.

use super::options::RenderOptions;
use super::paint::{PaintIndex, PAINT_REACH_MM};
use super::props::{hit_ball, hit_board, hit_person, hit_robot, Goals, Props};
use super::shapes::Hit;
use super::texture::{smooth_noise, value_noise};
use crate::field::FieldModel;
use nalgebra::{Point2, Vector3};

/// Surface ids of the ground and the room; props use their own ranges.
const ID_CARPET: u32 = 1;
const ID_PAINT: u32 = 2;
const ID_FLOOR: u32 = 3;
const ID_BACKGROUND: u32 = 4;
const ID_WALL: u32 = 10;
const ID_ROBOT: u32 = 1000;
const ID_BALL: u32 = 5000;
const ID_BOARD: u32 = 8000;
const ID_PERSON: u32 = 9000;
/// Set on the id of anything seen through a net.
const ID_THROUGH_NET: u32 = 1 << 20;
/// Ambient and directional parts of the light on props.
const AMBIENT: f64 = 0.62;
const DIFFUSE: f64 = 0.38;
/// Room beyond the carpet edge (mm) and its height.
const ROOM_MARGIN_X_MM: f64 = 1600.0;
const ROOM_MARGIN_Y_MM: f64 = 1300.0;
const ROOM_HEIGHT_MM: f64 = 3000.0;
/// Fine carpet texture scale (mm).
const FIBRE_MM: f64 = 9.0;

/// What one ray sees.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    /// Brightness before sensor effects (luma).
    pub luma: f32,
    /// Surface id; corners with different ids straddle an edge.
    pub id: u32,
    /// The ground point, when the ray ends on the ground.
    pub ground: Option<Point2<f64>>,
    /// |signed distance| to paint at that point (mm), clamped to the index's reach.
    pub paint_distance_mm: f64,
}

impl Sample {
    /// Whether the ray passed through a goal net before reaching what it shows.
    pub fn through_net(&self) -> bool {
        self.id & ID_THROUGH_NET != 0
    }
}

/// A scene ready for tracing rays from one camera centre.
pub struct Tracer<'a> {
    model: &'a FieldModel,
    index: PaintIndex,
    goals: Option<Goals>,
    props: &'a Props,
    options: &'a RenderOptions,
    seed: u64,
    origin: Vector3<f64>,
    light: Vector3<f64>,
    room_half: (f64, f64),
}

impl<'a> Tracer<'a> {
    /// Prepares the scene for a camera at `origin` (mm, world).
    pub fn new(
        model: &'a FieldModel,
        props: &'a Props,
        options: &'a RenderOptions,
        seed: u64,
        origin: Vector3<f64>,
    ) -> Self {
        let d = &model.dimensions;
        let room_half = (
            d.length_mm / 2.0 + d.border_strip_width_mm + ROOM_MARGIN_X_MM,
            d.width_mm / 2.0 + d.border_strip_width_mm + ROOM_MARGIN_Y_MM,
        );
        Self {
            model,
            index: PaintIndex::new(model),
            goals: props.goals.then(|| Goals::new(model)),
            props,
            options,
            seed,
            origin,
            light: Vector3::new(0.3, -0.2, 1.0).normalize(),
            room_half,
        }
    }

    /// Shades the ray `origin + t·ray` (ray in world coordinates, any length).
    pub fn trace(&self, ray: &Vector3<f64>) -> Sample {
        let o = &self.origin;
        // 1. The nearest prop.
        let mut best = Hit::none();
        let near_goals = self.goals.as_ref().map(|g| g.near(o, ray));
        if let (Some(goals), Some(near)) = (&self.goals, near_goals) {
            goals.hit(o, ray, near, &mut best);
        }
        for (i, robot) in self.props.robots.iter().enumerate() {
            hit_robot(o, ray, robot, ID_ROBOT + 10 * i as u32, &mut best);
        }
        for (i, ball) in self.props.balls.iter().enumerate() {
            hit_ball(o, ray, ball, ID_BALL + 2 * i as u32, &mut best);
        }
        for (i, board) in self.props.boards.iter().enumerate() {
            hit_board(o, ray, board, ID_BOARD + 2 * i as u32, &mut best);
        }
        for (i, person) in self.props.people.iter().enumerate() {
            hit_person(o, ray, person, ID_PERSON + 4 * i as u32, &mut best);
        }
        // 2. Ground or room behind it, unless the prop is nearer.
        let t_ground = if ray.z < -1e-12 {
            -o.z / ray.z
        } else {
            f64::INFINITY
        };
        let t_room = if self.props.room {
            self.room_exit(ray)
        } else {
            f64::INFINITY
        };
        let mut sample = Sample {
            luma: 0.0,
            id: best.id,
            ground: None,
            paint_distance_mm: PAINT_REACH_MM,
        };
        let t_end;
        if best.t < t_ground.min(t_room) {
            let light = if best.shaded {
                AMBIENT + DIFFUSE * best.normal.dot(&self.light).max(0.0)
            } else {
                1.0
            };
            sample.luma = (best.luma * light) as f32;
            t_end = best.t;
        } else if t_ground < t_room {
            let g = o + ray * t_ground;
            self.shade_ground(Point2::new(g.x, g.y), &mut sample);
            t_end = t_ground;
        } else if t_room.is_finite() {
            let p = o + ray * t_room;
            self.shade_room(&p, &mut sample);
            t_end = t_room;
        } else {
            sample.luma = self.options.materials.background as f32;
            sample.id = ID_BACKGROUND;
            t_end = f64::INFINITY;
        }
        // 3. Nets in front of whatever was hit.
        if let (Some(goals), Some(near)) = (&self.goals, near_goals) {
            let (luma, through) = goals.net(o, ray, near, t_end, sample.luma as f64);
            if through {
                sample.luma = luma as f32;
                sample.id |= ID_THROUGH_NET;
            }
        }
        sample
    }

    /// Carpet, paint (looked up through the bend field) or the floor beyond the carpet.
    fn shade_ground(&self, g: Point2<f64>, sample: &mut Sample) {
        let o = self.options;
        let m = &o.materials;
        let s = self.seed;
        sample.ground = Some(g);
        if !self.model.on_carpet(&g) {
            if self.props.room {
                sample.luma =
                    (112.0 * (1.0 + 0.15 * smooth_noise(s ^ 0xF100, g.x, g.y, 900.0))) as f32;
                sample.id = ID_FLOOR;
            } else {
                sample.luma = m.background as f32;
                sample.id = ID_BACKGROUND;
            }
            return;
        }
        let mut lookup = g;
        if o.line_bend_mm > 0.0 {
            let w = o.line_bend_wavelength_mm;
            lookup.x += o.line_bend_mm * value_noise(s ^ 0xBE01, g.x / w, g.y / w);
            lookup.y += o.line_bend_mm * value_noise(s ^ 0xBE02, g.x / w, g.y / w);
        }
        let distance = self.index.distance_mm(&lookup);
        sample.paint_distance_mm = distance.abs();
        let fibre = if o.carpet_texture_fraction > 0.0 {
            o.carpet_texture_fraction * value_noise(s ^ 0xF1B3, g.x / FIBRE_MM, g.y / FIBRE_MM)
        } else {
            0.0
        };
        let luma = if distance <= 0.0 {
            sample.id = ID_PAINT;
            m.paint
                * (1.0
                    + o.paint_variation_fraction
                        * value_noise(s ^ 0xFA17, g.x / 500.0, g.y / 500.0))
                * (1.0 + 0.5 * fibre)
        } else {
            sample.id = ID_CARPET;
            m.carpet
                * (1.0
                    + o.carpet_variation_fraction
                        * value_noise(s ^ 0xCA49, g.x / 1800.0, g.y / 1800.0))
                * (1.0 + fibre)
        };
        sample.luma = (luma * self.light_at(&g)) as f32;
    }

    /// The sun and shadow bands' brightness factor at a ground point.
    fn light_at(&self, g: &Point2<f64>) -> f64 {
        let o = self.options;
        let sun = o.sun.map_or(1.0, |b| b.factor(g.x, g.y));
        let shadow = o.shadow.map_or(1.0, |b| b.factor(g.x, g.y));
        sun * shadow
    }

    /// Where the ray leaves the room box through a wall or the ceiling.
    fn room_exit(&self, ray: &Vector3<f64>) -> f64 {
        let o = &self.origin;
        let limits = [self.room_half.0, self.room_half.1, ROOM_HEIGHT_MM];
        let mut t = f64::INFINITY;
        for axis in 0..3 {
            let r = ray[axis];
            if r.abs() < 1e-12 {
                continue;
            }
            let bound = if r > 0.0 {
                limits[axis]
            } else if axis < 2 {
                -limits[axis]
            } else {
                continue; // the floor is the ground
            };
            t = t.min((bound - o[axis]) / r);
        }
        t
    }

    /// A wall of uneven brightness with a dark skirting, or the ceiling.
    fn shade_room(&self, p: &Vector3<f64>, sample: &mut Sample) {
        let s = self.seed;
        if p.z >= ROOM_HEIGHT_MM - 1.0 {
            sample.luma = 185.0;
            sample.id = ID_WALL + 4;
            return;
        }
        let (wall, u) = if (p.x.abs() - self.room_half.0).abs() < 1.0 {
            (if p.x > 0.0 { 0 } else { 1 }, p.y)
        } else {
            (if p.y > 0.0 { 2 } else { 3 }, p.x)
        };
        let base = [150.0, 132.0, 168.0, 140.0][wall];
        let luma = if p.z < 120.0 {
            70.0
        } else {
            base * (1.0 + 0.22 * smooth_noise(s ^ (0x3A11 + wall as u64), u, p.z, 1300.0))
        };
        sample.luma = luma as f32;
        sample.id = ID_WALL + wall as u32 + if p.z < 120.0 { 5 } else { 0 };
    }
}
