//! Things standing in the scene, ray-cast with depth: goals (posts, crossbar, a see-through
//! net), NAO-sized robots, balls, and boards beyond the carpet. Each returns the nearest hit
//! along a ray with its brightness, so the renderer keeps whichever is closest, ground
//! included.

use super::shapes::{hit_box, hit_sphere, hit_vertical_cylinder, hit_y_cylinder, Hit};
use nalgebra::{Point2, Vector3};
use serde::{Deserialize, Serialize};

/// A robot standing on the field, drawn as the boxes and sphere of a NAO (about 0.58 m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotProp {
    /// Ground point between the feet, x (mm, world).
    pub x_mm: f64,
    /// Ground point between the feet, y (mm, world).
    pub y_mm: f64,
    /// Heading of its x axis (deg).
    pub heading_deg: f64,
}

/// A 100 mm ball lying on the field: white with black patches.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BallProp {
    /// Contact point x (mm, world).
    pub x_mm: f64,
    /// Contact point y (mm, world).
    pub y_mm: f64,
    /// Turn of its patch pattern (deg), so balls differ.
    pub spin_deg: f64,
}

/// A vertical board beyond the carpet (advert, whiteboard, wall panel).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoardProp {
    /// One bottom corner (mm, world ground).
    pub from_mm: [f64; 2],
    /// The other bottom corner.
    pub to_mm: [f64; 2],
    /// Lower edge above the ground (mm).
    pub bottom_mm: f64,
    /// Upper edge above the ground (mm).
    pub top_mm: f64,
    /// Brightness of its face (0-255 luma).
    pub luma: f64,
    /// Whether it carries dark lettering.
    pub lettering: bool,
}

/// A person standing on or beside the field (a referee, a team member): two legs in dark
/// trousers and light shoes, seen up to the knees or hips by a NAO camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PersonProp {
    /// Ground point between the feet, x (mm, world).
    pub x_mm: f64,
    /// Ground point between the feet, y (mm, world).
    pub y_mm: f64,
    /// Heading the person faces (deg): the legs stand side by side across it.
    pub heading_deg: f64,
    /// Brightness of the trousers (0-255 luma): jeans are dark, some are light.
    pub luma: f64,
}

/// Everything standing in the scene besides the painted ground.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Props {
    /// Draw the four goal posts, the crossbars and the nets.
    pub goals: bool,
    /// Draw the room: a grey floor beyond the carpet, walls and ceiling of uneven brightness.
    pub room: bool,
    /// Robots on the field.
    pub robots: Vec<RobotProp>,
    /// Balls on the field.
    pub balls: Vec<BallProp>,
    /// Boards beyond the carpet.
    pub boards: Vec<BoardProp>,
    /// People's legs on or beside the field.
    #[serde(default)]
    pub people: Vec<PersonProp>,
}

/// NAO parts in the robot frame: (min corner, max corner, luma) of each box (mm).
const ROBOT_BOXES: [([f64; 3], [f64; 3], f64); 7] = [
    ([-50.0, 15.0, 0.0], [110.0, 100.0, 45.0], 150.0),
    ([-50.0, -100.0, 0.0], [110.0, -15.0, 45.0], 150.0),
    ([-40.0, 20.0, 45.0], [45.0, 90.0, 300.0], 190.0),
    ([-40.0, -90.0, 45.0], [45.0, -20.0, 300.0], 190.0),
    ([-55.0, -75.0, 300.0], [60.0, 75.0, 470.0], 210.0),
    ([-35.0, 80.0, 270.0], [40.0, 135.0, 460.0], 185.0),
    ([-35.0, -135.0, 270.0], [40.0, -80.0, 460.0], 185.0),
];
/// The head sphere: centre height and radius (mm), luma.
const ROBOT_HEAD: (f64, f64, f64) = (520.0, 65.0, 215.0);
/// Radius of a cylinder around a robot that holds all its parts (mm).
const ROBOT_BOUND_MM: f64 = 175.0;
/// Ball radius (mm).
pub const BALL_RADIUS_MM: f64 = 50.0;
/// Net: brightness and how much of what is behind it shows through.
const NET_LUMA: f64 = 150.0;
const NET_TRANSMISSION: f64 = 0.55;
/// Goal posts and crossbar luma.
const POST_LUMA: f64 = 215.0;

/// The goals of a field: posts from the model, crossbar and net behind each goal line.
#[derive(Debug, Clone)]
pub struct Goals {
    posts: Vec<(Point2<f64>, f64, f64)>,
    /// Per goal: x of the posts, x of the net's back, half width, height (mm).
    boxes: Vec<(f64, f64, f64, f64)>,
    /// Per goal: a box holding posts, crossbar and net, for a cheap reject.
    bounds: Vec<([f64; 3], [f64; 3])>,
}

impl Goals {
    /// The goals of a field model.
    pub fn new(model: &crate::field::FieldModel) -> Self {
        let posts: Vec<_> = model
            .posts
            .iter()
            .map(|p| (p.centre, p.diameter_mm / 2.0, p.height_mm))
            .collect();
        let depth = model.dimensions.goal_depth_mm;
        let boxes = model
            .posts
            .chunks(2)
            .map(|pair| {
                let x = pair[0].centre.x;
                let half = pair[0].centre.y.abs();
                (x, x + x.signum() * depth, half, pair[0].height_mm)
            })
            .collect::<Vec<_>>();
        let radius = model.dimensions.goal_post_diameter_mm / 2.0 + 1.0;
        let bounds = boxes
            .iter()
            .map(|&(x0, x1, half, height)| {
                (
                    [x0.min(x1) - radius, -half - radius, -1.0],
                    [x0.max(x1) + radius, half + radius, height + 1.0],
                )
            })
            .collect();
        Self {
            posts,
            boxes,
            bounds,
        }
    }

    /// Which goals' bounding boxes the ray passes through; the other goals cannot be hit.
    pub fn near(&self, o: &Vector3<f64>, r: &Vector3<f64>) -> [bool; 2] {
        let mut near = [false; 2];
        for (flag, (min, max)) in near.iter_mut().zip(&self.bounds) {
            let inside = (0..3).all(|a| o[a] >= min[a] && o[a] <= max[a]);
            let mut probe = Hit::none();
            hit_box(o, r, min, max, 0.0, 0, &mut probe);
            *flag = inside || probe.t.is_finite();
        }
        near
    }

    /// The nearest opaque hit: posts and crossbars of the goals flagged by [`Self::near`].
    pub fn hit(&self, o: &Vector3<f64>, r: &Vector3<f64>, near: [bool; 2], best: &mut Hit) {
        for (i, &(c, radius, height)) in self.posts.iter().enumerate() {
            if near[i / 2] {
                hit_vertical_cylinder(o, r, c, radius, 0.0, height, POST_LUMA, 20 + i as u32, best);
            }
        }
        for (i, &(x, _, half, height)) in self.boxes.iter().enumerate() {
            if !near[i] {
                continue;
            }
            let radius = self.posts.first().map_or(50.0, |p| p.1);
            let z = height - radius;
            hit_y_cylinder(
                o,
                r,
                x,
                z,
                radius,
                -half,
                half,
                POST_LUMA,
                30 + i as u32,
                best,
            );
        }
    }

    /// Composites the nets in front of `t_max` onto `luma` (back faces first).
    pub fn net(
        &self,
        o: &Vector3<f64>,
        r: &Vector3<f64>,
        near: [bool; 2],
        t_max: f64,
        luma: f64,
    ) -> (f64, bool) {
        let mut hits: [f64; 8] = [f64::INFINITY; 8];
        let mut n = 0;
        for (i, &(x0, x1, half, height)) in self.boxes.iter().enumerate() {
            if !near[i] {
                continue;
            }
            let (lo, hi) = (x0.min(x1), x0.max(x1));
            let mut plane = |axis: usize, value: f64, within: &dyn Fn(&Vector3<f64>) -> bool| {
                if r[axis].abs() < 1e-12 {
                    return;
                }
                let t = (value - o[axis]) / r[axis];
                if t > 0.0 && t < t_max && n < hits.len() && within(&(o + r * t)) {
                    hits[n] = t;
                    n += 1;
                }
            };
            plane(0, x1, &|p| p.y.abs() <= half && p.z >= 0.0 && p.z <= height);
            plane(1, half, &|p| {
                p.x >= lo && p.x <= hi && p.z >= 0.0 && p.z <= height
            });
            plane(1, -half, &|p| {
                p.x >= lo && p.x <= hi && p.z >= 0.0 && p.z <= height
            });
            plane(2, height, &|p| p.x >= lo && p.x <= hi && p.y.abs() <= half);
        }
        let mut out = luma;
        for _ in 0..n {
            out = NET_TRANSMISSION * out + (1.0 - NET_TRANSMISSION) * NET_LUMA;
        }
        (out, n > 0)
    }
}

/// Nearest hit on a robot.
pub fn hit_robot(o: &Vector3<f64>, r: &Vector3<f64>, robot: &RobotProp, id: u32, best: &mut Hit) {
    // 1. Cheap reject: the ray must pass within the bounding radius of the robot's axis.
    let c = Point2::new(robot.x_mm, robot.y_mm);
    let mut bound = *best;
    let before = bound.t;
    hit_vertical_cylinder(o, r, c, ROBOT_BOUND_MM, 0.0, 600.0, 0.0, 0, &mut bound);
    let inside = (o.xy() - c.coords).norm() < ROBOT_BOUND_MM;
    if bound.t >= before && !inside {
        return;
    }
    // 2. Parts in the robot frame: rotate the ray by the heading.
    let (s, k) = robot.heading_deg.to_radians().sin_cos();
    let to_local = |v: Vector3<f64>| Vector3::new(k * v.x + s * v.y, -s * v.x + k * v.y, v.z);
    let lo = to_local(o - Vector3::new(robot.x_mm, robot.y_mm, 0.0));
    let lr = to_local(*r);
    let mut local = *best;
    for (i, (min, max, luma)) in ROBOT_BOXES.iter().enumerate() {
        hit_box(&lo, &lr, min, max, *luma, id + i as u32, &mut local);
    }
    let (hz, hr, hl) = ROBOT_HEAD;
    hit_sphere(
        &lo,
        &lr,
        &Vector3::new(10.0, 0.0, hz),
        hr,
        hl,
        id + 7,
        &mut local,
    );
    if local.t < best.t {
        // Normals back to the world for shading.
        let n = local.normal;
        local.normal = Vector3::new(k * n.x - s * n.y, s * n.x + k * n.y, n.z);
        *best = local;
    }
}

/// Leg radius, half the spacing of the legs, and leg height (mm).
const LEG: (f64, f64, f64) = (65.0, 110.0, 1000.0);
/// Shoe height (mm) and brightness.
const SHOE: (f64, f64) = (90.0, 200.0);

/// Nearest hit on a person's legs: two vertical cylinders on light shoes.
pub fn hit_person(
    o: &Vector3<f64>,
    r: &Vector3<f64>,
    person: &PersonProp,
    id: u32,
    best: &mut Hit,
) {
    let (s, k) = person.heading_deg.to_radians().sin_cos();
    let (radius, half, height) = LEG;
    for (i, side) in [-1.0, 1.0].into_iter().enumerate() {
        let c = Point2::new(person.x_mm - side * half * s, person.y_mm + side * half * k);
        let id = id + 2 * i as u32;
        hit_vertical_cylinder(o, r, c, radius + 10.0, 0.0, SHOE.0, SHOE.1, id, best);
        hit_vertical_cylinder(o, r, c, radius, SHOE.0, height, person.luma, id + 1, best);
    }
}

/// Nearest hit on a ball; black patches around the 12 vertices of an icosahedron.
pub fn hit_ball(o: &Vector3<f64>, r: &Vector3<f64>, ball: &BallProp, id: u32, best: &mut Hit) {
    let c = Vector3::new(ball.x_mm, ball.y_mm, BALL_RADIUS_MM);
    let before = best.t;
    hit_sphere(o, r, &c, BALL_RADIUS_MM, 225.0, id, best);
    if best.t >= before {
        return;
    }
    let (s, k) = ball.spin_deg.to_radians().sin_cos();
    let n = best.normal;
    let n = Vector3::new(k * n.x + s * n.y, -s * n.x + k * n.y, n.z);
    let phi = (1.0 + 5f64.sqrt()) / 2.0;
    let mut nearest: f64 = -1.0;
    for (a, b) in [(1.0, phi), (-1.0, phi), (1.0, -phi), (-1.0, -phi)] {
        for v in [
            Vector3::new(0.0, a, b),
            Vector3::new(a, b, 0.0),
            Vector3::new(b, 0.0, a),
        ] {
            nearest = nearest.max(n.dot(&v.normalize()));
        }
    }
    if nearest > 0.93 {
        best.luma = 35.0;
        best.id = id + 1;
    }
}

/// Nearest hit on a board.
pub fn hit_board(o: &Vector3<f64>, r: &Vector3<f64>, board: &BoardProp, id: u32, best: &mut Hit) {
    let a = Point2::from(board.from_mm);
    let b = Point2::from(board.to_mm);
    let along = b - a;
    let length = along.norm();
    if length <= 0.0 {
        return;
    }
    let d = along / length;
    let normal = Vector3::new(-d.y, d.x, 0.0);
    let denom = normal.dot(r);
    if denom.abs() < 1e-12 {
        return;
    }
    let t = normal.dot(&(Vector3::new(a.x, a.y, 0.0) - o)) / denom;
    if t <= 0.0 || t >= best.t {
        return;
    }
    let p = o + r * t;
    let u = (p.xy() - a.coords).dot(&d);
    if u < 0.0 || u > length || p.z < board.bottom_mm || p.z > board.top_mm {
        return;
    }
    let mut luma = board.luma;
    let mut part = 0;
    let height = board.top_mm - board.bottom_mm;
    let v = (p.z - board.bottom_mm) / height;
    if board.lettering && (0.3..0.7).contains(&v) {
        let cell = super::texture::cell_noise(id as u64, u, p.z, 0.35 * height);
        if cell > 0.2 {
            luma *= 0.35;
            part = 1;
        }
    }
    *best = Hit {
        t,
        luma,
        id: id + part,
        normal: if denom < 0.0 { normal } else { -normal },
        // Boards are lit by the hall, not by the field lights: as bright as their face says.
        shaded: false,
    };
}
