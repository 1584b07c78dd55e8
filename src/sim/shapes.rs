//! Ray-primitive intersections for the props: vertical and horizontal cylinders, axis-aligned
//! boxes, spheres. Each updates a [`Hit`] only when it is nearer than the one it holds, so
//! depth ordering is a matter of calling them in any order.

use nalgebra::{Point2, Vector3};

/// Rays start at the camera; hits closer than this are ignored (in ray parameter units).
const T_MIN: f64 = 1e-6;

/// The nearest surface found so far along a ray `o + t·r`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit (infinite: nothing yet).
    pub t: f64,
    /// Albedo of the surface (0-255 luma).
    pub luma: f64,
    /// Which surface (changes mark edges the renderer must supersample).
    pub id: u32,
    /// Outward unit normal, for shading.
    pub normal: Vector3<f64>,
    /// Whether the surface is lit by the scene light (props), or self-lit (ground, walls).
    pub shaded: bool,
}

impl Hit {
    /// No hit yet.
    pub fn none() -> Self {
        Self {
            t: f64::INFINITY,
            luma: 0.0,
            id: 0,
            normal: Vector3::z(),
            shaded: false,
        }
    }

    fn set(&mut self, t: f64, luma: f64, id: u32, normal: Vector3<f64>) {
        *self = Self {
            t,
            luma,
            id,
            normal,
            shaded: true,
        };
    }
}

/// The two roots of a·t² + b·t + c = 0, smaller first.
fn roots(a: f64, b: f64, c: f64) -> Option<(f64, f64)> {
    if a.abs() < 1e-18 {
        return None;
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let (t0, t1) = ((-b - s) / (2.0 * a), (-b + s) / (2.0 * a));
    Some((t0.min(t1), t0.max(t1)))
}

/// A vertical cylinder (no caps) around `c` from `z0` to `z1`.
#[allow(clippy::too_many_arguments)]
pub fn hit_vertical_cylinder(
    o: &Vector3<f64>,
    r: &Vector3<f64>,
    c: Point2<f64>,
    radius: f64,
    z0: f64,
    z1: f64,
    luma: f64,
    id: u32,
    best: &mut Hit,
) {
    let (dx, dy) = (o.x - c.x, o.y - c.y);
    let a = r.x * r.x + r.y * r.y;
    let b = 2.0 * (dx * r.x + dy * r.y);
    let k = dx * dx + dy * dy - radius * radius;
    let Some((t0, t1)) = roots(a, b, k) else {
        return;
    };
    for t in [t0, t1] {
        if t > T_MIN && t < best.t {
            let p = o + r * t;
            if p.z >= z0 && p.z <= z1 {
                let n = Vector3::new(p.x - c.x, p.y - c.y, 0.0) / radius;
                best.set(t, luma, id, n);
                return;
            }
        }
    }
}

/// A cylinder along y with its axis at (`x`, `z`), from `y0` to `y1`.
#[allow(clippy::too_many_arguments)]
pub fn hit_y_cylinder(
    o: &Vector3<f64>,
    r: &Vector3<f64>,
    x: f64,
    z: f64,
    radius: f64,
    y0: f64,
    y1: f64,
    luma: f64,
    id: u32,
    best: &mut Hit,
) {
    let (dx, dz) = (o.x - x, o.z - z);
    let a = r.x * r.x + r.z * r.z;
    let b = 2.0 * (dx * r.x + dz * r.z);
    let k = dx * dx + dz * dz - radius * radius;
    let Some((t0, t1)) = roots(a, b, k) else {
        return;
    };
    for t in [t0, t1] {
        if t > T_MIN && t < best.t {
            let p = o + r * t;
            if p.y >= y0 && p.y <= y1 {
                let n = Vector3::new(p.x - x, 0.0, p.z - z) / radius;
                best.set(t, luma, id, n);
                return;
            }
        }
    }
}

/// An axis-aligned box from `min` to `max` (slab test).
pub fn hit_box(
    o: &Vector3<f64>,
    r: &Vector3<f64>,
    min: &[f64; 3],
    max: &[f64; 3],
    luma: f64,
    id: u32,
    best: &mut Hit,
) {
    let (mut t_near, mut t_far) = (f64::NEG_INFINITY, f64::INFINITY);
    let mut axis = 0;
    let mut sign = 1.0;
    for i in 0..3 {
        if r[i].abs() < 1e-15 {
            if o[i] < min[i] || o[i] > max[i] {
                return;
            }
            continue;
        }
        let (mut a, mut b) = ((min[i] - o[i]) / r[i], (max[i] - o[i]) / r[i]);
        let mut s = -1.0;
        if a > b {
            std::mem::swap(&mut a, &mut b);
            s = 1.0;
        }
        if a > t_near {
            t_near = a;
            axis = i;
            sign = s;
        }
        t_far = t_far.min(b);
    }
    if t_near <= t_far && t_near > T_MIN && t_near < best.t {
        let mut n = Vector3::zeros();
        n[axis] = sign;
        best.set(t_near, luma, id, n);
    }
}

/// A sphere.
pub fn hit_sphere(
    o: &Vector3<f64>,
    r: &Vector3<f64>,
    c: &Vector3<f64>,
    radius: f64,
    luma: f64,
    id: u32,
    best: &mut Hit,
) {
    let d = o - c;
    let Some((t0, t1)) = roots(r.dot(r), 2.0 * d.dot(r), d.dot(&d) - radius * radius) else {
        return;
    };
    let t = if t0 > T_MIN { t0 } else { t1 };
    if t > T_MIN && t < best.t {
        let n = (o + r * t - c) / radius;
        best.set(t, luma, id, n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_of_overlapping_primitives_wins() {
        let o = Vector3::new(0.0, 0.0, 100.0);
        let r = Vector3::new(1.0, 0.0, 0.0);
        let mut hit = Hit::none();
        hit_box(
            &o,
            &r,
            &[500.0, -50.0, 0.0],
            &[600.0, 50.0, 200.0],
            1.0,
            1,
            &mut hit,
        );
        hit_sphere(
            &o,
            &r,
            &Vector3::new(300.0, 0.0, 100.0),
            50.0,
            2.0,
            2,
            &mut hit,
        );
        hit_vertical_cylinder(
            &o,
            &r,
            Point2::new(1000.0, 0.0),
            50.0,
            0.0,
            800.0,
            3.0,
            3,
            &mut hit,
        );
        assert_eq!(hit.id, 2);
        assert!((hit.t - 250.0).abs() < 1e-9);
        assert!((hit.normal - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-9);
        let mut hit = Hit::none();
        hit_box(
            &o,
            &r,
            &[500.0, -50.0, 0.0],
            &[600.0, 50.0, 200.0],
            1.0,
            1,
            &mut hit,
        );
        assert!((hit.t - 500.0).abs() < 1e-9 && hit.normal.x == -1.0);
    }
}
